"""validation/omega_map.py: its grid, its sweeps, the classification of its regions, quick run."""

import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import theory
from hcs_tracer.sweep import load_config

_PATH = Path(__file__).resolve().parents[1] / "validation" / "omega_map.py"
_spec = importlib.util.spec_from_file_location("omega_map", _PATH)
om = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(om)


def test_the_full_grid_is_alpha_01_to_1_and_mass_ratios_log_spaced_01_to_10():
    alphas, masses, sizes = om.map_grid()
    assert alphas == pytest.approx([0.1 * i for i in range(1, 11)], abs=1e-12)
    assert masses[0] == 0.1 and masses[-1] == 10.0 and len(masses) == 9
    steps = np.diff(np.log10(masses))
    assert steps == pytest.approx(np.full(8, 0.25), abs=2e-4)      # 4 a decade, 4 digits
    assert sizes == (0.5, 1.0, 2.0)
    assert len(alphas) * len(masses) * len(sizes) >= 200


@pytest.mark.parametrize("mode", ["full", "quick"])
def test_each_size_ratio_is_a_sweep_of_its_grid_with_alpha0_equal_alpha(tmp_path, mode):
    alphas, masses, _ = om.map_grid(mode == "quick")
    run = om.DSMC_RUN[mode]
    path = tmp_path / "s.toml"
    path.write_text(om.sweep_config(2.0, alphas, masses, run, "s.sweep"))
    sweep = load_config(path)
    assert sweep.method == "dsmc" and sweep.store == tmp_path / "s.sweep"
    assert len(sweep.points) == len(alphas) * len(masses)
    got = {(p.params.alpha, p.params.mass_ratio) for p in sweep.points}
    assert got == {(a, m) for a in alphas for m in masses}
    for p in sweep.points:
        q = p.params
        assert q.alpha0 == q.alpha and q.size_ratio == 2.0
        assert (q.gas_particles, q.tracers, q.msd_max_collisions) == (
            run["gas_particles"], run["tracers"], run["msd_max_collisions"])
        assert (p.replicas, p.seed, p.tracer_collisions) == (
            run["replicas"], run["seed"], run["tracer_collisions"])
        # every tracer counts Q = budget / (replicas x tracers) collisions, more than K + E
        q_per_tracer = run["tracer_collisions"] // (run["replicas"] * run["tracers"])
        assert q_per_tracer > q.max_lag + q.discard


def test_a_spot_check_is_an_edmd_sweep_of_one_point_with_the_tracer_options(tmp_path):
    path = tmp_path / "e.toml"
    spot = (0.7, 5.623, 0.5, 1000, (0.01,))
    path.write_text(om.spot_config(spot, 0.01, om.EDMD_RUN["full"], "e.sweep"))
    (point,) = load_config(path).points
    p = point.params
    assert (p.alpha, p.alpha0, p.mass_ratio, p.size_ratio, p.density) == (
        0.7, 0.7, 5.623, 0.5, 0.01)
    assert p.tracer_fraction == om.EDMD_TRACERS["tracer_fraction"] and not p.equal_tracer
    assert p.tracers == round(p.tracer_fraction * om.EDMD_RUN["full"]["particles"])
    assert p.collisions_per_tracer == 1000 and point.replicas == om.EDMD_RUN["full"]["replicas"]
    assert p.box_length < p.critical_length
    # a gas-particle tracer: every sphere is one, and Q is at least 2 (K + 1)
    path.write_text(om.spot_config((0.6, 1.0, 1.0, 1, (0.02,)), 0.02, om.EDMD_RUN["quick"],
                                   "g.sweep"))
    (point,) = load_config(path).points
    assert point.params.equal_tracer
    assert point.params.collisions_per_tracer == 2 * (point.params.max_lag + 1)


def _row(**kw):
    row = {"omega_theory": 0.5, "c2/c1": 0.5, "msd_per_collision_converged": True,
           "temperature_ratio": 1.0, "temperature_ratio_theory": 1.0}
    row.update(kw)
    return row


def test_classification_of_the_regions_against_hand_made_points():
    assert om.classify(_row()) == {"omega_diverges": False, "not_decayed": False,
                                   "omega_miss": False, "temperature_miss": False}
    assert om.classify(_row(omega_theory=1.0, **{"c2/c1": 0.999}))["omega_diverges"]
    assert not om.classify(_row(omega_theory=0.9999, **{"c2/c1": 0.9999}))["omega_diverges"]
    assert om.classify(_row(msd_per_collision_converged=False))["not_decayed"]
    # |c2/c1 - Omega| against 0.01, both signs
    assert om.classify(_row(**{"c2/c1": 0.5101}))["omega_miss"]
    assert om.classify(_row(**{"c2/c1": 0.4899}))["omega_miss"]
    assert not om.classify(_row(**{"c2/c1": 0.5099}))["omega_miss"]
    # the Maxwellian T0/T relative to the measured one, against 2 %, both signs
    assert om.classify(_row(temperature_ratio=24.2, temperature_ratio_theory=21.17))[
        "temperature_miss"]                                  # -12.5 %
    assert om.classify(_row(temperature_ratio=0.40, temperature_ratio_theory=0.4082))[
        "temperature_miss"]                                  # +2.05 %
    assert not om.classify(_row(temperature_ratio=0.40, temperature_ratio_theory=0.4078))[
        "temperature_miss"]                                  # +1.95 %


def _summary(c21=0.52, c21_se=0.001, t=1.25, t_se=0.01, omega=0.5, t_th=1.2):
    return {"alpha": 0.8, "alpha0": 0.8, "mass_ratio": 2.0, "size_ratio": 1.0,
            "tracer_collisions": 1000, "replicas": 4, "seed": 1,
            "parameters": {"gas_particles": 5000, "tracers": 10, "max_lag": 20},
            "theory": {"perseverance": omega, "temperature_ratio": t_th,
                       "msd_per_collision": 1 / (1 - omega)},
            "ratios": [c21, 0.53], "ratios_se": [c21_se, 0.002], "msd_per_collision": 2.1,
            "msd_per_collision_se": 0.01, "series_tail": 1e-6, "series_tail_se": 1e-6,
            "series_remainder": 1e-6, "msd_per_collision_converged": True,
            "temperature_ratio": t, "temperature_ratio_se": t_se, "core_seconds": 3.0}


def test_a_csv_row_carries_the_deviations_with_their_errors():
    row = om.map_row(_summary())
    assert row["c2/c1_minus_omega"] == pytest.approx(0.02)
    assert row["c2/c1_minus_omega_se"] == 0.001
    assert row["temperature_ratio_miss"] == pytest.approx(1.2 / 1.25 - 1)     # -4 %
    assert row["temperature_ratio_miss_se"] == pytest.approx(1.2 * 0.01 / 1.25 ** 2)
    assert row["omega_miss"] and row["temperature_miss"] and not row["omega_diverges"]
    assert set(om.CSV_FIELDS) == set(row)


def _edmd(density=0.01, **kw):
    s = _summary(**kw)
    s.update({"parameters": {"gas_particles": 500, "density": density, "max_lag": 20},
              "density": density, "particles": 500, "tracers": 500, "box_length": 10.0,
              "critical_length": 40.0, "collisions_per_tracer": 40, "clustering_warning": False})
    return s


def test_a_spot_check_row_has_z_against_the_dsmc_point():
    edmd = _edmd(c21=0.52, c21_se=0.003, t=1.0, t_se=0.0)
    dsmc = _summary(c21=0.50, c21_se=0.004, t=1.01, t_se=0.01)
    row = om.spot_row(edmd, dsmc, "n = 0.01")
    assert row["z_c2/c1"] == pytest.approx(0.02 / 0.005)
    assert row["box_over_critical_length"] == 0.25
    assert row["z_temperature_ratio"] is None         # EDMD's tracer is a gas particle: T0/T = 1
    edmd["temperature_ratio_se"] = 0.01
    assert om.spot_row(edmd, dsmc, "n = 0.01")["z_temperature_ratio"] == pytest.approx(
        -0.01 / math.hypot(0.01, 0.01))
    assert set(om.SPOT_FIELDS) == set(row)


def test_two_densities_extrapolate_linearly_to_zero_density():
    # c2/c1 = 0.50 + 0.3 n: 0.503 at n = 0.01 and 0.506 at 0.02 give 0.500 at n = 0
    runs = [_edmd(0.02, c21=0.506, c21_se=0.002), _edmd(0.01, c21=0.503, c21_se=0.001)]
    dsmc = _summary(c21=0.5, c21_se=0.0)
    rows = om.spot_rows(runs, dsmc)
    assert [r["estimate"] for r in rows] == ["n = 0.01", "n = 0.02", "n -> 0"]
    assert rows[-1]["edmd_c2/c1"] == pytest.approx(0.500)
    # SE: sqrt((2 x 0.001)^2 + 0.002^2), from q(0) = 2 q(0.01) - q(0.02)
    assert rows[-1]["edmd_c2/c1_se"] == pytest.approx(math.hypot(0.002, 0.002))
    assert rows[-1]["z_c2/c1"] == pytest.approx(0.0, abs=1e-9) and rows[-1]["density"] == 0.0
    assert om.final_spots(rows) == [rows[-1]]
    assert runs[1]["ratios"][0] == 0.503                 # the runs themselves are not changed


def test_quick_map_end_to_end_and_resumed(tmp_path):
    argv = ["--quick", "--quiet", "--workers", "2", "--out", str(tmp_path)]
    assert om.main(argv) == 0
    assert (tmp_path / "omega_map_quick.png").stat().st_size > 20_000
    rows = list(csv.DictReader((tmp_path / "omega_map_quick.csv").read_text().splitlines()))
    alphas, masses, sizes = om.map_grid(quick=True)
    assert len(rows) == len(alphas) * len(masses) * len(sizes)
    for r in rows:
        a, m, s = float(r["alpha"]), float(r["mass_ratio"]), float(r["size_ratio"])
        assert float(r["omega_theory"]) == pytest.approx(float(theory.perseverance(a, a, m, s)),
                                                         rel=1e-12)
        assert (r["omega_diverges"] == "True") == (float(r["omega_theory"]) >= 1.0)
        if (a, m, s) == (1.0, 1.0, 1.0):
            # the elastic gas: T0/T = 1 exactly; c2/c1 = 0.4124(3) (2e7 collisions, Table I
            # regenerated; the paper prints 0.413(0)).  Within 4 SE plus a margin: the SE of 3
            # replicas is itself uncertain by a factor ~2 (quick mode, 200 tracers a replica:
            # T0/T came out 1.0095 +- 0.0005 and 1.0044 +- 0.0090 with two gas sizes)
            assert abs(float(r["temperature_ratio"]) - 1.0) < (
                4 * float(r["temperature_ratio_se"]) + 0.015)
            assert abs(float(r["c2/c1"]) - 0.4124) < 4 * float(r["c2/c1_se"]) + 0.003
    spots = list(csv.DictReader((tmp_path / "omega_map_quick_edmd.csv").read_text().splitlines()))
    assert [s["estimate"] for s in spots] == ["n = 0.01", "n = 0.02", "n -> 0"]
    assert all(math.isfinite(float(s["z_c2/c1"])) for s in spots)
    # a rerun computes nothing: every record is in the stores
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "omega_map_quick_stores").rglob("*.h5")}
    assert len(stamp) == (len(rows) * om.DSMC_RUN["quick"]["replicas"]
                          + 2 * om.EDMD_RUN["quick"]["replicas"])
    assert om.main(argv) == 0
    assert {p: p.stat().st_mtime_ns
            for p in (tmp_path / "omega_map_quick_stores").rglob("*.h5")} == stamp
