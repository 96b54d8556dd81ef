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
        assert ts.data["step"] == fr["step"]
        assert ts.data["physical_time"] == pytest.approx(fr["physical_time"], rel=1e-12)
        # MDAnalysis stores coordinates as float32: ~1e-7 relative.
        np.testing.assert_allclose(ts.positions, fr["positions"], rtol=0, atol=L * 2e-7)
        np.testing.assert_allclose(ts.velocities, fr["velocities"], rtol=2e-7, atol=1e-7)
    u.trajectory.close()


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


def test_interrupted_run_keeps_flushed_frames(tmp_path):
    """A writer that dies without close() leaves a readable file with its frames."""
    path = tmp_path / "killed.h5md"
    pid = os.fork()
    if pid == 0:  # child: write 3 frames, then die without closing anything
        code = 1
        try:
            write(path, frames_to_write=3, close=False)
            code = 0
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    _, _, _, frames = synthetic()
    t = read_frames(path)
    assert t.n_frames == 3
    np.testing.assert_array_equal(t.positions[2], frames[2]["positions"])
    u = universe(path)
    assert u.trajectory.n_frames == 3
    u.trajectory[2]
    np.testing.assert_allclose(u.atoms.positions, frames[2]["positions"], atol=L * 2e-7)
    u.trajectory.close()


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


def test_real_edmd_trajectory_opens_in_mdanalysis(tmp_path):
    """A short EDMD run's trajectory: the last frame is the state of an independent rerun."""
    from edmd import EDMDParameters, EDMDSimulation, simulate

    p = EDMDParameters.from_fraction(0.8, 0.8, 2.0, 1.0, particles=300, tracer_model="real",
                       density=0.05, tracer_fraction=0.1, tracer_collisions=400, equilibration=2.0,
                       max_lag=4, msd_max_collisions=4)
    path = tmp_path / "edmd.h5md"
    simulate(p, 11, trajectory=path, frame_interval=2.0)
    t = read_frames(path)
    assert t.n_frames >= 3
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

    u = universe(path)
    assert u.trajectory.n_frames == t.n_frames
    u.trajectory[-1]
    tracers = u.select_atoms("type tracer")
    assert len(tracers) == p.tracers
    np.testing.assert_allclose(tracers.masses, 2.0)
    np.testing.assert_allclose(u.atoms.radii, sim.state.rad)
    np.testing.assert_allclose(u.dimensions[:3], p.box_length, rtol=1e-6)
    np.testing.assert_allclose(u.atoms.positions, pos, rtol=0, atol=p.box_length * 2e-7)
    assert u.trajectory.ts.time == pytest.approx(t.time[-1])
    u.trajectory.close()


def test_empty_trajectory(tmp_path):
    path = tmp_path / "empty.h5md"
    write(path, frames_to_write=0)
    assert read_frames(path).n_frames == 0
    with pytest.raises(ValueError, match="no frames"):
        universe(path)
