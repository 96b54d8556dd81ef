"""The toolchain fence: its vector kernels against numpy, and the plain-Numba path against the
fast one on the same events.

The plain path is run for real, in a subprocess with HCS_TRACER_PLAIN_NUMBA=1 (this file is
its script): DSMC trajectories must be bit-identical, and so every analysis total except the
lag sums and the full-block window sums, which must agree to 1e-12 of the magnitude of their
terms (the fast kernels round each fused multiply-add once, the plain loops twice).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import toolchain
from toolchain import _plain

ROWS = 128
TIMING = ("replica_wall_seconds", "equilibration_seconds", "replica_collisions_per_second")


# ------------------------------------------------------------------ the vector kernels
def _caller(kernels):
    lag_dots, window_sum, window_sums = kernels

    @numba.njit
    def run(R, acc, nrows, nlag, P, a0, N, nw, grid, out):
        lag_dots(R[0], R[1], R[2], acc, nrows, nlag)
        window_sums(P[0], P[1], P[2], a0, grid, out)
        return window_sum(P[0], P[1], P[2], a0, N, nw)

    return run


def _tree_in_order(v):
    """window_sum's documented order, in Python: halving down to 8 values, then pairs."""
    v = list(v) + [0.0] * (ROWS - len(v))
    h = ROWS // 2
    while h >= 8:
        v = [v[l] + v[l + h] for l in range(h)]
        h //= 2
    while len(v) > 1:
        v = [v[k] + v[k + 1] for k in range(0, len(v), 2)]
    return v[0]


@pytest.mark.parametrize("nrows, nlag, N, nw", [(ROWS, 72, 40, ROWS), (77, 8, 1, 1),
                                                (ROWS, 64, 96, 53)])
def test_block_kernels_follow_their_contract_on_both_paths(nrows, nlag, N, nw):
    rng = np.random.default_rng(nrows + nlag)
    R = rng.normal(size=(3, ROWS + nlag + 4))
    R[:, nrows:] = 0.0                       # the callers' zero padding
    a0 = 96
    P = rng.normal(size=(3, a0 + ROWS)).cumsum(axis=1)
    grid = np.array([1, 2, 3, 4, 6, 8, 11, 16, 23, 32, 45, 64, 96], np.int64)  # 6 + 6 + 1
    y = np.arange(nrows)
    lag_terms = np.array([(R[:, y] * R[:, y + m]).sum(axis=0) for m in range(nlag)])
    win = np.array([((P[:, a0:a0 + ROWS] - P[:, a0 - n:a0 - n + ROWS]) ** 2).sum() for n in grid])
    d = P[:, a0:a0 + nw] - P[:, a0 - N:a0 - N + nw]
    tree = _tree_in_order((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
    results = []
    for kernels in (toolchain.block_kernels(ROWS), _plain.block_kernels(ROWS)):
        acc = np.full(nlag, 0.25)            # the kernels add to what is there
        out = np.full(grid.size, 2.0)
        got_tree = _caller(kernels)(R, acc, nrows, nlag, P, a0, N, nw, grid, out)
        scale = np.abs(R[:, :ROWS]).sum() * np.abs(R).max() + 1.0
        np.testing.assert_allclose(acc, 0.25 + lag_terms.sum(axis=1), rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(out, 2.0 + win, rtol=1e-13)
        assert got_tree == tree       # no fused operation: the documented order, bit for bit
        results.append((acc, out))
    # fast and plain: within rounding of each other, not necessarily equal
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=1e-13)


def test_the_fast_path_is_selected_with_the_tested_versions():
    # numba and llvmlite are capped at the tested versions: there the fast path must work
    # (a silent fallback would cost speed); HCS_TRACER_PLAIN_NUMBA=1 is the only way out
    if os.environ.get(toolchain.ENVIRONMENT_VARIABLE, "") not in ("", "0"):
        pytest.skip("plain path forced by the environment")
    assert toolchain.MODE == "fast", toolchain.PLAIN_REASON
    assert toolchain.PLAIN_REASON is None
    from toolchain import _fast

    _fast.self_test(remembered=False)      # the probe itself, not its remembered pass


def _subprocess(code_or_args, **env):
    src = str(Path(toolchain.__file__).resolve().parents[1])
    e = dict(os.environ, PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    e.update(env)
    args = ["-c", code_or_args] if isinstance(code_or_args, str) else code_or_args
    run = subprocess.run([sys.executable, *args], env=e, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout


def test_a_broken_fast_path_selects_the_plain_one_with_a_warning():
    out = _subprocess(
        "import json, sys, warnings\n"
        "import numba\n"
        "sys.modules['numba.extending'] = None   # as if a Numba release had moved it\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    import toolchain\n"
        "print(json.dumps([toolchain.MODE, toolchain.PLAIN_REASON,\n"
        "                  [x.category.__name__ for x in w], [str(x.message) for x in w]]))\n",
        HCS_TRACER_PLAIN_NUMBA="")
    mode, reason, categories, messages = json.loads(out.splitlines()[-1])
    assert mode == "plain" and "numba.extending" in reason
    assert categories == ["RuntimeWarning"] and "plain Numba" in messages[0]


# ------------------------------------------------------------------ the same events
def _sums(out_path):
    """Run one DSMC replica and two synthetic accumulations; save every total and scalar."""
    from analysis import TracerAccumulator
    from analysis.synthetic import persistent_walk
    from dsmc import DSMCParameters, simulate

    arrays, info = {}, {}
    # 600 counted collisions per tracer: full super-blocks (s0 >= hm = 40) and a partial one
    p = DSMCParameters(alpha=0.7, alpha0=0.9, mass_ratio=1.5, gas_particles=500, tracers=64,
                       max_lag=20, msd_max_collisions=40)
    res = simulate(p, seed=5, tracer_collisions=64 * 600)
    for k, v in res.accumulator.totals().items():
        arrays[f"dsmc/{k}"] = np.asarray(v)
    info["scalars"] = {k: v for k, v in res.scalars.items() if k not in TIMING}
    for name, k, chunk in (("walk64", 64, 9_999), ("walk64_whole", 64, 10 ** 9),
                           ("walk70", 70, 9_999)):   # 8 and 9 lag vectors
        acc = TracerAccumulator(50, max_lag=k, msd_max_collisions=64, discard=3)
        ev = persistent_walk(np.random.default_rng(k), 50, 700, 1.0, 0.6)
        for a in range(0, len(ev), chunk):
            acc.accumulate(_rows(ev, a, a + chunk))
        for key, v in acc.totals().items():
            arrays[f"{name}/{key}"] = np.asarray(v)
    import analysis._kernels_fold as fold
    import analysis._kernels_pairs as pairs
    import dsmc._kernels as dk
    info["mode"] = toolchain.MODE
    info["qualnames"] = [fold.fold_rows.py_func.__qualname__, dk.advance.py_func.__qualname__]
    info["lag_dots_is_a_dispatcher"] = isinstance(pairs.lag_dots, numba.core.registry.CPUDispatcher)
    info["advance_options"] = sorted(dk.advance.targetoptions)
    np.savez(out_path, info=json.dumps(info), **arrays)


def _rows(ev, a, b):
    from analysis import CollisionEvents
    return CollisionEvents(ev.tracer[a:b], ev.time[a:b], ev.position[a:b], ev.v_pre[a:b],
                           ev.v_post[a:b])


def test_the_plain_path_gives_the_same_sums_on_the_same_events(tmp_path):
    fast_file, plain_file = tmp_path / "fast.npz", tmp_path / "plain.npz"
    _sums(fast_file)
    _subprocess([__file__, str(plain_file)], HCS_TRACER_PLAIN_NUMBA="1")
    fast, plain = np.load(fast_file), np.load(plain_file)
    fi, pi = json.loads(str(fast["info"])), json.loads(str(plain["info"]))
    # the subprocess really ran the plain kernels: their own cache names, loops, the runtime on
    assert pi["mode"] == "plain" and fi["mode"] == toolchain.MODE
    assert all(q.endswith(_plain.QUALNAME_SUFFIX) for q in pi["qualnames"])
    assert pi["lag_dots_is_a_dispatcher"] and "_nrt" not in pi["advance_options"]
    assert pi["scalars"] == fi["scalars"]                    # the same DSMC run, bit for bit
    assert sorted(fast.files) == sorted(plain.files)
    for key in fast.files:    # on either path, the chunking changes no bit
        if key.startswith("walk64_whole/"):
            chunked = key.replace("walk64_whole/", "walk64/")
            for f in (fast, plain):
                np.testing.assert_array_equal(f[key], f[chunked], err_msg=key)
    for key in fast.files:
        if key == "info":
            continue
        a, b = fast[key], plain[key]
        assert a.dtype == b.dtype and a.shape == b.shape, key
        group, name = key.split("/")
        if name == "lag_sums":
            # sum over pairs of |r_i . r_j| <= pair count x <r^2> (Cauchy-Schwarz, AM-GM)
            r2 = fast[f"{group}/lag_sums"][0] / fast[f"{group}/pair_counts"][0]
            scale = fast[f"{group}/pair_counts"] * r2
            assert np.all(np.abs(a - b) <= 1e-12 * scale), key
        elif name == "window_sums":
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=0, err_msg=key)
        else:
            np.testing.assert_array_equal(b, a, err_msg=key)


if __name__ == "__main__":
    _sums(sys.argv[1])
