"""Trajectory and collision-log files of the event-driven simulator.

Trajectories are H5MD 1.1 files (HDF5) that MDAnalysis reads; collision logs
are plain HDF5 tables of :class:`analysis.CollisionEvents` rows.  Every file
records the run's parameters, seed, units and the package version, so a file
alone says what produced it.

Units are reduced: gas diameter sigma = 1, gas mass m = 1; velocities and MD
time in the units of the run (``units`` argument, stored verbatim).

Trajectory layout (``H5MDWriter``)::

    /h5md                      attrs: version = [1, 1]
        author                 attrs: name
        creator                attrs: name = "hcs-tracer", version
    /particles/trajectory      (MDAnalysis requires this name for a bare Universe)
        box                    attrs: dimension = 3, boundary = ["periodic"] * 3
            edges/{step,time,value (F, 3)}
        position/{step,time,value (F, N, 3)}   wrapped into [0, L)
        image/{step,time,value (F, N, 3) int32} unwrapped = position + image * L
        velocity/{step,time,value (F, N, 3)}
        species  (N,) int8      0 = gas, 1 = tracer
        mass     (N,) f8
        radius   (N,) f8        (not an H5MD name; read into MDAnalysis radii)
    /observables/physical_time/{step,time,value (F,)}
                               HCS time when velocities are rescaled
    /parameters                attrs: parameters (JSON) and one attribute per
                               scalar parameter, seed, units (JSON),
                               package_version, created, command

All ``step`` and ``time`` datasets are the same HDF5 objects (hard links to
``position/step`` and ``position/time``), as H5MD allows.  Every
time-dependent dataset is chunked and resizable; each ``write_frame`` appends
one frame and flushes the file, so an interrupted run keeps every frame
written before it stopped.

Why there are no H5MD ``unit`` attributes on ``position``, ``velocity`` and
their ``time``: MDAnalysis 2.11 translates any ``unit`` attribute it finds
there and raises ``RuntimeError`` for a string it does not know ("sigma" or
"tau"), even with ``convert_units=False``.  Reduced units are pure numbers, so
H5MD's "no unit attribute" (dimensionless) is the honest choice; the unit
system is recorded in ``/parameters`` (attribute ``units``) and every
dimensioned dataset carries a ``reduced_unit`` attribute that MDAnalysis
ignores.
"""

from __future__ import annotations

import datetime as _dt
import getpass
import json
import sys
from dataclasses import dataclass

import h5py
import numpy as np

from analysis.events import CollisionEvents
from analysis.json_values import attribute_text
from hcs_tracer import __version__

__all__ = [
    "H5MDWriter",
    "Trajectory",
    "read_frames",
    "universe",
    "CollisionLogWriter",
    "read_collision_log",
    "read_collision_log_metadata",
    "GAS",
    "TRACER",
    "SPECIES_NAMES",
]

GAS = 0
TRACER = 1
SPECIES_NAMES = ("gas", "tracer")

_PARTICLES = "particles/trajectory"
_LOG_FORMAT = "hcs-tracer-collision-log"
_LOG_FIELDS = ("tracer", "time", "physical_time", "position", "v_pre", "v_post")


def _check_provenance(parameters: dict, seed: int, units: dict) -> int:
    if not isinstance(parameters, dict):
        raise ValueError(f"parameters must be a dict, got {type(parameters).__name__}")
    if not isinstance(units, dict):
        raise ValueError(f"units must be a dict, got {type(units).__name__}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    attribute_text(parameters)  # fail before any file is created if not JSON-serialisable
    attribute_text(units)
    return int(seed)


_RESERVED = ("parameters", "seed", "units", "package_version", "created", "command", "format")


def _write_provenance(group: h5py.Group, parameters: dict, seed: int, units: dict) -> None:
    """Parameters, seed, units and version as attributes of ``group``."""
    a = group.attrs
    a["parameters"] = attribute_text(parameters)
    # Scalars also as typed attributes, so h5dump / HDFView show them directly.
    for key, value in parameters.items():
        if isinstance(value, (bool, int, float, str, np.generic)) and key not in _RESERVED:
            a[key] = value
    a["seed"] = int(seed)
    a["units"] = attribute_text(units)
    a["package_version"] = __version__
    a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    a["command"] = " ".join(sys.argv)


def _mark_unit(dset: h5py.Dataset, units: dict, key: str, default: str | None = None) -> None:
    """``reduced_unit`` attribute (not H5MD ``unit``: see module docstring)."""
    unit = units.get(key, default)
    if unit is not None:
        dset.attrs["reduced_unit"] = str(unit)


def _read_provenance(group: h5py.Group) -> tuple[dict, int, dict, str]:
    a = group.attrs
    return (json.loads(a["parameters"]), int(a["seed"]), json.loads(a["units"]),
            str(a["package_version"]))


def _author_name() -> str:
    try:
        return getpass.getuser()
    except Exception:  # pragma: no cover - no user database (containers)
        return "unknown"


def _growable(group: h5py.Group, name: str, tail: tuple, dtype, **kwargs) -> h5py.Dataset:
    """An empty dataset of shape (0, *tail) that grows along axis 0."""
    row_bytes = int(np.prod(tail, dtype=np.int64)) * np.dtype(dtype).itemsize
    # One frame per chunk for big frames; ~64 kB chunks for small rows.
    rows = max(1, min(4096, (64 * 1024) // max(row_bytes, 1)))
    return group.create_dataset(name, shape=(0, *tail), maxshape=(None, *tail),
                                chunks=(rows, *tail), dtype=dtype, **kwargs)


def _append(dset: h5py.Dataset, value) -> None:
    n = dset.shape[0]
    dset.resize(n + 1, axis=0)
    dset[n] = value


class _AppendingFile:
    """An HDF5 file held open for appending (``self._f``); a context manager."""

    def close(self) -> None:
        if self._f.id.valid:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class H5MDWriter(_AppendingFile):
    """Write an EDMD trajectory as an H5MD 1.1 file MDAnalysis can read.

    Parameters
    ----------
    path : str or path-like
        Output file (overwritten).
    box_length : float or (3,) array
        Edge length(s) L of the periodic box, in sigma.
    species : (N,) int array
        0 = gas, 1 = tracer (stored as int8).
    masses, radii : (N,) float arrays
        Particle masses (units of m) and radii (units of sigma; gas radius 1/2).
    parameters : dict
        The run's parameters (JSON-serialisable), stored in ``/parameters``.
    seed : int
        The run's seed.
    units : dict
        The unit system, e.g. ``{"length": "sigma", "mass": "m", "time": ...}``.

    Use as a context manager; ``write_frame`` appends and flushes one frame.
    """

    def __init__(self, path, box_length, species, masses, radii, parameters: dict,
                 seed: int, units: dict):
        species = np.asarray(species)
        if species.ndim != 1 or species.shape[0] < 1:
            raise ValueError(f"species must be a non-empty 1-d array, got shape {species.shape}")
        n = species.shape[0]
        if not np.all((species == GAS) | (species == TRACER)):
            raise ValueError(f"species must hold only {GAS} (gas) and {TRACER} (tracer), "
                             f"got values {np.unique(species).tolist()}")
        masses = np.asarray(masses, dtype=np.float64)
        radii = np.asarray(radii, dtype=np.float64)
        for name, arr in (("masses", masses), ("radii", radii)):
            if arr.shape != (n,):
                raise ValueError(f"{name} must have shape ({n},) like species, got {arr.shape}")
            if not np.all(np.isfinite(arr) & (arr > 0)):
                raise ValueError(f"{name} must be finite and > 0")
        edges = np.broadcast_to(np.asarray(box_length, dtype=np.float64), (3,)).copy()
        if not np.all(np.isfinite(edges) & (edges > 0)):
            raise ValueError(f"box_length must be finite and > 0, got {box_length!r}")

        seed = _check_provenance(parameters, seed, units)

        self.path = str(path)
        self.n_particles = n
        self.box_edges = edges
        self._f = h5py.File(self.path, "w")
        f = self._f
        try:
            h5md = f.create_group("h5md")
            h5md.attrs["version"] = np.array([1, 1], dtype=np.int32)
            f.create_group("h5md/author").attrs["name"] = _author_name()
            creator = f.create_group("h5md/creator")
            creator.attrs["name"] = "hcs-tracer"
            creator.attrs["version"] = __version__

            traj = f.create_group(_PARTICLES)
            box = traj.create_group("box")
            box.attrs["dimension"] = np.int32(3)
            box.attrs["boundary"] = np.array(["periodic"] * 3, dtype=h5py.string_dtype("ascii"))

            pos = traj.create_group("position")
            self._step = _growable(pos, "step", (), np.int64)
            self._time = _growable(pos, "time", (), np.float64)
            self._position = _growable(pos, "value", (n, 3), np.float64)
            self._edges = self._element(box.create_group("edges"), (3,), np.float64)
            self._image = self._element(traj.create_group("image"), (n, 3), np.int32)
            self._velocity = self._element(traj.create_group("velocity"), (n, 3), np.float64)
            self._physical_time = self._element(f.create_group("observables/physical_time"),
                                                (), np.float64)
            traj.create_dataset("species", data=species.astype(np.int8))
            traj["species"].attrs["names"] = np.array(SPECIES_NAMES,
                                                      dtype=h5py.string_dtype("ascii"))
            traj.create_dataset("mass", data=masses)
            traj.create_dataset("radius", data=radii)

            _mark_unit(self._time, units, "time")
            _mark_unit(self._position, units, "length", "sigma")
            _mark_unit(self._edges, units, "length", "sigma")
            _mark_unit(traj["radius"], units, "length", "sigma")
            _mark_unit(traj["mass"], units, "mass", "m")
            _mark_unit(self._velocity, units, "velocity")
            _mark_unit(self._physical_time, units, "physical_time", units.get("time"))

            params = f.create_group("parameters")
            _write_provenance(params, parameters, seed, units)
            params.attrs["box_length"] = edges
            params.attrs["n_particles"] = n
            params.attrs["n_tracers"] = int(np.count_nonzero(species == TRACER))
            f.flush()
        except BaseException:
            f.close()
            raise

    def _element(self, group: h5py.Group, tail: tuple, dtype) -> h5py.Dataset:
        """A time-dependent H5MD element sharing step/time with ``position``."""
        group["step"] = self._step
        group["time"] = self._time
        return _growable(group, "value", tail, dtype)

    @property
    def n_frames(self) -> int:
        return int(self._step.shape[0])

    def write_frame(self, step: int, time: float, positions, images, velocities,
                    physical_time: float) -> None:
        """Append one frame and flush it to disk.

        ``positions`` (N, 3) wrapped into [0, L); ``images`` (N, 3) integer
        box counts (unwrapped = positions + images * L); ``velocities`` (N, 3);
        ``time`` the MD time, ``physical_time`` the HCS time.
        """
        if not self._f.id.valid:
            raise ValueError(f"write_frame on a closed H5MDWriter ({self.path})")
        n = self.n_particles
        positions = np.asarray(positions, dtype=np.float64)
        images = np.asarray(images)
        velocities = np.asarray(velocities, dtype=np.float64)
        for name, arr in (("positions", positions), ("images", images), ("velocities", velocities)):
            if arr.shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3), got {arr.shape}")
        if not np.issubdtype(images.dtype, np.integer):
            raise ValueError(f"images must be an integer array, got dtype {images.dtype}")
        if not (np.all(positions >= 0.0) and np.all(positions < self.box_edges)):
            raise ValueError("positions must be wrapped into [0, box_length) "
                             f"(found range [{positions.min()}, {positions.max()}])")
        if self.n_frames and not time >= self._time[-1]:
            raise ValueError(f"time must not decrease between frames: {time} after {self._time[-1]}")
        _append(self._position, positions)
        _append(self._image, images.astype(np.int32))
        _append(self._velocity, velocities)
        _append(self._edges, self.box_edges)
        _append(self._physical_time, float(physical_time))
        _append(self._step, int(step))
        _append(self._time, float(time))
        self._f.flush()


@dataclass(frozen=True)
class Trajectory:
    """A trajectory file read into numpy arrays (``read_frames``).

    ``positions`` are wrapped; ``unwrapped_positions`` adds ``images * box``.
    """

    step: np.ndarray            # (F,) int64
    time: np.ndarray            # (F,) MD time
    physical_time: np.ndarray   # (F,) HCS time
    positions: np.ndarray       # (F, N, 3) wrapped into [0, L)
    images: np.ndarray          # (F, N, 3) int32
    velocities: np.ndarray      # (F, N, 3)
    box: np.ndarray             # (F, 3) edge lengths
    species: np.ndarray         # (N,) int8, 0 gas / 1 tracer
    masses: np.ndarray          # (N,)
    radii: np.ndarray           # (N,)
    parameters: dict
    seed: int
    units: dict
    package_version: str

    @property
    def n_frames(self) -> int:
        return int(self.step.shape[0])

    @property
    def unwrapped_positions(self) -> np.ndarray:
        return self.positions + self.images * self.box[:, None, :]


def read_frames(path, frames=None) -> Trajectory:
    """Read a trajectory written by :class:`H5MDWriter` into numpy arrays.

    ``frames``: optional index, slice or index array along the frame axis
    (all frames by default).  A file left unclosed by an interrupted run reads
    up to its last complete frame.
    """
    sel = slice(None) if frames is None else frames
    with h5py.File(path, "r") as f:
        if _PARTICLES not in f:
            raise ValueError(f"{path} has no /{_PARTICLES} group: not an hcs-tracer H5MD trajectory")
        t = f[_PARTICLES]
        # min: robust to a file whose last frame was cut short mid-write.
        n = min(t[name].shape[0] for name in ("position/time", "position/value",
                                               "image/value", "velocity/value"))
        idx = np.arange(n)[sel]

        def get(name):
            return t[name][:n][idx]

        parameters, seed, units, pkg = _read_provenance(f["parameters"])
        return Trajectory(
            step=get("position/step"), time=get("position/time"),
            physical_time=f["observables/physical_time/value"][:n][idx],
            positions=get("position/value"), images=get("image/value"),
            velocities=get("velocity/value"), box=get("box/edges/value"),
            species=t["species"][()], masses=t["mass"][()], radii=t["radius"][()],
            parameters=parameters, seed=seed, units=units, package_version=pkg,
        )


def universe(path):
    """An ``MDAnalysis.Universe`` of a trajectory, with types, masses and radii.

    Types are ``"gas"`` / ``"tracer"``.  Positions are the wrapped ones (the
    file's ``image`` element, e.g. via :func:`read_frames`, unwraps them);
    ``u.trajectory.ts.data["physical_time"]`` is the HCS time of the frame.
    MDAnalysis holds coordinates as float32.

    A bare ``mda.Universe(path)`` does not work with reduced units (no unit
    MDAnalysis knows), hence the empty-topology route with
    ``convert_units=False``.
    """
    import MDAnalysis as mda  # slow import; only needed here

    with h5py.File(path, "r") as f:
        if _PARTICLES not in f:
            raise ValueError(f"{path} has no /{_PARTICLES} group: not an hcs-tracer H5MD trajectory")
        t = f[_PARTICLES]
        species = t["species"][()]
        masses = t["mass"][()]
        radii = t["radius"][()]
        if t["position/value"].shape[0] == 0:
            raise ValueError(f"{path} holds no frames yet (the run wrote none before it stopped)")
    u = mda.Universe.empty(species.shape[0], trajectory=False)
    u.load_new(str(path), format="H5MD", convert_units=False)
    u.add_TopologyAttr("types", np.asarray(SPECIES_NAMES, dtype=object)[species.astype(np.intp)])
    u.add_TopologyAttr("masses", masses)
    u.add_TopologyAttr("radii", radii)
    return u


class CollisionLogWriter(_AppendingFile):
    """Append tracer--gas collision rows to an HDF5 log (optionally a subset of tracers).

    Layout::

        /            attrs: format="hcs-tracer-collision-log", parameters (JSON),
                            seed, units (JSON), package_version, created, command,
                            tracers (logged tracer indices, or absent = all)
        /tracer (n,) int64   /time (n,)   /physical_time (n,)
        /position (n, 3)     /v_pre (n, 3)   /v_post (n, 3)

    ``append`` flushes, so an interrupted run keeps every appended chunk.
    """

    def __init__(self, path, parameters: dict, seed: int, units: dict, tracers=None):
        self.path = str(path)
        if tracers is not None:
            tracers = np.unique(np.asarray(tracers, dtype=np.int64))
            if tracers.ndim != 1 or tracers.size == 0 or tracers[0] < 0:
                raise ValueError("tracers must be a non-empty list of non-negative tracer indices, "
                                 f"got {tracers!r}")
        self.tracers = tracers
        seed = _check_provenance(parameters, seed, units)
        self._f = h5py.File(self.path, "w")
        try:
            self._f.attrs["format"] = _LOG_FORMAT
            _write_provenance(self._f["/"], parameters, seed, units)
            if tracers is not None:
                self._f.attrs["tracers"] = tracers
            self._d = {
                "tracer": _growable(self._f, "tracer", (), np.int64),
                "time": _growable(self._f, "time", (), np.float64),
                "physical_time": _growable(self._f, "physical_time", (), np.float64),
                "position": _growable(self._f, "position", (3,), np.float64),
                "v_pre": _growable(self._f, "v_pre", (3,), np.float64),
                "v_post": _growable(self._f, "v_post", (3,), np.float64),
            }
            self._f.flush()
        except BaseException:
            self._f.close()
            raise

    @property
    def n_rows(self) -> int:
        return int(self._d["tracer"].shape[0])

    def append(self, events: CollisionEvents, physical_time=None) -> int:
        """Append the rows of ``events`` (of the logged tracers); returns rows written.

        ``physical_time`` (n,) is the HCS time of each row; it defaults to
        ``events.time`` (no velocity rescaling).
        """
        if not self._f.id.valid:
            raise ValueError(f"append on a closed CollisionLogWriter ({self.path})")
        n = len(events)
        phys = events.time if physical_time is None else np.asarray(physical_time, dtype=np.float64)
        if phys.shape != (n,):
            raise ValueError(f"physical_time must have shape ({n},), got {phys.shape}")
        keep = slice(None) if self.tracers is None else np.isin(events.tracer, self.tracers)
        rows = {"tracer": events.tracer[keep], "time": events.time[keep],
                "physical_time": phys[keep], "position": events.position[keep],
                "v_pre": events.v_pre[keep], "v_post": events.v_post[keep]}
        k = int(rows["tracer"].shape[0])
        if k:
            start = self.n_rows
            for name in _LOG_FIELDS:
                self._d[name].resize(start + k, axis=0)
                self._d[name][start:start + k] = rows[name]
            self._f.flush()
        return k


def read_collision_log(path, *, physical_time: bool = False):
    """The rows of a collision log as :class:`CollisionEvents`.

    With ``physical_time=True`` returns ``(events, physical_time_array)``.
    """
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != _LOG_FORMAT:
            raise ValueError(f"{path} is not an hcs-tracer collision log "
                             f"(no format={_LOG_FORMAT!r} attribute)")
        n = min(f[name].shape[0] for name in _LOG_FIELDS)
        events = CollisionEvents(f["tracer"][:n], f["time"][:n], f["position"][:n],
                                 f["v_pre"][:n], f["v_post"][:n])
        if physical_time:
            return events, f["physical_time"][:n]
        return events


def read_collision_log_metadata(path) -> dict:
    """Parameters, seed, units, version (and logged tracers) of a collision log."""
    with h5py.File(path, "r") as f:
        parameters, seed, units, pkg = _read_provenance(f["/"])
        tracers = f.attrs["tracers"] if "tracers" in f.attrs else None
        return {"parameters": parameters, "seed": seed, "units": units,
                "package_version": pkg, "tracers": tracers, "n_rows": int(f["tracer"].shape[0])}
