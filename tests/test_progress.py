"""Progress: the compile phase before the bar, the bar's total and ETA against the real run.

The bar counts collisions of any kind, transients included, against the tasks'
``expected_work()``; the kernels are compiled before it starts.  Checked on real runs, with
the bar's updates recorded in CPU seconds of this process (``--workers 1`` runs the replicas
here), so a busy host does not move the numbers.
"""

import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

import hcs_tracer.pool as pool
from hcs_tracer import points


class RecordingBar:
    """Stands for the tqdm bar: records (CPU seconds, count) at every update."""

    def __init__(self, total, *args, **kwargs):
        self.total = self.initial_total = total
        self.n = 0
        self.start = time.process_time()
        self.log = []

    def update(self, n=1):
        self.n += n
        self.log.append((time.process_time(), self.n))

    def refresh(self):
        pass

    def write(self, *args, **kwargs):
        pass

    def close(self):
        self.end = time.process_time()


@pytest.fixture
def bars(monkeypatch):
    made = []

    def bar(*args, **kwargs):
        made.append(RecordingBar(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(pool, "_progress_bar", bar)
    return made


def eta_ratio(bar, fraction=0.05):
    """The ETA a mean-rate bar shows once ``fraction`` of its total is done, over the time
    the run really took from there (1 = exact)."""
    t, n = next((t, n) for t, n in bar.log if n >= fraction * bar.initial_total)
    eta = (t - bar.start) * (bar.initial_total - n) / n
    return eta / (bar.end - t)


def test_dsmc_bar_counts_every_collision_and_its_eta_is_sane(bars):
    out = points.dsmc_point(0.8, 0.8, tracer_collisions=4_000_000, replicas=2, seed=1,
                            workers=1, quiet=True)
    (bar,) = bars
    from dsmc import DSMCParameters
    from dsmc.simulation import GAS_ONLY_WORK

    p = DSMCParameters(**out["parameters"])
    # collisions of any kind, transients included, those of the gas-alone transient (30 per
    # gas particle, in each replica) at the weight GAS_ONLY_WORK, as cheap as they are
    gas_only = 2 * math.ceil(p.equilibration * p.gas_particles / 2)
    done = (out["gas_collisions_total"] + out["tracer_collisions_total"]
            - (1 - GAS_ONLY_WORK) * gas_only)
    assert bar.n == pytest.approx(done, rel=1e-12)
    assert abs(done / bar.initial_total - 1) < 0.1      # the estimate (within ~6 %)
    assert bar.total == bar.n                           # corrected: the bar ends at 100 %
    early, later = eta_ratio(bar, 0.03), eta_ratio(bar, 0.1)
    print(f"DSMC: total {bar.initial_total:.4g} estimated, {done} done; ETA/real at 3 %: "
          f"{early:.2f}, at 10 %: {later:.2f}")
    # a loaded host moves CPU seconds per collision by up to ~2x within a run (shared
    # caches), hence bounds of 2.5x
    assert 0.4 < early < 2.5
    assert 0.4 < later < 2.5


def test_edmd_bar_counts_the_transient_and_its_eta_is_sane(bars):
    from edmd import EDMDParameters

    p = EDMDParameters(alpha=0.8, alpha0=0.8, gas_particles=2000, tracer_collisions=200_000,
                       max_lag=8, msd_max_collisions=16)
    out = points.edmd_point(p, replicas=2, seed=1, workers=1, quiet=True)
    (bar,) = bars
    transient = 2 * (p.equilibration * p.particles // 2)
    assert bar.n >= out["collisions"] + transient    # production and transient collisions
    assert abs(bar.n / bar.initial_total - 1) < 0.1
    assert bar.total == bar.n
    ratio = eta_ratio(bar)
    print(f"EDMD: total {bar.initial_total:.4g} estimated, {bar.n} done; ETA/real at 5 %: "
          f"{ratio:.2f}")
    assert 0.4 < ratio < 2.5  # as for DSMC; measured 0.92-1.21 (uniform cost per collision)


def test_compile_phase_is_announced_before_the_bar(monkeypatch, capsys):
    monkeypatch.setattr(points, "COMPILE_NOTICE_SECONDS", 0.0)  # a cache load takes longer
    seconds = points.compile_kernels("dsmc")
    err = capsys.readouterr().err.splitlines()
    assert err == ["dsmc: compiling the DSMC kernels, once per machine (about 15 s) ...",
                   f"dsmc: kernels compiled in {seconds:.0f} s"]
    points.compile_kernels("dsmc", quiet=True)
    assert capsys.readouterr().err == ""


@pytest.mark.slow
@pytest.mark.parametrize("method, argv", [
    ("dsmc", ["dsmc", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
              "--gas-particles", "500", "--tracers", "200", "--max-lag", "8",
              "--msd-max-collisions", "16", "--workers", "2"]),
    ("edmd", ["edmd", "--alpha", "0.9", "--particles", "200", "--tracer-collisions", "4000",
              "--replicas", "2", "--max-lag", "4", "--transient", "2", "--workers", "2"])])
def test_first_run_with_an_empty_cache_says_it_compiles(method, argv, tmp_path):
    """NUMBA_CACHE_DIR an empty directory: the first run compiles, in the parent, once."""
    import os

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path),
               PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    r = subprocess.run([sys.executable, "-m", "hcs_tracer.cli", *argv], env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.replace("\r", "\n").splitlines() if x.strip()]
    assert lines[0] == (f"{method}: compiling the {method.upper()} kernels, once per machine "
                        f"({points.COMPILE_TIME[method]}) ...")
    assert lines[1].startswith(f"{method}: kernels compiled in ")
    print(lines[1])
    assert all("compil" not in x for x in lines[2:])   # the workers did not compile again
