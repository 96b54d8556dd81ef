"""H5MD trajectories and collision logs of edmd.io, read back by MDAnalysis itself."""

import json
import os

import h5py
import numpy as np
import pytest

from analysis.events import CollisionEvents
from edmd.io import (
    CollisionLogWriter,
    H5MDWriter,
    describe,
    read_collision_log,
    read_collision_log_metadata,
    read_frames,
    universe,
)

N = 12
L = 7.5
N_FRAMES = 5
PARAMETERS = {"alpha": 0.8, "alpha0": 0.8, "mass_ratio": 2.0, "size_ratio": 0.5, "density": 0.01}
UNITS = {"length": "sigma", "mass": "m", "time": "MD time", "velocity": "sigma / MD time",
         "physical_time": "HCS time"}
SEED = 1234


def synthetic():
    """Known frames: irregular times, wrapped positions, images, velocities."""
    rng = np.random.default_rng(7)
    species = np.zeros(N, dtype=np.int8)
    species[[1, 5, 9]] = 1
    masses = np.where(species == 1, 2.0, 1.0)
    radii = np.where(species == 1, 0.25, 0.5)
    frames = []
    for k in range(N_FRAMES):
        frames.append(dict(
            step=100 * k + 3,
            time=0.37 * k ** 1.5,            # irregular spacing, as with rescaled velocities
            positions=rng.uniform(0.0, L, (N, 3)),
            images=rng.integers(-4, 5, (N, 3)),
            velocities=rng.normal(size=(N, 3)),
            physical_time=1.9 * k ** 1.2,
        ))
    return species, masses, radii, frames


def write(path, frames_to_write=None, close=True):
    species, masses, radii, frames = synthetic()
    w = H5MDWriter(path, L, species, masses, radii, PARAMETERS, SEED, UNITS)
    for fr in frames[:frames_to_write]:
        w.write_frame(**fr)
    if close:
        w.close()
    return species, masses, radii, frames


def test_mdanalysis_reads_synthetic_trajectory(tmp_path):
    path = tmp_path / "traj.h5md"
    species, masses, radii, frames = write(path)
    u = universe(path)
    assert u.atoms.n_atoms == N
    assert u.trajectory.n_frames == N_FRAMES
    assert list(u.atoms.types) == ["tracer" if s else "gas" for s in species]
    np.testing.assert_array_equal(u.atoms.masses, masses)
    np.testing.assert_array_equal(u.atoms.radii, radii)
    assert len(u.select_atoms("type tracer")) == 3
    for ts, fr in zip(u.trajectory, frames):
        np.testing.assert_allclose(ts.dimensions, [L, L, L, 90, 90, 90])
        assert ts.time == pytest.approx(fr["time"], rel=1e-12, abs=1e-12)
        assert ts.data["md_time"] == pytest.approx(fr["time"], rel=1e-12, abs=1e-12)
        assert ts.data["step"] == fr["step"]
        assert ts.data["physical_time"] == pytest.approx(fr["physical_time"], rel=1e-12)
        # unwrapped by default; MDAnalysis stores coordinates as float32: ~1e-7 relative
        unwrapped = fr["positions"] + L * fr["images"]
        np.testing.assert_allclose(ts.positions, unwrapped, rtol=0,
                                   atol=2e-7 * np.abs(unwrapped).max())
        np.testing.assert_allclose(ts.velocities, fr["velocities"], rtol=2e-7, atol=1e-7)
    assert np.isnan(u.trajectory.dt)  # irregular frame times: no frame spacing to report
    u.trajectory.close()

    wrapped = universe(path, unwrap=False)
    for ts, fr in zip(wrapped.trajectory, frames):
        np.testing.assert_allclose(ts.positions, fr["positions"], rtol=0, atol=L * 2e-7)
    physical = universe(path, clock="physical")
    for ts, fr in zip(physical.trajectory, frames):
        assert ts.time == fr["physical_time"]
        assert ts.data["md_time"] == pytest.approx(fr["time"], rel=1e-12, abs=1e-12)
    with pytest.raises(ValueError, match="clock"):
        universe(path, clock="hcs")


def test_universe_reports_the_uniform_frame_spacing(tmp_path):
    species, masses, radii, frames = synthetic()
    path = tmp_path / "even.h5md"
    with H5MDWriter(path, L, species, masses, radii, PARAMETERS, SEED, UNITS) as w:
        for k, fr in enumerate(frames):
            w.write_frame(**(fr | {"time": 0.5 + 0.25 * k}))
    u = universe(path)
    assert u.trajectory.dt == 0.25
    assert [ts.time for ts in u.trajectory] == pytest.approx([0.5 + 0.25 * k
                                                              for k in range(N_FRAMES)])


def test_read_frames_exact_and_unwrapped(tmp_path):
    path = tmp_path / "traj.h5md"
    species, masses, radii, frames = write(path)
    t = read_frames(path)
    assert t.n_frames == N_FRAMES
    np.testing.assert_array_equal(t.step, [fr["step"] for fr in frames])
    np.testing.assert_array_equal(t.time, [fr["time"] for fr in frames])
    np.testing.assert_array_equal(t.physical_time, [fr["physical_time"] for fr in frames])
    np.testing.assert_array_equal(t.positions, np.stack([fr["positions"] for fr in frames]))
    np.testing.assert_array_equal(t.images, np.stack([fr["images"] for fr in frames]))
    np.testing.assert_array_equal(t.velocities, np.stack([fr["velocities"] for fr in frames]))
    np.testing.assert_array_equal(t.box, np.full((N_FRAMES, 3), L))
    np.testing.assert_array_equal(t.species, species)
    unwrapped = np.stack([fr["positions"] + L * fr["images"] for fr in frames])
    np.testing.assert_allclose(t.unwrapped_positions, unwrapped, rtol=0, atol=1e-12)
    assert t.parameters == PARAMETERS and t.seed == SEED and t.units == UNITS
    assert read_frames(path, frames=slice(1, 3)).n_frames == 2


def test_h5md_layout_and_provenance(tmp_path):
    path = tmp_path / "traj.h5md"
    write(path)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["h5md"].attrs["version"], [1, 1])
        assert f["h5md/creator"].attrs["name"] == "hcs-tracer"
        assert "name" in f["h5md/author"].attrs
        box = f["particles/trajectory/box"]
        assert box.attrs["dimension"] == 3
        assert [b.decode() if isinstance(b, bytes) else b for b in box.attrs["boundary"]] == \
            ["periodic"] * 3
        # step/time shared (hard links) by every time-dependent element
        pos = f["particles/trajectory/position"]
        for element in ("velocity", "image", "box/edges"):
            assert f["particles/trajectory"][element]["time"] == pos["time"]
        assert f["observables/physical_time/step"] == pos["step"]
        assert pos["value"].maxshape == (None, N, 3)
        p = f["parameters"].attrs
        assert json.loads(p["parameters"]) == PARAMETERS
        assert p["seed"] == SEED and json.loads(p["units"]) == UNITS
        assert p["alpha"] == 0.8 and p["n_tracers"] == 3
        assert p["package_version"]


KILLED_WRITER = """
import sys
import numpy as np
from edmd.io import H5MDWriter
d = np.load(sys.argv[2])
w = H5MDWriter(sys.argv[1], float(d["L"]), d["species"], d["masses"], d["radii"],
               {"alpha": 0.8}, 5, {"length": "sigma"})
k = 0
while True:  # until killed
    f = k % len(d["positions"])
    w.write_frame(k, float(k), d["positions"][f], d["images"][f], d["velocities"][f], 2.0 * k)
    print(k + 1, flush=True)
    k += 1
"""


def killed_writer(tmp_path, frames_before_kill=3):
    """A trajectory whose writer process was killed with SIGKILL while writing frames.

    Returns (path, the synthetic frames it cycles through)."""
    import signal
    import subprocess
    import sys

    species, masses, radii, frames = synthetic()
    data = tmp_path / "frames.npz"
    np.savez(data, L=L, species=species, masses=masses, radii=radii,
             positions=np.stack([fr["positions"] for fr in frames]),
             images=np.stack([fr["images"] for fr in frames]),
             velocities=np.stack([fr["velocities"] for fr in frames]))
    path = tmp_path / "killed.h5md"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.join(os.path.dirname(__file__), "..", "src"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path), str(data)],
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        for _ in range(frames_before_kill):
            assert proc.stdout.readline().strip(), "the writer died before writing its frames"
        proc.send_signal(signal.SIGKILL)  # mid-write of a later frame, most likely
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    return path, frames


def test_killed_writer_leaves_its_whole_frames(tmp_path):
    """A writer killed by SIGKILL leaves a readable file: every whole frame, status 'writing'."""
    path, frames = killed_writer(tmp_path)
    t = read_frames(path)
    assert t.n_frames >= 3 and not t.complete and t.status == "writing"
    for k in range(t.n_frames):
        fr = frames[k % N_FRAMES]
        np.testing.assert_array_equal(t.positions[k], fr["positions"])
        np.testing.assert_array_equal(t.images[k], fr["images"])
        assert t.time[k] == k and t.physical_time[k] == 2.0 * k and t.step[k] == k
    d = describe(path)
    assert d["frames"] == t.n_frames and d["complete"] is False and d["status"] == "writing"
    u = universe(path)
    assert u.trajectory.n_frames == t.n_frames
    u.trajectory[-1]
    last = frames[(t.n_frames - 1) % N_FRAMES]
    np.testing.assert_allclose(u.atoms.positions, last["positions"] + L * last["images"],
                               atol=2e-7 * 5 * L)
    u.trajectory.close()


def test_writer_status_complete_or_interrupted(tmp_path):
    species, masses, radii, frames = synthetic()
    done = tmp_path / "done.h5md"
    with H5MDWriter(done, L, species, masses, radii, PARAMETERS, SEED, UNITS) as w:
        w.write_frame(**frames[0])
        assert read_frames(done).status == "writing"  # readable while open, says so
    assert read_frames(done).status == "complete" and read_frames(done).complete
    stopped = tmp_path / "stopped.h5md"
    with pytest.raises(KeyboardInterrupt):
        w = H5MDWriter(stopped, L, species, masses, radii, PARAMETERS, SEED, UNITS)
        try:  # what simulate does: close() in a finally
            w.write_frame(**frames[0])
            raise KeyboardInterrupt
        finally:
            w.close()
    t = read_frames(stopped)
    assert t.status == "interrupted (KeyboardInterrupt)" and not t.complete and t.n_frames == 1
    with CollisionLogWriter(tmp_path / "log.h5", PARAMETERS, SEED, UNITS) as log:
        pass
    assert read_collision_log_metadata(tmp_path / "log.h5")["status"] == "complete"


def test_describe(tmp_path):
    import theory

    path = tmp_path / "traj.h5md"
    species, masses, radii, frames = write(path)
    d = describe(path)
    assert d["kind"] == "trajectory" and d["complete"] and d["frames"] == N_FRAMES
    assert d["frames_partial"] == 0 and d["particles"] == N and d["n_tracers"] == 3
    assert d["species"] == [{"name": "gas", "count": 9, "masses": [1.0], "radii": [0.5]},
                            {"name": "tracer", "count": 3, "masses": [2.0], "radii": [0.25]}]
    assert d["md_time"] == [frames[0]["time"], frames[-1]["time"]]
    assert d["physical_time"] == [frames[0]["physical_time"], frames[-1]["physical_time"]]
    assert d["steps"] == [3, 403] and d["box"] == [L, L, L]
    lc = float(theory.critical_length(0.8)) / (np.sqrt(2.0) * np.pi * 0.01)
    assert d["critical_length"] == pytest.approx(lc, rel=1e-12)
    assert d["box_over_critical_length"] == pytest.approx(L / lc, rel=1e-12)
    assert d["parameters"] == PARAMETERS and d["seed"] == SEED and d["units"] == UNITS


def hdf5_maker(directory, files):
    """``make(name, build, word)``: an HDF5 file ``directory/name`` filled by ``build(f)``,
    listed in ``files`` with the word its error message must contain."""
    def make(name, build, word):
        path = directory / name
        with h5py.File(path, "w") as f:
            build(f)
        files.append((path, word))
    return make


def lookalike_files(directory):
    """HDF5 files that are not whole trajectories: (path, word the error must contain)."""
    files = []
    make = hdf5_maker(directory, files)

    make("plain.h5", lambda f: f.create_dataset("x", data=[1, 2]), "not an hcs-tracer")
    make("h5md_only.h5md", lambda f: (f.create_group("h5md"), f.create_group("particles/other")),
         "position/step")
    species, masses, radii, frames = synthetic()

    def no_parameters(f):
        f.create_group("h5md")
        for name in ("position/step", "position/time", "position/value", "image/value",
                     "velocity/value", "box/edges/value", "species", "mass", "radius"):
            f[f"particles/trajectory/{name}"] = np.zeros(3)
        f["observables/physical_time/value"] = np.zeros(3)

    make("no_parameters.h5md", no_parameters, "/parameters")
    (directory / "empty.h5md").write_bytes(b"")
    files.append((directory / "empty.h5md", "empty"))
    (directory / "text.h5md").write_text("not hdf5")
    files.append((directory / "text.h5md", "not an HDF5 file"))
    good = directory / "good.h5md"
    write(good)
    cut = directory / "truncated.h5md"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    files.append((cut, "truncated"))
    return files


def test_lookalike_trajectories_raise_one_value_error(tmp_path):
    for path, word in lookalike_files(tmp_path):
        for read in (read_frames, describe, universe):
            with pytest.raises(ValueError, match=word) as err:
                read(path)
            assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_no_upward_import_and_the_recorded_version(tmp_path):
    """edmd.io imports nothing of hcs_tracer; it records the installed distribution's version."""
    import importlib.metadata
    import subprocess
    import sys

    code = "import sys, edmd.io; print('hcs_tracer' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert out.stdout.strip() == "False"
    path = tmp_path / "traj.h5md"
    write(path)
    expected = importlib.metadata.version("hcs-tracer")
    import hcs_tracer
    assert hcs_tracer.__version__ == expected
    with h5py.File(path, "r") as f:
        assert f["h5md/creator"].attrs["version"] == expected
        assert f["parameters"].attrs["package_version"] == expected


@pytest.mark.parametrize("change, match", [
    (dict(species=np.full(N, 2)), "species"),
    (dict(masses=np.ones(N - 1)), "masses"),
    (dict(radii=-np.ones(N)), "radii"),
    (dict(box_length=0.0), "box_length"),
    (dict(seed=-1), "seed"),
])
def test_writer_rejects_bad_arguments(tmp_path, change, match):
    species, masses, radii, _ = synthetic()
    kw = dict(path=tmp_path / "bad.h5md", box_length=L, species=species, masses=masses,
              radii=radii, parameters=PARAMETERS, seed=SEED, units=UNITS)
    kw.update(change)
    with pytest.raises(ValueError, match=match):
        H5MDWriter(**kw)


def test_write_frame_rejects_unwrapped_positions(tmp_path):
    species, masses, radii, frames = synthetic()
    with H5MDWriter(tmp_path / "x.h5md", L, species, masses, radii, PARAMETERS, SEED, UNITS) as w:
        fr = dict(frames[0])
        fr["positions"] = fr["positions"] + L
        with pytest.raises(ValueError, match="wrapped"):
            w.write_frame(**fr)
        fr = dict(frames[0])
        fr["images"] = fr["images"] + 0.5
        with pytest.raises(ValueError, match="images"):
            w.write_frame(**fr)


def random_events(n, n_tracers, rng):
    return CollisionEvents(
        tracer=rng.integers(0, n_tracers, n).astype(np.int64),
        time=np.sort(rng.uniform(0, 10, n)),
        position=rng.normal(size=(n, 3)),
        v_pre=rng.normal(size=(n, 3)),
        v_post=rng.normal(size=(n, 3)),
    )


def test_collision_log_roundtrip_with_tracer_subset(tmp_path):
    rng = np.random.default_rng(3)
    chunks = [random_events(n, 6, rng) for n in (17, 0, 40)]
    phys = [2.0 * c.time for c in chunks]
    path = tmp_path / "log.h5"
    with CollisionLogWriter(path, PARAMETERS, SEED, UNITS, tracers=[4, 1]) as log:
        written = sum(log.append(c, physical_time=p) for c, p in zip(chunks, phys))
    allev = CollisionEvents.concatenate(chunks)
    keep = np.isin(allev.tracer, [1, 4])
    ev, pt = read_collision_log(path, physical_time=True)
    assert len(ev) == written == keep.sum()
    for name in ("tracer", "time", "position", "v_pre", "v_post"):
        np.testing.assert_array_equal(getattr(ev, name), getattr(allev, name)[keep])
    np.testing.assert_array_equal(pt, 2.0 * allev.time[keep])
    meta = read_collision_log_metadata(path)
    assert meta["parameters"] == PARAMETERS and meta["seed"] == SEED and meta["units"] == UNITS
    np.testing.assert_array_equal(meta["tracers"], [1, 4])
    # all tracers, physical time defaulting to the MD time
    with CollisionLogWriter(tmp_path / "all.h5", PARAMETERS, SEED, UNITS) as log:
        log.append(chunks[0])
    ev, pt = read_collision_log(tmp_path / "all.h5", physical_time=True)
    np.testing.assert_array_equal(ev.tracer, chunks[0].tracer)
    np.testing.assert_array_equal(pt, chunks[0].time)


# real tracer spheres: 30 of the 300 spheres of the box
DISTINCT = dict(alpha=0.8, alpha0=0.8, mass_ratio=2.0, size_ratio=1.0, gas_particles=270,
                tracers=30, tracer_model="real", density=0.05, tracer_collisions=400,
                equilibration=2.0, max_lag=4, msd_max_collisions=4)
# the tracer is a gas particle: every particle is counted
EQUAL = dict(DISTINCT, mass_ratio=1.0, gas_particles=300, tracers=None, tracer_collisions=3000)
# test particles beside 270 gas spheres
TEST = dict(DISTINCT, tracers=60, tracer_model="test", tracer_collisions=600)


@pytest.fixture(scope="module")
def edmd_runs(tmp_path_factory):
    """Short EDMD runs (seed 11) with trajectories: {"distinct"|"equal": (params, path)}."""
    from edmd import EDMDParameters, simulate

    out = {}
    for name, kw in (("distinct", DISTINCT), ("equal", EQUAL), ("test", TEST)):
        p = EDMDParameters(**kw)
        path = tmp_path_factory.mktemp(name) / "edmd.h5md"
        simulate(p, 11, trajectory=path, frame_interval=2.0)
        out[name] = (p, path)
    return out


def test_real_edmd_trajectory_opens_in_mdanalysis(edmd_runs):
    """A short EDMD run's trajectory: the last frame is the state of an independent rerun."""
    from edmd import EDMDSimulation

    p, path = edmd_runs["distinct"]
    t = read_frames(path)
    assert t.n_frames >= 3 and t.complete
    assert np.all(np.diff(t.time) > 0) and np.all(np.diff(t.physical_time) > 0)
    assert t.seed == 11 and t.parameters["alpha"] == 0.8 and t.parameters["gas_particles"] == 270

    # The dynamics is deterministic given the seed: rerun to the last frame's MD time.
    sim = EDMDSimulation(p, 11)
    sim.advance(md_time=float(t.time[-1]))
    pos, img = sim.positions()
    np.testing.assert_allclose(t.positions[-1], pos, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(t.images[-1], img)
    np.testing.assert_allclose(t.unwrapped_positions[-1], sim.unwrapped_positions(), atol=1e-8)
    np.testing.assert_allclose(t.velocities[-1], sim.state.vel, rtol=1e-12, atol=1e-12)
    assert t.physical_time[-1] == pytest.approx(sim.physical_time, rel=1e-12)

    u = universe(path, unwrap=False)
    assert u.trajectory.n_frames == t.n_frames
    u.trajectory[-1]
    tracers = u.select_atoms("type tracer")
    assert len(tracers) == p.tracers
    np.testing.assert_allclose(tracers.masses, 2.0)
    np.testing.assert_allclose(u.atoms.radii, sim.state.rad)
    np.testing.assert_allclose(u.dimensions[:3], p.box_length, rtol=1e-6)
    np.testing.assert_allclose(u.atoms.positions, pos, rtol=0, atol=p.box_length * 2e-7)
    assert u.trajectory.ts.time == pytest.approx(t.time[-1])
    assert u.trajectory.dt == pytest.approx(2.0, rel=1e-9)
    u.trajectory.close()
    unwrapped = universe(path)
    unwrapped.trajectory[-1]
    r = sim.unwrapped_positions()
    np.testing.assert_allclose(unwrapped.atoms.positions, r, rtol=0, atol=2e-7 * np.abs(r).max())


@pytest.mark.parametrize("mode", ["distinct", "equal", "test"])
def test_counted_tracers_are_labelled_tracer_in_every_mode(edmd_runs, mode):
    # real tracers are spheres of the box; test particles follow the box's spheres
    p, path = edmd_runs[mode]
    n, gas = {"distinct": (30, 270), "equal": (300, 0), "test": (60, 270)}[mode]
    assert p.tracers == n
    with h5py.File(path, "r") as f:
        assert f["parameters"].attrs["n_tracers"] == n
        assert f["parameters"].attrs["tracer_model"] == ("test" if mode == "test" else "real")
        species = f["particles/trajectory/species"][()]
    assert np.count_nonzero(species == 1) == n and species.size == n + gas
    u = universe(path)
    assert len(u.select_atoms("type tracer")) == n
    assert len(u.select_atoms("type gas")) == gas
    if mode == "test":
        np.testing.assert_allclose(u.select_atoms("type tracer").masses, 2.0)
        np.testing.assert_allclose(u.select_atoms("type tracer").radii, 0.5)
    u.trajectory.close()


def test_rescale_factors_from_frames_equal_the_simulators(edmd_runs):
    """Lambda = d(HCS time)/d(MD time) from free flights between frames, against the simulator's
    own product of rescaling factors at each frame (an independent rerun to the frame times)."""
    from edmd import EDMDSimulation
    from edmd import _layout as K
    from edmd.inspection import rescale_factors, temperatures

    p, path = edmd_runs["distinct"]
    t = read_frames(path)
    lam = rescale_factors(t)
    sim = EDMDSimulation(p, 11)
    truth = []
    for time in t.time:
        sim.advance(md_time=float(time))
        truth.append(float(sim.state.g[K.G_LAMBDA]))
    truth = np.array(truth)
    assert truth[-1] > 2 * truth[0]  # the run rescaled between its frames
    np.testing.assert_allclose(lam, truth, rtol=1e-9)
    temp = temperatures(t, lam)
    v2 = np.einsum("fni,fni->fn", t.velocities, t.velocities)
    gas = t.species == 0
    np.testing.assert_allclose(temp["gas"], v2[:, gas].mean(axis=1) / 3 / truth ** 2, rtol=1e-9)


def test_mdanalysis_einstein_msd_equals_the_stored_positions(edmd_runs):
    """MDAnalysis's own EinsteinMSD on edmd.io.universe equals a direct numpy calculation from
    the stored (wrapped) positions and image flags; on wrapped positions it would not."""
    from MDAnalysis.analysis.msd import EinsteinMSD

    p, path = edmd_runs["equal"]
    t = read_frames(path)
    with h5py.File(path, "r") as f:
        tr = f["particles/trajectory"]
        r = tr["position/value"][()] + tr["image/value"][()] * tr["box/edges/value"][()][:, None]
        tracer = tr["species"][()] == 1
    r = r[:, tracer]
    frames = r.shape[0]
    direct = np.array([0.0] + [np.mean(np.sum((r[lag:] - r[:-lag]) ** 2, axis=-1))
                               for lag in range(1, frames)])
    u = universe(path)
    msd = EinsteinMSD(u, select="type tracer", msd_type="xyz", fft=False).run()
    assert msd.n_particles == p.gas_particles and msd.n_frames == frames >= 5
    np.testing.assert_allclose(msd.results.timeseries, direct, rtol=2e-5, atol=1e-9)
    np.testing.assert_allclose(msd.results.delta_t_values, np.arange(frames) * 2.0, rtol=1e-9)
    wrapped = EinsteinMSD(universe(path, unwrap=False), select="type tracer", fft=False).run()
    assert wrapped.results.timeseries[-1] < 0.9 * direct[-1]  # boundary crossings in the run
    # the HCS clock: frames uneven in it, MDAnalysis takes the non-linear lag path
    hcs = EinsteinMSD(universe(path, clock="physical"), select="type tracer", fft=False).run()
    dt = t.physical_time[-1] - t.physical_time[0]
    assert hcs.results.delta_t_values[-1] == pytest.approx(dt, rel=1e-12)
    assert hcs.results.timeseries[-1] == pytest.approx(np.mean(np.sum((r[-1] - r[0]) ** 2, -1)),
                                                       rel=2e-5)


def test_empty_trajectory(tmp_path):
    path = tmp_path / "empty.h5md"
    write(path, frames_to_write=0)
    assert read_frames(path).n_frames == 0
    with pytest.raises(ValueError, match="no frames"):
        universe(path)
