"""Run every benchmarks/bench_*.py in turn (what `make bench` calls).

Each benchmark prints its figures and appends them, with the date, the command
and the machine load, to benchmarks/results/<part>.json.  Extra arguments are
passed to every benchmark (e.g. ``--quick``).
"""

from __future__ import annotations

import glob
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    scripts = sorted(glob.glob(os.path.join(HERE, "bench_*.py")))
    if not scripts:
        print("no benchmarks/bench_*.py found")
        return 0
    failed = []
    for path in scripts:
        name = os.path.basename(path)
        print(f"=== {name} (load average {os.getloadavg()[0]:.2f})", flush=True)
        t = time.perf_counter()
        r = subprocess.run([sys.executable, path, *argv])
        print(f"=== {name}: exit {r.returncode}, {time.perf_counter() - t:.0f} s", flush=True)
        if r.returncode != 0:
            failed.append(name)
    if failed:
        print("failed: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
