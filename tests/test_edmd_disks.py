"""EDMD of hard disks (dimension 2): the plane, the 2-D formulas, exact references, statistics.

References the code did not produce: a brute-force O(N^2) integration of the same disks;
Henderson's contact value chi = (1 - 7 phi/16)/(1 - phi)^2 (D. Henderson, Mol. Phys. 30, 971
(1975)), with which the elastic collision frequency is 2 sqrt(pi) n sigma chi sqrt(T/m)
(Eq. nut, d = 2), the mean free path 1/(2 sqrt2 n sigma chi) (Eq. eleM) and the pressure
P/(nT) = 1 + (pi/2) n sigma^2 chi = 1 + 2 phi chi (the virial of hard disks: half the area
of a disk of radius sigma times n chi); the HCS cooling rate ((1 - alpha^2)/2)(1 + 3 a2/16)
and a2 of van Noije & Ernst, Granular Matter 1, 57 (1998), for d = 2; DSMC of disks.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

import theory
from edmd import EDMDParameters, EDMDSimulation, henderson_chi, simulate
from edmd import _layout as S

from test_edmd import _gas_state, assert_follows_the_reference


def _disks(**kw):
    base = dict(alpha=1.0, alpha0=1.0, gas_particles=1000, density=0.02, tracer_collisions=10,
                dimension=2)
    return EDMDParameters(**(base | kw))


# ------------------------------------------------------------------ parameters
def test_disk_parameters_follow_the_two_dimensional_formulas():
    p = _disks(alpha=0.9, alpha0=0.9, gas_particles=2000, density=0.01)
    assert p.dimension == 2 and p.to_dict()["dimension"] == 2
    assert p.box_length == pytest.approx(math.sqrt(2000 / 0.01), rel=1e-15)
    phi = math.pi * 0.01 / 4
    assert p.packing_fraction == pytest.approx(phi, rel=1e-14)
    assert p.chi == pytest.approx((1 - 7 * phi / 16) / (1 - phi) ** 2, rel=1e-14)
    assert p.mean_free_path == pytest.approx(1 / (2 * math.sqrt(2) * 0.01), rel=1e-14)
    assert p.mean_free_time == pytest.approx(1 / (2 * math.sqrt(math.pi) * 0.01), rel=1e-14)
    # L_c/l of disks at alpha = 0.9 (theory.critical_length, docs/theory.md): 23.36
    assert p.critical_length / p.mean_free_path == pytest.approx(23.36, abs=0.01)
    # cells of about 2 disks each: w = (2/n)^(1/2) = 14.14 sigma, a square grid of 31^2
    m = int(p.box_length / math.sqrt(2 / 0.01))
    assert m == 31
    assert p.resolved_cell_size() == pytest.approx(p.box_length / m, rel=1e-14)
    # real tracer disks of twice the diameter fill sigma0^2 = 4 times the area
    q = _disks(mass_ratio=2.0, size_ratio=2.0, tracers=100, tracer_model="real")
    assert q.packing_fraction == pytest.approx(math.pi / 4 * (1000 + 400) / q.box_length ** 2)
    assert q.box_length == pytest.approx(math.sqrt(1000 / 0.02))
    assert _disks(tracers=5, mass_ratio=2.0).packing_fraction == \
        pytest.approx(math.pi * 0.02 / 4)    # test particles take no area


def test_disk_parameters_refuse_bad_input_naming_it():
    with pytest.raises(ValueError, match="dimension"):
        _disks(dimension=4)
    with pytest.raises(ValueError, match=r"n sigma\^2"):
        _disks(density=-1.0)
    with pytest.raises(ValueError, match=r"density=5e-05 \(n sigma\^2\) is below 0.0001"):
        _disks(density=5e-5)
    # L_c of disks: at alpha = 0.7, L_c/l = 14.69; N = 4000 at n = 0.05 gives L/l = 40.0
    with pytest.raises(ValueError, match="critical size L_c") as err:
        _disks(alpha=0.7, alpha0=0.7, gas_particles=4000, density=0.05)
    assert "(L_c/l = 14.69)" in str(err.value)
    nmax = int(str(err.value).split("N_gas < ")[1].split()[0])
    assert abs(nmax - 4000 * (14.69 / 40.0) ** 2) < 3     # N (L_c/L)^2, L/l = 2 sqrt(2 N n)
    _disks(alpha=0.7, alpha0=0.7, gas_particles=4000, density=0.05, allow_unstable=True)
    with pytest.raises(ValueError, match=r"\(3, 2\) or \(3, 3\)"):
        EDMDSimulation(_disks(gas_particles=3, density=0.1), 0, positions=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="plane z = 0"):
        EDMDSimulation(_disks(gas_particles=3, density=0.1), 0,
                       positions=[[1, 1, 0], [3, 1, 0], [1, 3, 0.5]])


# -------------------------------------------------------------------- the plane
def test_disks_stay_in_the_plane_on_a_square_grid():
    p = _disks(alpha=0.8, alpha0=0.7, mass_ratio=2.0, size_ratio=0.5, tracers=500,
               tracer_model="test")
    sim = EDMDSimulation(p, seed=3)
    st = sim.state
    assert st.head.size == st.m ** 2 and st.thead.size == st.m ** 2
    sim.advance(gas_collisions=30_000)
    assert st.counters[S.C_RESCALES] >= 2 and sim.collisions > 40_000
    for arr in (st.pos, st.vel, st.img, st.TP[:, S.P_X:S.P_X + 3], st.tracer_vel, st.timg):
        assert np.all(arr[:, 2] == 0)
    assert np.all(st.IE[:, S.E_CELL + 2] == 0) and np.all(st.TIE[:, S.E_CELL + 2] == 0)
    # no event is a crossing of a face along z (face codes 4, 5)
    crossing = st.IE[:, S.E_TYPE] == S.CROSSING
    assert crossing.any() and not np.any(st.IE[crossing, S.E_PARTNER] >= 4)
    pmom = (st.mass[:, None] * st.vel).sum(axis=0)
    assert np.linalg.norm(pmom) < 1e-9 * math.sqrt(2 * sim.kinetic_energy() * st.mass.sum())
    sim.check_overlaps()
    s = sim.sample()
    # two degrees of freedom: T = m<v^2>/2 over the gas (one removed with the momentum)
    v2 = np.sum(st.vel ** 2, axis=1)
    assert s["temperature_md"] == pytest.approx(v2.sum() / (2 * (p.gas_particles - 1)),
                                                rel=1e-12)
    # a2 = <v^4>/<v^4>_Maxwell - 1 with <v^4>_Maxwell = 2 <v^2>^2 in the plane
    assert s["a2"] == pytest.approx(np.mean(v2 ** 2) / (2 * np.mean(v2) ** 2) - 1, abs=1e-12)
    vt2 = np.sum(st.tracer_vel ** 2)
    assert s["temperature_ratio"] == pytest.approx(2.0 * vt2 / (2 * 500) / s["temperature_md"],
                                                   rel=1e-12)   # m0 = 2: m0 v^2 / d


def test_elastic_disks_conserve_energy_and_never_overlap():
    sim = EDMDSimulation(_disks(density=0.3), seed=5)
    e0 = sim.kinetic_energy()
    for _ in range(5):
        sim.advance(collisions=sim.collisions + 20_000)
        assert sim.check_overlaps(tolerance=1e-9) > -1e-9
    assert abs(sim.kinetic_energy() / e0 - 1.0) < 1e-11
    assert sim.state.counters[S.C_RESCALES] == 0


def test_disks_and_test_particles_follow_a_brute_force_reference():
    # 30 elastic gas disks and 25 test particles (m0 = 2 m, sigma0 = sigma/2, alpha0 = 0.6) in
    # the plane against the O(N^2) reference over all periodic images (z = 0: the images
    # along z are L away and never collide): the same sequence of gas and tracer collisions
    # (times, tracers, post-collision velocities) and the same final state, to round-off.
    L = 12.0
    gas = EDMDSimulation(_disks(gas_particles=30, density=30 / L ** 2, cell_size=3.0), seed=8)
    x, v = gas.unwrapped_positions(), gas.state.vel.copy()
    assert np.all(x[:, 2] == 0) and np.all(v[:, 2] == 0)
    rng = np.random.default_rng(2)
    xt = []
    while len(xt) < 25:
        y = np.append(rng.random(2) * L, 0.0)
        d = x - y
        d -= L * np.rint(d / L)
        if np.all(np.einsum("ij,ij->i", d, d) > 0.75 ** 2):
            xt.append(y)
    xt = np.array(xt)
    vt = np.append(rng.normal(size=(25, 2)) / math.sqrt(2.0), np.zeros((25, 1)), axis=1)
    p = _disks(alpha0=0.6, mass_ratio=2.0, size_ratio=0.5, gas_particles=30, tracers=25,
               tracer_model="test", density=30 / L ** 2, cell_size=3.0)
    sim = EDMDSimulation(p, 0, positions=x[:, :2], velocities=v, tracer_positions=xt,
                         tracer_velocities=vt[:, :2])
    assert_follows_the_reference(sim, x, v, xt, vt, L, min_tracer_collisions=10)


def test_inelastic_collapse_of_three_disks_on_a_line_is_detected_and_the_tc_model_prevents_it():
    # alpha < 7 - 4 sqrt 3: three disks on a line collapse (McNamara & Young), as spheres do
    from edmd import InelasticCollapseError

    def three(tc):
        p = _disks(alpha=0.05, alpha0=0.05, gas_particles=3, density=3 / 10.0 ** 2, tc=tc)
        return EDMDSimulation(p, 0, positions=[[2.0, 5.0], [3.5, 5.0], [5.0, 5.0]],
                              velocities=[[1.0, 0.0], [0.0, 0.0], [-1.0, 0.0]])

    with pytest.raises(InelasticCollapseError, match="--tc"):
        three(0.0).advance(collisions=50_000, md_time=50.0)
    sim = three(1e-3)
    sim.advance(collisions=50_000, md_time=50.0)
    assert sim.time == 50.0 and sim.state.counters[S.C_ELASTIC_TC] > 0


@pytest.mark.parametrize("gas_collisions", [60_000, pytest.param(1_000_000,
                                                                 marks=pytest.mark.slow)])
def test_the_disk_gas_runs_bit_for_bit_the_same_with_and_without_test_particles(gas_collisions):
    # 4000 disks at n sigma^2 = 0.003: a box of 0.67 L_c at alpha = 0.7
    n, density = (1000, 0.01) if gas_collisions < 10 ** 6 else (4000, 0.003)
    states = []
    for tracers in (0, 3 * n):
        p = _disks(alpha=0.7, alpha0=0.6, mass_ratio=2.0, size_ratio=0.5, gas_particles=n,
                   tracers=tracers, tracer_model="test", density=density)
        sim = EDMDSimulation(p, seed=3)
        while sim.gas_collisions < gas_collisions:
            sim.advance(gas_collisions=min(gas_collisions, sim.gas_collisions + 7919))
        states.append(_gas_state(sim))
        if tracers:
            assert sim.collisions - sim.gas_collisions > gas_collisions
            sim.check_overlaps()
    assert states[0]["counters"][3] >= 5   # rescales
    for key in states[0]:
        np.testing.assert_array_equal(states[0][key], states[1][key], err_msg=key)


# ------------------------------------------------------------------ elastic disks
@pytest.mark.parametrize("phi", [0.02, 0.1, 0.2])
def test_elastic_disks_collision_frequency_free_path_and_pressure_match_henderson(phi):
    # 10^5 collisions of 1000 disks: relative SE ~0.3 % of the frequency and the free path and
    # ~0.3 % of Z - 1 (2 10^5 collision rows); tolerance 1 % (3-4 SE), 2 % of Z - 1.
    n = 4 * phi / math.pi
    p = _disks(density=n, tracer_collisions=200_000, equilibration=3.0, max_lag=2,
               msd_max_collisions=2)
    acc, s = simulate(p, seed=11)
    chi = float(henderson_chi(phi))
    assert s["packing_fraction"] == pytest.approx(phi, rel=1e-12)
    assert s["gas_collision_frequency_ratio"] == pytest.approx(chi, rel=0.01)
    assert s["compressibility_factor"] - 1 == pytest.approx(2 * phi * chi, rel=0.02)
    assert s["compressibility_factor"] - 1 == pytest.approx(math.pi / 2 * n * chi, rel=0.02)
    assert acc.estimate("mean_free_path") == pytest.approx(1 / (2 * math.sqrt(2) * n * chi),
                                                           rel=0.01)
    assert s["rescales"] == 0


# ------------------------------------------------------------------------ HCS
@pytest.mark.parametrize("alpha", [0.9, 0.7])
def test_disk_cooling_rate_per_collision_matches_sonine_theory(alpha):
    # 1000 disks at n = 0.01: L = 8.9 l, 0.6 L_c at alpha = 0.7
    p = _disks(alpha=alpha, alpha0=alpha, density=0.01, tracer_collisions=150_000,
               equilibration=5.0, max_lag=2, msd_max_collisions=2)
    acc, s = simulate(p, seed=21)
    assert not s["clustering_warning"]
    a2 = float(theory.hcs_fourth_cumulant(alpha, dimension=2))
    # zeta/nu = ((1 - alpha^2)/2)(1 + 3 a2/16) per Maxwellian collision; per counted collision
    # divided by the first-Sonine collision rate 1 - a2/16
    expected = (1 - alpha ** 2) / 2 * (1 + 3 * a2 / 16) / (1 - a2 / 16)
    assert s["cooling_rate"] == pytest.approx(expected, rel=0.02)
    assert s["rescales"] >= 2


def test_haff_law_of_disks_in_physical_time_with_the_enskog_cooling_rate():
    # T(t) = T(0)/(1 + zeta(0) t/2)^2: T^(-1/2) is linear in the physical time with slope
    # zeta(T)/(2 sqrt T) = (zeta/nu)(2 sqrt(pi) n sigma chi)/2, zeta/nu of van Noije & Ernst
    # (d = 2) and chi of Henderson: the theory's numbers, none measured.  T falls by e^-20
    # over the run; the fit weighs every decade alike (relative residuals), so the slope
    # averages the cooling over the whole run.
    n = 0.01
    p = _disks(alpha=0.8, alpha0=0.8, density=n, tracer_collisions=120_000,
               equilibration=2.0, sample_interval=2.0, max_lag=2, msd_max_collisions=2)
    res = simulate(p, seed=4)
    t = res.series["physical_time"]
    y = res.series["temperature"] ** -0.5
    assert res.scalars["rescales"] >= 3 and y[-1] / y[0] > 1e4
    coef = np.polyfit(t, y, 1, w=1 / y)
    # each sample's T of 1000 disks fluctuates by sqrt(2/(d N)) = 3 %, T^(-1/2) by 1.6 %
    assert np.max(np.abs(y / np.polyval(coef, t) - 1)) < 0.06
    zeta_nu = float(theory.cooling_rate_sonine(0.8, dimension=2))
    chi = float(henderson_chi(math.pi * n / 4))
    slope = 0.5 * zeta_nu * 2 * math.sqrt(math.pi) * n * chi
    assert coef[0] == pytest.approx(slope, rel=0.02)


@pytest.mark.slow
def test_disk_a2_agrees_with_dsmc_and_van_noije_ernst():
    # a2 of the HCS of disks at alpha = 0.6, 500 disks in a box of 0.47 L_c; SE from batch
    # means of the samples.  Against DSMC of disks within 4 combined SE, and against the first
    # Sonine a2 of van Noije & Ernst (d = 2: 0.0387) within 3 SE + 15 % + 0.003, the bound the
    # DSMC of disks meets (measured: EDMD 0.031(2), DSMC 0.029(3)).
    from hcs_tracer.points import dsmc_point

    alpha = 0.6
    p = _disks(alpha=alpha, alpha0=alpha, gas_particles=500, density=0.01,
               tracer_collisions=1_000_000, equilibration=20.0, max_lag=2, msd_max_collisions=2)
    res = simulate(p, seed=7)
    a2 = res.series["a2"][res.series["production_start"]:]
    batches = np.array([b.mean() for b in np.array_split(a2, 20)])
    se = batches.std(ddof=1) / math.sqrt(batches.size)
    expected = float(theory.hcs_fourth_cumulant(alpha, dimension=2))
    assert expected == pytest.approx(16 * 0.4 * (1 - 2 * 0.36) / (57 - 25 * 0.6 + 30 * 0.36 * 0.4))
    assert se < 0.005
    assert abs(a2.mean() - expected) < 3 * se + 0.15 * expected + 0.003
    dsmc = dsmc_point(alpha, alpha, 1.0, 1.0, tracer_collisions=10_000_000, replicas=10, seed=3,
                      workers=1, dimension=2, max_lag=4, msd_max_collisions=8,
                      gas_particles=2000)
    assert abs(a2.mean() - dsmc["a2"]) < 4 * math.hypot(se, dsmc["a2_se"])


# ---------------------------------------------------------------- trajectories
def test_a_disk_trajectory_opens_in_mdanalysis_with_the_positions_written(tmp_path):
    from edmd.io import GAS, H5MDWriter, describe, read_frames, universe
    from edmd.simulation import units

    p = _disks(alpha=0.9, alpha0=0.9, gas_particles=200, density=0.05)
    sim = EDMDSimulation(p, seed=2)
    st = sim.state
    path = tmp_path / "disks.h5md"
    written = []
    with H5MDWriter(path, st.L, np.full(st.n, GAS, np.int8), st.mass, st.rad, p.to_dict(), 2,
                    units(2), dimension=2) as w:
        for k in range(4):
            sim.advance(md_time=0.5 * k) if k else None
            pos, img = sim.positions()
            written.append(pos + st.L * img)
            w.write_frame(sim.events, sim.time, pos, img, st.vel.copy(), sim.physical_time)
    u = universe(path)
    assert u.trajectory.n_frames == 4
    for ts, ref in zip(u.trajectory, written):
        np.testing.assert_allclose(ts.positions, ref, rtol=2e-7, atol=2e-5)
        assert np.all(ts.positions[:, 2] == 0)
        np.testing.assert_allclose(ts.dimensions, [st.L, st.L, st.L, 90, 90, 90], rtol=1e-6)
    frames = read_frames(path)
    np.testing.assert_array_equal(frames.unwrapped_positions[-1], written[-1])
    info = describe(path)
    assert info["dimension"] == 2 and info["parameters"]["dimension"] == 2
    assert info["critical_length"] == pytest.approx(p.critical_length)
    with h5py.File(path, "r") as f:
        assert f["parameters"].attrs["dimension"] == 2
        assert f["particles/trajectory/box"].attrs["dimension"] == 3
    with H5MDWriter(tmp_path / "bad.h5md", st.L, np.full(st.n, GAS, np.int8), st.mass, st.rad,
                    p.to_dict(), 2, units(2), dimension=2) as w:
        pos, img = sim.positions()
        pos[0, 2] = 0.5
        with pytest.raises(ValueError, match="plane z = 0"):
            w.write_frame(0, 0.0, pos, img, st.vel.copy(), 0.0)


def test_simulate_writes_a_disk_trajectory(tmp_path):
    from edmd.io import read_frames

    p = _disks(alpha=0.9, alpha0=0.9, mass_ratio=2.0, gas_particles=200, tracers=50,
               density=0.05, tracer_collisions=2000, equilibration=1.0, max_lag=2,
               msd_max_collisions=2)
    simulate(p, seed=1, trajectory=tmp_path / "t.h5md", frame_interval=2.0)
    frames = read_frames(tmp_path / "t.h5md")
    assert frames.n_frames >= 2 and frames.positions.shape[1] == 250
    assert np.all(frames.positions[..., 2] == 0) and np.all(frames.velocities[..., 2] == 0)
    assert "disk" in frames.units["length"]


# ------------------------------------------------------------- EDMD against DSMC
def _dsmc_of_disks(mass_ratio):
    from hcs_tracer.points import dsmc_point

    return dsmc_point(0.8, 0.8, mass_ratio, 1.0, tracer_collisions=5_000_000, replicas=10,
                      seed=5, workers=1, dimension=2, max_lag=8, msd_max_collisions=16,
                      gas_particles=2000)


def _edmd_of_disks(mass_ratio, density, collisions, replicas):
    from edmd import point_parameters
    from hcs_tracer.points import edmd_point

    p = point_parameters(0.8, 0.8, mass_ratio, 1.0, density=density,
                         tracer_collisions=collisions, replicas=replicas, max_lag=8,
                         msd_max_collisions=16, dimension=2, box_fraction=0.45,
                         tracers_per_gas=None if mass_ratio == 1 else 1.0)
    assert p.dimension == 2 and p.box_length < 0.46 * p.critical_length
    out = edmd_point(p, replicas=replicas, seed=5, workers=1)
    assert not out["clustering_warning"]
    return np.array(out["ratios"][:4]), np.array(out["ratios_se"][:4])


@pytest.mark.slow
def test_dilute_edmd_of_disks_agrees_with_dsmc_of_disks_for_the_equal_tracer():
    # alpha = alpha0 = 0.8, every gas disk a tracer, n sigma^2 = 0.0025 (3000 disks, 0.45 L_c),
    # 10 replicas: c2/c1 ... c5/c4 against DSMC of disks (the n -> 0 limit) within 4 combined
    # SE.  c2/c1 sits below DSMC's by O(n): 0.2730(5), 0.2737(8), 0.2741(4) at n sigma^2 =
    # 0.01, 0.005, 0.0025 against 0.2761(8).
    got, se = _edmd_of_disks(1.0, 0.0025, 5_000_000, 10)
    dsmc = _dsmc_of_disks(1.0)
    ref, ref_se = np.array(dsmc["ratios"][:4]), np.array(dsmc["ratios_se"][:4])
    assert np.all(np.abs(got - ref) < 4 * np.hypot(se, ref_se)), (got, se, ref, ref_se)


@pytest.mark.slow
def test_edmd_of_disks_extrapolated_to_no_density_agrees_with_dsmc_for_m0_2m():
    # m0/m = 2 (test particles): at finite density c2/c1 sits above DSMC by O(n) (+0.0057 at
    # n sigma^2 = 0.01, +0.0039 at 0.005, +0.0007 at 0.0025), so the ratios of n = 0.005 and
    # 0.0025 are extrapolated linearly to n = 0, 2 r(0.0025) - r(0.005), and compared with DSMC
    # within 4 combined SE
    hi, hi_se = _edmd_of_disks(2.0, 0.005, 3_000_000, 6)
    lo, lo_se = _edmd_of_disks(2.0, 0.0025, 3_000_000, 6)
    got, se = 2 * lo - hi, np.hypot(2 * lo_se, hi_se)
    dsmc = _dsmc_of_disks(2.0)
    ref, ref_se = np.array(dsmc["ratios"][:4]), np.array(dsmc["ratios_se"][:4])
    assert hi[0] > lo[0]                           # the O(n) excess of c2/c1
    assert np.all(np.abs(got - ref) < 4 * np.hypot(se, ref_se)), (got, se, ref, ref_se)
