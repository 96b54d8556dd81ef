"""DSMC's physical clock (Haff's law, the elastic limit, units) and its time run of R(t), N(t).

Statistical assertions are within stated tolerances or multiples of the standard error, with
fixed seeds.
"""

import math

import numpy as np
import pytest

import theory
from analysis import log_time_grid
from dsmc import DSMCParameters, DSMCSimulation, simulate
from dsmc.simulation import NU_MAXWELL


def _haff_run(alpha, t_end, seed=3, gas=20000):
    p = DSMCParameters(alpha=alpha, alpha0=alpha, gas_particles=gas, tracers=20, max_lag=2,
                       msd_max_collisions=2, equilibration=20.0)
    sim = DSMCSimulation(p, seed)
    sim.advance(gas_collisions=int(p.equilibration * gas / 2), gas_only=True)
    sim.start_physical_clock()
    t, temp = [0.0], [1.0]
    while sim.physical_time < t_end:
        sim.advance(gas_collisions=sim.gas_collisions + gas // 4, gas_only=True)
        t.append(sim.physical_time)
        temp.append(sim.physical_temperature)
    return sim, np.array(t), np.array(temp)


def test_physical_clock_follows_haffs_law():
    """T(t)/T(0) = 1/(1 + t/t_zeta)^2 in the physical clock, t_zeta = 2/zeta*, zeta* =
    ((1-alpha^2)/3)(1 + 3 a2/16) (first Sonine, van Noije & Ernst 1998), to 1 % up to
    t = 10 t_zeta, where T has fallen by 120: the mean of 4 replicas of 20000 gas particles
    (one replica's integrated cooling fluctuates by ~0.6 %).  The thermostat frame's own
    clock would give exp(-zeta t)."""
    alpha = 0.5
    t_zeta = 2.0 / float(theory.cooling_rate_sonine(alpha))
    x = np.array([1.0, 3.0, 10.0])
    measured = []
    for seed in (3, 4, 5, 6):
        _, t, temp = _haff_run(alpha, 10 * t_zeta, seed=seed)
        measured.append(np.exp(np.interp(np.log(x * t_zeta), np.log(t[1:]), np.log(temp[1:]))))
    measured = np.mean(measured, axis=0)
    np.testing.assert_allclose(measured, 1.0 / (1.0 + x) ** 2, rtol=0.01)
    # the Maxwellian t_zeta = 6/(1 - alpha^2) misses by 2 (1 - 1/11) 3 a2/16 ~ 1.8 % at 10 t_zeta
    maxwell = float(theory.haff_temperature(10 * t_zeta, alpha))
    assert measured[-1] / maxwell - 1 < -0.01


def test_elastic_physical_clock_is_the_thermostat_clock():
    """alpha = 1: no cooling, every rescale factor 1, so physical time = the events' time."""
    p = DSMCParameters(alpha=1.0, alpha0=1.0, gas_particles=500, tracers=30, max_lag=2,
                       msd_max_collisions=2)
    sim = DSMCSimulation(p, 4)
    sim.advance(gas_collisions=2000, gas_only=True)
    sim.thermalize_tracers()
    sim.start_physical_clock()
    t_frame0 = sim.time
    seen = []
    sim.advance(tracer_collisions=sim.tracer_collisions + 3000,
                on_timed_events=lambda ev, t: seen.append((ev.time - t_frame0, t.copy())))
    frame = np.concatenate([a for a, _ in seen])
    phys = np.concatenate([b for _, b in seen])
    np.testing.assert_allclose(phys, frame, rtol=1e-9, atol=1e-9)
    assert sim.physical_temperature == pytest.approx(1.0, rel=1e-12)
    assert sim.physical_time == pytest.approx(sim.time - t_frame0, rel=1e-9)


def test_physical_clock_needs_a_start():
    p = DSMCParameters(alpha=0.9, alpha0=0.9, gas_particles=200, tracers=5, max_lag=2,
                       msd_max_collisions=2)
    sim = DSMCSimulation(p, 1)
    with pytest.raises(ValueError, match="start_physical_clock"):
        sim.physical_time
    with pytest.raises(ValueError, match="start_physical_clock"):
        sim.advance(tracer_collisions=10, on_timed_events=lambda ev, t: None)


@pytest.fixture(scope="module")
def elastic_time_run():
    grid = log_time_grid(1e-3, 20.0, 4)
    p = DSMCParameters(alpha=1.0, alpha0=1.0, gas_particles=2000, tracers=2000, max_lag=4,
                       msd_max_collisions=8, msd_times=tuple(grid))
    return grid, simulate(p, seed=5, tracer_collisions=2000 * 12)


def test_time_run_starts_ballistic_with_the_tracers_velocities(elastic_time_run):
    """t << tau0(0): R(t) = v(0) t, so <R^2(t)>/t^2 -> <v(0)^2> = 3 (T0(0)/m0) in units of
    (ell/tau(0))^2 with v_th = sqrt(2T/m) = 1 ell nu_M: (3/2)(T0/T)(m/m0)/nu_M^2, T0/T the
    tracers' own at t = 0 (the same sample: agreement to O(t/tau0) = 1e-3)."""
    grid, (acc, sc) = elastic_time_run
    _, r2, n, counts = acc.msd_time
    v2 = 1.5 * sc["msd_time_origin_temperature_ratio"] / NU_MAXWELL ** 2
    assert r2[0] / grid[0] ** 2 == pytest.approx(v2, rel=3e-3)
    assert counts.tolist() == [2000] * grid.size
    assert sc["msd_time_end"] >= grid[-1]


def test_time_run_counts_collisions_at_the_maxwellian_rate(elastic_time_run):
    """The elastic gas is Maxwellian: a gas-like tracer collides at nu0 = nu = 1/tau(0)
    exactly, so <N(t)> = t (within 4 SE from the spread of N over the 2000 tracers), and
    N(t) is Poisson at t << tau(0) (Var N = <N>)."""
    grid, (acc, _) = elastic_time_run
    _, _, n, _ = acc.msd_time
    var = acc.estimate("collisions_time_variance")
    se = np.sqrt(var / 2000)
    late = grid >= 0.1
    assert np.all(np.abs(n[late] - grid[late]) < 4 * se[late]), (n, grid, se)
    i = np.argmin(np.abs(grid - 0.1))
    assert var[i] == pytest.approx(n[i], rel=0.2)


def test_time_run_keys_in_the_ensemble_summary(elastic_time_run):
    from dsmc.point import summarise

    grid, res = elastic_time_run
    res.accumulator.finish()
    out = summarise(res_params(res), [res, res], seed=5)
    for key in ("msd_time_grid", "msd_time", "msd_time_se", "collisions_time",
                "collisions_time_se"):
        assert len(out[key]) == grid.size, key
    assert out["parameters"]["msd_times"] == pytest.approx(list(grid))
    assert out["tracer_collisions_total"] > out["tracer_collisions"] + 2000 * 19


def res_params(res):
    return DSMCParameters(alpha=1.0, alpha0=1.0, gas_particles=2000, tracers=2000, max_lag=4,
                          msd_max_collisions=8,
                          msd_times=tuple(res.accumulator.msd_times))


def test_msd_times_are_validated_and_counted_in_memory():
    with pytest.raises(ValueError, match="msd_times"):
        DSMCParameters(alpha=0.9, alpha0=0.9, msd_times=(1.0, 0.5))
    with pytest.raises(ValueError, match="msd_times"):
        DSMCParameters(alpha=0.9, alpha0=0.9, msd_times=(0.0, 1.0))
    with pytest.raises(ValueError, match="msd_times .*fewer msd_times"):
        DSMCParameters(alpha=0.9, alpha0=0.9, tracers=50000,
                       msd_times=tuple(np.geomspace(1e-3, 1e3, 200000)))
    p = DSMCParameters(alpha=0.9, alpha0=0.9, tracers=100, msd_times=(1.0, 2.0))
    assert "msd_times" not in DSMCParameters(alpha=0.9, alpha0=0.9).to_dict()
    assert p.to_dict()["msd_times"] == [1.0, 2.0]
    assert math.isfinite(p.min_tracer_collisions())
