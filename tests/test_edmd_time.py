"""EDMD's time run: <R^2(t)> and <N(t)> in physical HCS time (``msd_times``), its units and
its bad input.

References are computed independently of the estimator: the state at the time origin is
rebuilt by a second simulation of the same seed, stopped where the run's transient stops.
"""

import math

import numpy as np
import pytest

import theory
from analysis import log_time_grid
from edmd import EDMDParameters, EDMDSimulation, carnahan_starling_chi, simulate
from edmd._layout import G_LAMBDA

GRID = tuple(log_time_grid(1e-3, 3.0, 2))

POINTS = {
    # a heavy small test particle, and the equal tracer (every gas particle a real tracer)
    "test": dict(alpha=0.8, alpha0=0.7, mass_ratio=2.0, size_ratio=0.5),
    "real": dict(alpha=0.8, alpha0=0.8),
}


def _params(model, **kw):
    return EDMDParameters(**POINTS[model], gas_particles=500, density=0.01,
                          tracer_collisions=500 * 4, equilibration=5.0, max_lag=2,
                          msd_max_collisions=2, **dict(dict(msd_times=GRID), **kw))


@pytest.fixture(scope="module", params=sorted(POINTS))
def time_run(request):
    p = _params(request.param)
    return p, simulate(p, seed=7)


def _origin_state(p, seed):
    """(tracer velocities, gas temperature) at t = 0 in physical units, from a simulation of
    the same seed stopped where simulate's transient stops (same advance steps)."""
    sim = EDMDSimulation(p, seed)
    n = sim.state.n
    per_sample = max(1, int(round(p.sample_interval * n / 2)))
    target = int(math.ceil(p.equilibration * n / 2))
    clock = "gas_collisions" if p.tracer_model == "test" else "collisions"
    while sim.box_collisions < target:
        sim.advance(**{clock: min(target, sim.box_collisions + per_sample)})
    st = sim.state
    lam = float(st.g[G_LAMBDA])
    gas_v = st.vel / lam                                  # one species: every sphere is gas
    temperature = float(np.sum(gas_v ** 2)) / (3 * (n - 1))   # zero total momentum
    tracer_v = (st.tracer_vel if st.n_test else st.vel) / lam
    return tracer_v, temperature


def test_ballistic_start_with_the_tracers_velocities_at_the_origin(time_run):
    """t << tau(0): R(t) = v(0) t for every tracer that has not collided, so <R^2(t)> =
    <v(0)^2> (t tau(0))^2 (sigma^2), v(0) the tracers' velocities at the origin and tau(0) =
    1/(4 sqrt(pi) n chi sqrt(T(0))), both from the rebuilt origin; O(t/tau0(0)) = 1e-3 off."""
    p, (acc, sc) = time_run
    v, temperature = _origin_state(p, 7)
    chi = float(carnahan_starling_chi(p.packing_fraction))
    tau = 1.0 / (4.0 * math.sqrt(math.pi) * p.density * chi * math.sqrt(temperature))
    assert sc["msd_time_mean_free_time"] == pytest.approx(tau, rel=1e-12)
    grid, r2, _, counts = acc.msd_time
    expected = np.mean(np.sum(v ** 2, axis=1)) * (grid[:2] * tau) ** 2
    np.testing.assert_allclose(r2[:2], expected, rtol=3e-3)
    assert counts.tolist() == [p.tracers] * len(GRID)
    # and not the Maxwellian guess 3 T0/m0 at the reference temperature: T(0) < T_ref
    assert temperature < 0.9


def test_collisions_in_time_are_the_counted_tracer_collisions(time_run):
    """<N(T_MAX)> N_t is the tracer collisions the kernel counted over the time run (the run
    ends at T_MAX within round-off), and <N(t)> follows s0(t) = (t_zeta/tau0(0)) ln(1 +
    t/t_zeta) (Eq. s0t, Enskog chi) within 3 % (finite density and the HCS's a2) + 4 SE."""
    p, (acc, sc) = time_run
    grid, _, n, _ = acc.msd_time
    assert abs(n[-1] * p.tracers - sc["msd_time_tracer_collisions"]) <= 1
    assert sc["msd_time_end"] == pytest.approx(GRID[-1], rel=1e-6)
    assert sc["msd_time_end"] >= GRID[-1]
    chi = float(carnahan_starling_chi(p.packing_fraction))
    s0 = theory.tracer_collisions(grid, p.alpha, p.alpha0, p.mass_ratio, p.size_ratio,
                                  chi=chi, chi0=chi)
    se = np.sqrt(acc.estimate("collisions_time_variance") / p.tracers)
    late = grid >= 0.3
    assert np.all(np.abs(n[late] - s0[late]) < 0.03 * s0[late] + 4 * se[late]), (n, s0, se)
    assert 0 < sc["msd_time_end_temperature"] < 1


def test_same_seed_same_time_run(time_run):
    p, (acc, sc) = time_run
    acc2, sc2 = simulate(p, seed=7)
    for a, b in zip(acc.msd_time, acc2.msd_time):
        np.testing.assert_array_equal(a, b)
    assert sc2["msd_time_tracer_collisions"] == sc["msd_time_tracer_collisions"]


def test_counted_run_without_time_run_unchanged_in_kind():
    """The time run comes before the counted run: the counted sequences still have Q
    collisions per tracer, and no time keys appear without msd_times."""
    p = _params("test", msd_times=None)
    assert "msd_times" not in p.to_dict()
    acc, sc = simulate(p, seed=7)
    assert not any(k.startswith("msd_time") for k in sc)
    assert acc.msd_times.size == 0
    assert acc.n_collisions == p.counted_collisions


def test_msd_times_are_validated():
    with pytest.raises(ValueError, match="msd_times"):
        _params("test", msd_times=(1.0, 0.5))
    with pytest.raises(ValueError, match="msd_times"):
        _params("test", msd_times=(0.0, 1.0))
    # the HCS cools by exp(-zeta s) over s collisions: T_MAX = 1e300 tau(0) at alpha = 0.3
    # takes s ~ 4500, beyond the float range of the physical time's scale factor
    with pytest.raises(ValueError, match=r"msd_times: T_MAX = 1e\+300 .*in a float"):
        EDMDParameters(0.3, 0.3, gas_particles=500, tracer_collisions=500 * 5000,
                       msd_times=(1.0, 1e300))
    # the budget: s0(T_MAX) collisions per tracer must not exceed the counted Q = 4
    with pytest.raises(ValueError, match=r"msd_times: .*more than the 4 per tracer"):
        _params("test", msd_times=(1.0, 100.0))
    assert _params("test").to_dict()["msd_times"] == pytest.approx(list(GRID))


@pytest.mark.slow
def test_low_density_edmd_matches_dsmc_in_physical_time():
    """alpha = 0.8, the equal tracer, n sigma^3 = 0.005: EDMD's <R^2(t)> against DSMC's at t =
    0.1 .. 30 tau(0), within 3 combined SE (8 replicas each).  The Enskog gas is the Boltzmann
    gas with every rate times chi, so in units of tau(0) = 1/nu_E(0) and ell_E = ell/chi the
    two agree; EDMD's msd_time is in sigma^2, DSMC's in ell^2 (ell = 1/(sqrt2 pi n sigma^2))."""
    from analysis import ReplicaEnsemble
    from dsmc import DSMCParameters
    from dsmc import simulate as dsmc_simulate

    grid = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
    pe = EDMDParameters(0.8, 0.8, gas_particles=2000, density=0.005, tracer_collisions=2000 * 20,
                        max_lag=2, msd_max_collisions=2, msd_times=grid)
    edmd = ReplicaEnsemble.from_results([simulate(pe, seed=s) for s in range(8)])
    pd = DSMCParameters(0.8, 0.8, gas_particles=2000, tracers=2000, max_lag=2,
                        msd_max_collisions=2, msd_times=grid)
    dsmc = ReplicaEnsemble.from_results([dsmc_simulate(pd, s, 2000 * 20) for s in range(8)])
    chi = float(carnahan_starling_chi(pe.packing_fraction))
    ell = pe.mean_free_path / chi
    r2_e, se_e = (np.asarray(v) / ell ** 2 for v in edmd.estimate("msd_time"))
    r2_d, se_d = (np.asarray(v) for v in dsmc.estimate("msd_time"))
    z = (r2_e - r2_d) / np.hypot(se_e, se_d)
    assert np.all(np.abs(z) < 3), (r2_e, r2_d, z)
