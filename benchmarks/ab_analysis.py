"""Paired A/B timing of variants of the `analysis` package, alternated in one process.

    .venv/bin/python benchmarks/ab_analysis.py base=src/analysis b256=/tmp/b256/src/analysis
    .venv/bin/python benchmarks/ab_analysis.py --tracers 200 --rounds 12 base=... new=...

On a shared host one run of the accumulator can move by 2x from one minute to the next, so
separate benchmark runs cannot tell a 5 % change. This script imports every variant (a copy of
an `analysis` package directory, e.g. from a `git worktree` or an edited copy) under its own
name. It then times the whole `accumulate()` of each on the same events, alternating the order
every round. It prints per variant the minimum and median ns per event and the median and
quartiles of the ratio to the first variant over the rounds. Also printed: a hash of its totals,
so a change meant to be bit-identical can be checked in the same run. Rows are
`bench_analysis.synthetic_chunk` rows (random tracer per row), chunks of 10^5, K = 64,
N_max = 64, the target case of bench_analysis.py. Nothing is saved: it prints a comparison,
not a figure.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_analysis  # noqa: E402

CHUNK = 100_000


def import_variant(name: str, package_dir: Path, into: Path):
    """The package at ``package_dir`` imported as ``analysis_<name>`` (a renamed copy)."""
    target = into / f"analysis_{name}"
    shutil.copytree(package_dir, target, ignore=shutil.ignore_patterns("__pycache__"))
    init = target / "__init__.py"
    # the package's own absolute imports must name the copy, not the installed `analysis`
    init.write_text(init.read_text().replace("from analysis.", f"from analysis_{name}."))
    return importlib.import_module(f"analysis_{name}")


def totals_hash(acc) -> str:
    h = hashlib.sha1()
    totals = acc.totals()
    for key in sorted(totals):
        v = totals[key]
        h.update(np.ascontiguousarray(v).tobytes() if hasattr(v, "shape") else repr(v).encode())
    return h.hexdigest()[:12]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("variants", nargs="+", metavar="NAME=DIR",
                   help="an analysis package directory per variant; the first is the reference")
    p.add_argument("--tracers", type=int, default=10_000)
    p.add_argument("--chunks", type=int, default=100, help="chunks of 10^5 rows per run")
    p.add_argument("--rounds", type=int, default=8)
    a = p.parse_args(argv)
    variants = {}
    for spec in a.variants:
        name, sep, path = spec.partition("=")
        if not sep or not name.isidentifier() or not (Path(path) / "accumulator.py").is_file():
            p.error(f"{spec!r}: expected NAME=DIR with DIR an analysis package "
                    f"(with accumulator.py)")
        variants[name] = Path(path).resolve()
    if len(variants) < 2:
        p.error("give at least two variants")
    rng = np.random.default_rng(1)
    ev, span = bench_analysis.synthetic_chunk(rng, a.tracers, CHUNK)
    with tempfile.TemporaryDirectory() as tmp:
        sys.path.insert(0, tmp)
        accs, chunks = {}, {}
        for name, path in variants.items():
            mod = import_variant(name, path, Path(tmp))
            accs[name] = mod.TracerAccumulator(a.tracers, max_lag=64, msd_max_collisions=64)
            chunks[name] = [mod.CollisionEvents(ev.tracer, ev.time + r * span, ev.position,
                                                ev.v_pre, ev.v_post) for r in range(a.chunks)]
            accs[name].accumulate(chunks[name][0].head(1000))   # compile before timing

        def run(name):
            acc = accs[name]
            acc.reset()
            c0 = time.process_time()
            for e in chunks[name]:
                acc.accumulate(e)
            return 1e9 * (time.process_time() - c0) / (a.chunks * CHUNK)

        names = list(variants)
        ns = {n: [] for n in names}
        for r in range(a.rounds):
            for n in (names if r % 2 == 0 else names[::-1]):
                ns[n].append(run(n))
        ref = np.array(ns[names[0]])
        print(f"{a.tracers} tracers, {a.chunks} x 10^5 rows per run, {a.rounds} rounds "
              f"(CPU ns per event; ratios paired by round, to {names[0]})")
        for n in names:
            x = np.array(ns[n])
            q1, q2, q3 = np.quantile(x / ref, [0.25, 0.5, 0.75])
            print(f"  {n:10s} min {x.min():6.1f}  median {np.median(x):6.1f}  "
                  f"ratio median {q2:.3f} [{q1:.3f}, {q3:.3f}]  totals {totals_hash(accs[n])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
