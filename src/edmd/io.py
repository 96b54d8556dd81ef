"""Trajectory and collision-log files of the event-driven simulator.

Trajectories are H5MD 1.1 files (HDF5) that MDAnalysis reads; collision logs
are plain HDF5 tables of :class:`analysis.CollisionEvents` rows.  Every file
records the run's parameters, seed, units and the package version, so a file
alone says what produced it.

Units are reduced: gas diameter sigma = 1, gas mass m = 1; velocities and MD
time in the units of the run (``units`` argument, stored verbatim).

Two clocks.  The simulator rescales all velocities by a common factor now and
then to keep the gas temperature O(1); for hard spheres that changes only the
clock.  *MD time* is the clock of the rescaled dynamics (the H5MD ``time`` of
every element); *HCS time* (``physical_time``) is the clock of the freely
cooling gas, d(HCS time) = Lambda d(MD time), Lambda the product of the
rescaling factors so far.  Positions are the same on both clocks; stored
velocities are on the MD clock (physical velocity = velocity / Lambda).

Trajectory layout (``H5MDWriter``)::

    /h5md                      attrs: version = [1, 1]
        author                 attrs: name
        creator                attrs: name = "hcs-tracer", version
    /particles/trajectory      (MDAnalysis requires this name for a bare Universe)
        box                    attrs: dimension = 3, boundary = ["periodic"] * 3
            edges/{step,time,value (F, 3)}
        position/{step,time,value (F, N, 3)}   wrapped into [0, L)
        image/{step,time,value (F, N, 3) int32} unwrapped = position + image * L
        velocity/{step,time,value (F, N, 3)}   MD clock
        species  (N,) int8      0 = gas, 1 = tracer (a counted tracer, in every mode)
        mass     (N,) f8
        radius   (N,) f8        (not an H5MD name; read into MDAnalysis radii)
    /observables/physical_time/{step,time,value (F,)}
                               HCS time of the frame
    /parameters                attrs: parameters (JSON) and one attribute per
                               scalar parameter, seed, units (JSON),
                               package_version, created, command, box_length,
                               n_particles, n_tracers, dimension, status

Hard disks (run parameter ``dimension`` = 2, also the attribute ``dimension`` of
``/parameters``): MDAnalysis reads only 3-D H5MD boxes (it refuses a box
``dimension`` other than 3), so a disk trajectory is written as the same 3-D file:
box ``dimension`` = 3, edges (L, L, L) (the third edge equal to the square's side,
so that no periodic image along z comes closer than L and every MDAnalysis
neighbour search accepts the cutoffs it would in the plane), every z, z image and
v_z exactly 0.  Quantities normalised by the box volume must use the area L^2
(the product of the first two edges) instead.

Tracer k of a collision log is the k-th particle (in index order) whose
species is 1.  ``status`` is "writing" while the writer has the file open,
"complete" once it closed it normally and "interrupted (<exception>)" when it
closed it while an exception (e.g. KeyboardInterrupt) was on its way; a file
still saying "writing" after its writer stopped was cut short (the process was
killed): it holds every frame flushed before.

All ``step`` and ``time`` datasets are the same HDF5 objects (hard links to
``position/step`` and ``position/time``), as H5MD allows.  Every
time-dependent dataset is chunked and resizable; each ``write_frame`` appends
one frame (``position`` last) and flushes the file, so an interrupted run keeps
every frame written before it stopped; readers take the shortest element as
the number of whole frames.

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
from analysis.files import open_hdf5, package_version

__all__ = [
    "H5MDWriter",
    "Trajectory",
    "read_frames",
    "describe",
    "is_trajectory",
    "universe",
    "CLOCKS",
    "CollisionLogWriter",
    "read_collision_log",
    "read_collision_log_metadata",
    "GAS",
    "TRACER",
    "SPECIES_NAMES",
    "STATUS_WRITING",
    "STATUS_COMPLETE",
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


# attributes of the files themselves, never a parameter's typed copy ("tracers": the tracers a
# collision log keeps; the parameter of that name, a count, stays in the JSON "parameters")
_RESERVED = ("parameters", "seed", "units", "package_version", "created", "command", "format",
             "status", "tracers")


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
    a["package_version"] = package_version()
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


STATUS_WRITING = "writing"
STATUS_COMPLETE = "complete"


class _AppendingFile:
    """An HDF5 file held open for appending (``self._f``); a context manager.

    ``self._status`` (the attributes of the group that holds the provenance) says
    "writing" from creation and is set once more by :meth:`close`.
    """

    def _start_status(self, attrs) -> None:
        self._status = attrs
        attrs["status"] = STATUS_WRITING

    def close(self) -> None:
        """Close the file; its ``status`` becomes "complete", or "interrupted (<exception>)"
        when called while an exception propagates (a simulator's ``finally``)."""
        if self._f.id.valid:
            pending = sys.exc_info()[0]
            self._status["status"] = (STATUS_COMPLETE if pending is None
                                      else f"interrupted ({pending.__name__})")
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
    dimension : 3 or 2
        2: hard disks in the plane z = 0 (module docstring): every frame's z, z image
        and v_z must be 0.

    Use as a context manager; ``write_frame`` appends and flushes one frame.
    """

    def __init__(self, path, box_length, species, masses, radii, parameters: dict,
                 seed: int, units: dict, dimension: int = 3):
        if dimension not in (2, 3):
            raise ValueError(f"dimension must be 2 or 3, got {dimension!r}")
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
        self.dimension = int(dimension)
        self._f = h5py.File(self.path, "w")
        f = self._f
        try:
            h5md = f.create_group("h5md")
            h5md.attrs["version"] = np.array([1, 1], dtype=np.int32)
            f.create_group("h5md/author").attrs["name"] = _author_name()
            creator = f.create_group("h5md/creator")
            creator.attrs["name"] = "hcs-tracer"
            creator.attrs["version"] = package_version()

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
            params.attrs["dimension"] = np.int32(dimension)
            self._start_status(params.attrs)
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
        return int(self._position.shape[0])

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
        if self.dimension == 2 and (np.any(positions[:, 2] != 0) or np.any(images[:, 2] != 0)
                                    or np.any(velocities[:, 2] != 0)):
            raise ValueError("hard disks: every z, z image and v_z must be 0 (the plane z = 0)")
        if not (np.all(positions >= 0.0) and np.all(positions < self.box_edges)):
            raise ValueError("positions must be wrapped into [0, box_length) "
                             f"(found range [{positions.min()}, {positions.max()}])")
        if self.n_frames and not time >= self._time[-1]:
            raise ValueError(f"time must not decrease between frames: {time} after {self._time[-1]}")
        # position last: MDAnalysis counts frames by position/value alone
        _append(self._step, int(step))
        _append(self._time, float(time))
        _append(self._image, images.astype(np.int32))
        _append(self._velocity, velocities)
        _append(self._edges, self.box_edges)
        _append(self._physical_time, float(physical_time))
        _append(self._position, positions)
        self._f.flush()


# Everything a trajectory must hold to be read; (F,...) elements are cut to the shortest.
_TIME_DEPENDENT = ("position/step", "position/time", "position/value", "image/value",
                   "velocity/value", "box/edges/value")
_PER_PARTICLE = ("species", "mass", "radius")
_PHYSICAL_TIME = "observables/physical_time/value"


def is_trajectory(f: h5py.File) -> bool:
    """True if the open file has the groups of an H5MD trajectory (``h5md``, ``particles``)."""
    return "h5md" in f and isinstance(f.get("particles"), h5py.Group)


def _checked_trajectory(f: h5py.File, path) -> h5py.Group:
    """The ``/particles/trajectory`` group, after checking that every element is there."""
    what = "an hcs-tracer H5MD trajectory"
    if not is_trajectory(f):
        raise ValueError(f"{path} is an HDF5 file but not {what} (no /h5md and /particles groups)")
    missing = [f"/{_PARTICLES}/{name}" for name in _TIME_DEPENDENT + _PER_PARTICLE
               if not isinstance(f.get(f"{_PARTICLES}/{name}"), h5py.Dataset)]
    if not isinstance(f.get(_PHYSICAL_TIME), h5py.Dataset):
        missing.append("/" + _PHYSICAL_TIME)
    if not isinstance(f.get("parameters"), h5py.Group):
        missing.append("/parameters")
    else:
        missing += [f"/parameters@{key}" for key in ("parameters", "seed", "units",
                                                       "package_version")
                    if key not in f["parameters"].attrs]
    if missing:
        raise ValueError(f"{path} is H5MD but not {what}: {', '.join(missing[:3])}"
                         f"{' ...' if len(missing) > 3 else ''} missing")
    return f[_PARTICLES]


def _whole_frames(f: h5py.File) -> tuple[int, int]:
    """(whole frames, longest element): a frame counts once every element holds it."""
    t = f[_PARTICLES]
    lengths = [t[name].shape[0] for name in _TIME_DEPENDENT] + [f[_PHYSICAL_TIME].shape[0]]
    return min(lengths), max(lengths)


def _read_checked(path, read, kind="trajectory"):
    """``read(f)`` on the trajectory (or collision log) at ``path``, after checking that it is
    one; any lookalike or damage as one ValueError naming the file."""
    what, check = {"trajectory": ("an hcs-tracer H5MD trajectory", _checked_trajectory),
                   "collision log": ("an hcs-tracer collision log", _checked_log)}[kind]
    with open_hdf5(path, what) as f:
        check(f, path)
        try:
            return read(f)
        except (KeyError, TypeError, IndexError, OSError, RuntimeError,
                json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: unreadable {kind} ({type(exc).__name__}: {exc}); "
                             "it is damaged or was not written by hcs-tracer") from None


@dataclass(frozen=True)
class Trajectory:
    """A trajectory file read into numpy arrays (``read_frames``).

    ``positions`` are wrapped; ``unwrapped_positions`` adds ``images * box``.
    ``status`` is the writer's (module docstring); ``complete`` is ``status ==
    "complete"``; a file cut short holds its whole frames only.
    """

    step: np.ndarray            # (F,) int64
    time: np.ndarray            # (F,) MD time
    physical_time: np.ndarray   # (F,) HCS time
    positions: np.ndarray       # (F, N, 3) wrapped into [0, L)
    images: np.ndarray          # (F, N, 3) int32
    velocities: np.ndarray      # (F, N, 3) MD clock
    box: np.ndarray             # (F, 3) edge lengths
    species: np.ndarray         # (N,) int8, 0 gas / 1 tracer
    masses: np.ndarray          # (N,)
    radii: np.ndarray           # (N,)
    parameters: dict
    seed: int
    units: dict
    package_version: str
    status: str = STATUS_COMPLETE

    @property
    def n_frames(self) -> int:
        return int(self.step.shape[0])

    @property
    def complete(self) -> bool:
        return self.status == STATUS_COMPLETE

    @property
    def unwrapped_positions(self) -> np.ndarray:
        return self.positions + self.images * self.box[:, None, :]


def _status(attrs) -> str:
    s = attrs.get("status")
    return "not recorded" if s is None else str(s.decode() if isinstance(s, bytes) else s)


def read_frames(path, frames=None) -> Trajectory:
    """Read a trajectory written by :class:`H5MDWriter` into numpy arrays.

    ``frames``: optional index, slice or index array along the frame axis
    (all frames by default).  A file cut short (its writer killed) reads up to
    its last whole frame; its ``status`` says so.  A file that is not such a
    trajectory, or is damaged, raises ValueError naming it.
    """
    sel = slice(None) if frames is None else frames

    def read(f):
        t = f[_PARTICLES]
        n, _ = _whole_frames(f)
        idx = np.arange(n)[sel]

        def get(name):
            return f[name][:n][idx]

        parameters, seed, units, pkg = _read_provenance(f["parameters"])
        p = _PARTICLES + "/"
        return Trajectory(
            step=get(p + "position/step"), time=get(p + "position/time"),
            physical_time=get(_PHYSICAL_TIME),
            positions=get(p + "position/value"), images=get(p + "image/value"),
            velocities=get(p + "velocity/value"), box=get(p + "box/edges/value"),
            species=t["species"][()], masses=t["mass"][()], radii=t["radius"][()],
            parameters=parameters, seed=seed, units=units, package_version=pkg,
            status=_status(f["parameters"].attrs),
        )

    return _read_checked(path, read)


def _text(value):
    return value.decode() if isinstance(value, bytes) else value


def describe(path) -> dict:
    """What a trajectory holds, without reading its frames (``hcs-tracer inspect TRAJ.h5md``).

    Keys: ``kind`` ("trajectory"), ``status``, ``complete``, ``frames`` (whole
    frames), ``frames_partial`` (1 if an element holds one more, unfinished
    frame), ``particles``, ``species`` (per species: ``count`` and the distinct
    ``masses`` and ``radii``), ``n_tracers``, ``md_time`` and ``physical_time``
    ([first, last] frame; None without frames), ``box``, ``dimension`` (2 for hard
    disks in the plane z = 0, 3 otherwise), ``critical_length``
    and ``box_over_critical_length`` (L_c of the shear instability from alpha
    and density, :func:`theory.critical_length`; None when the parameters lack
    them), ``parameters``, ``seed``, ``units``, ``package_version``,
    ``created``, ``command``, ``creator``, ``h5md_version``.
    """
    def read(f):
        t = f[_PARTICLES]
        n, longest = _whole_frames(f)
        species = t["species"][()]
        masses, radii = t["mass"][()], t["radius"][()]
        groups = []
        for code, name in enumerate(SPECIES_NAMES):
            sel = species == code
            if np.any(sel):
                groups.append({"name": name, "count": int(np.count_nonzero(sel)),
                               "masses": np.unique(masses[sel]).tolist(),
                               "radii": np.unique(radii[sel]).tolist()})
        parameters, seed, units, pkg = _read_provenance(f["parameters"])
        a = f["parameters"].attrs

        def span(name):
            return [float(f[name][0]), float(f[name][n - 1])] if n else None

        box = (t["box/edges/value"][n - 1] if n else np.asarray(a.get("box_length", np.nan)))
        box = np.broadcast_to(np.asarray(box, dtype=np.float64), (3,))
        lc = _critical_length(parameters)
        status = _status(a)
        d = int(a.get("dimension", (parameters or {}).get("dimension", 3)))
        return {
            "kind": "trajectory", "path": str(path), "status": status,
            "complete": status == STATUS_COMPLETE, "frames": int(n),
            "frames_partial": int(longest - n),
            "particles": int(species.shape[0]), "species": groups,
            "n_tracers": int(np.count_nonzero(species == TRACER)),
            "steps": [int(t["position/step"][0]), int(t["position/step"][n - 1])] if n else None,
            "md_time": span(_PARTICLES + "/position/time"),
            "physical_time": span(_PHYSICAL_TIME),
            "box": box.tolist(), "dimension": d, "critical_length": lc,
            "box_over_critical_length": float(box.max() / lc) if lc else None,
            "parameters": parameters, "seed": seed, "units": units, "package_version": pkg,
            "created": _text(a.get("created")), "command": _text(a.get("command")),
            "creator": {k: _text(v) for k, v in f["h5md/creator"].attrs.items()}
            if "h5md/creator" in f else {},
            "h5md_version": np.asarray(f["h5md"].attrs.get("version", [])).tolist(),
        }

    return _read_checked(path, read)


def _critical_length(parameters: dict):
    """L_c in sigma from the run's alpha, density and dimension (None when alpha or density
    is missing; a run without ``dimension`` holds spheres)."""
    import math

    import theory

    try:
        alpha, density = float(parameters["alpha"]), float(parameters["density"])
        d = int(parameters.get("dimension", 3))
        lc = float(theory.critical_length(alpha, dimension=d)) * float(
            theory.mean_free_path(density, dimension=d))
    except (KeyError, TypeError, ValueError):
        return None
    return lc if math.isfinite(lc) else None


class _ClockAndImages:
    """MDAnalysis on-the-fly transformation: unwrapped positions and the chosen clock in ts.time.

    Reads the frame's ``image`` (and HCS time) from the file; keeps the MD time in
    ``ts.data["md_time"]``.  Picklable (the HDF5 handle is reopened on demand).
    """

    def __init__(self, path, unwrap: bool, clock: str, times: np.ndarray):
        self.path = str(path)
        self.unwrap = unwrap
        self.clock = clock
        self.times = times
        spacing = np.diff(times)
        # ts.dt: the frame spacing when it is uniform on this clock, NaN when it is not (not
        # MDAnalysis's silent 1.0); EinsteinMSD itself uses the frames' ts.time
        uniform = spacing.size and np.allclose(spacing, spacing[0], rtol=1e-9, atol=0.0)
        self.dt = float(spacing[0]) if uniform else float("nan")
        self._f = None

    def __getstate__(self):
        return {k: v for k, v in vars(self).items() if k != "_f"} | {"_f": None}

    def __call__(self, ts):
        ts.data["md_time"] = ts.time
        if self.clock == "physical":
            ts.time = float(self.times[ts.frame])
        ts.data["dt"] = self.dt
        if self.unwrap:
            if self._f is None or not self._f.id.valid:
                self._f = h5py.File(self.path, "r")
            image = self._f[_PARTICLES + "/image/value"][ts.frame]
            ts.positions = ts.positions.astype(np.float64) + image * ts.dimensions[:3]
        return ts


CLOCKS = ("md", "physical")


def universe(path, unwrap: bool = True, clock: str = "md"):
    """An ``MDAnalysis.Universe`` of a trajectory, with types, masses and radii.

    Types are ``"gas"`` / ``"tracer"`` (the counted tracers, also when every
    particle is one).  ``unwrap=True`` (default) gives unwrapped positions
    (``position + image * L``, what ``MDAnalysis.analysis.msd.EinsteinMSD``
    needs); ``unwrap=False`` the stored ones, wrapped into the box.

    ``clock`` sets ``ts.time``: ``"md"`` (default) the MD time, the file's own
    H5MD time, on which frames written with ``frame_clock="md"`` are evenly
    spaced; ``"physical"`` the HCS time of the cooling gas (frames written with
    ``frame_clock="physical"`` are evenly spaced on it).  Either way
    ``ts.data["md_time"]`` and ``ts.data["physical_time"]`` hold both, and
    ``ts.dt`` is the frame spacing when it is uniform on the chosen clock (NaN
    otherwise).
    Velocities stay on the MD clock.  MDAnalysis holds coordinates as float32
    (~1e-7 relative).  A file cut short opens with its whole frames.

    A bare ``mda.Universe(path)`` does not work with reduced units (no unit
    MDAnalysis knows), hence the empty-topology route with
    ``convert_units=False``.
    """
    import MDAnalysis as mda  # slow import; only needed here

    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {', '.join(map(repr, CLOCKS))}; got {clock!r}")

    def read(f):
        t = f[_PARTICLES]
        n, _ = _whole_frames(f)
        times = f[_PHYSICAL_TIME if clock == "physical" else _PARTICLES + "/position/time"][:n]
        return t["species"][()], t["mass"][()], t["radius"][()], n, times

    species, masses, radii, n, times = _read_checked(path, read)
    if n == 0:
        raise ValueError(f"{path} holds no frames yet (the run wrote none before it stopped)")
    u = mda.Universe.empty(species.shape[0], trajectory=False)
    u.load_new(str(path), format="H5MD", convert_units=False)
    u.add_TopologyAttr("types", np.asarray(SPECIES_NAMES, dtype=object)[species.astype(np.intp)])
    u.add_TopologyAttr("masses", masses)
    u.add_TopologyAttr("radii", radii)
    u.trajectory.add_transformations(_ClockAndImages(path, unwrap, clock, times))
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
            self._start_status(self._f.attrs)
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


def _checked_log(f: h5py.File, path) -> None:
    if f.attrs.get("format") != _LOG_FORMAT:
        raise ValueError(f"{path} is not an hcs-tracer collision log "
                         f"(no format={_LOG_FORMAT!r} attribute)")
    missing = [name for name in _LOG_FIELDS if not isinstance(f.get(name), h5py.Dataset)]
    missing += [f"@{key}" for key in ("parameters", "seed", "units", "package_version")
                if key not in f.attrs]
    if missing:
        raise ValueError(f"{path} is marked as a collision log but lacks {', '.join(missing)}: "
                         "it is damaged or was not written by hcs-tracer")


def read_collision_log(path, *, physical_time: bool = False):
    """The rows of a collision log as :class:`CollisionEvents`.

    With ``physical_time=True`` returns ``(events, physical_time_array)``.
    """
    def read(f):
        n = min(f[name].shape[0] for name in _LOG_FIELDS)
        events = CollisionEvents(f["tracer"][:n], f["time"][:n], f["position"][:n],
                                 f["v_pre"][:n], f["v_post"][:n])
        if physical_time:
            return events, f["physical_time"][:n]
        return events

    return _read_checked(path, read, "collision log")


def read_collision_log_metadata(path) -> dict:
    """Parameters, seed, units, version, writer status, logged tracers (None = all), rows,
    and the [first, last] MD and HCS times of the rows (None when empty) of a collision log."""
    def read(f):
        parameters, seed, units, pkg = _read_provenance(f["/"])
        tracers = f.attrs["tracers"] if "tracers" in f.attrs else None
        n = min(f[name].shape[0] for name in _LOG_FIELDS)

        def span(name):
            return [float(f[name][0]), float(f[name][n - 1])] if n else None

        status = _status(f.attrs)
        return {"kind": "collision log", "path": str(path), "parameters": parameters,
                "seed": seed, "units": units, "package_version": pkg, "status": status,
                "complete": status == STATUS_COMPLETE, "tracers": tracers, "n_rows": int(n),
                "md_time": span("time"), "physical_time": span("physical_time"),
                "created": _text(f.attrs.get("created")), "command": _text(f.attrs.get("command"))}

    return _read_checked(path, read, "collision log")
