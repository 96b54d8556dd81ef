"""The files of a Table I run (validation/table1.py, validation/table1_disks.py).

``<stem>.md`` (the markdown report), ``<stem>.csv`` (one line per row of the table: the point,
c_{k+1}/c_k for k = 1..4 and their standard errors, then the run's own columns) and
``<stem>.json`` (the run's record, strict JSON).
"""

from __future__ import annotations

import csv
import os

POINT_COLUMNS = ("row", "alpha", "alpha0", "mass_ratio", "size_ratio")
RATIOS = 4


def write_table_files(directory, stem, markdown, records, columns, record) -> None:
    """Write the three files; ``columns``: the record keys after the ratios in the CSV."""
    from analysis.json_values import json_text

    with open(os.path.join(directory, f"{stem}.md"), "w") as fh:
        fh.write(markdown)
    with open(os.path.join(directory, f"{stem}.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(POINT_COLUMNS) + [f"c{k + 2}/c{k + 1}" for k in range(RATIOS)]
                   + [f"c{k + 2}/c{k + 1}_se" for k in range(RATIOS)] + list(columns))
        for rec in records:
            w.writerow([rec[c] for c in POINT_COLUMNS] + list(rec["ratios"][:RATIOS])
                       + list(rec["ratios_se"][:RATIOS]) + [rec.get(c) for c in columns])
    with open(os.path.join(directory, f"{stem}.json"), "w") as fh:
        fh.write(json_text(record, indent=1) + "\n")


def cpu_seconds() -> float:
    """CPU seconds of this process and of its finished children (the worker processes)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def costed_sweep(config, cost_path, *, workers, quiet):
    """Run the sweep of ``config``; returns (sweep, its run_sweep result, cost so far).

    The CPU and wall seconds of a run that computed records are added to the JSON file
    ``cost_path`` (with the tasks computed and the load average at the start), so the cost is
    what computing the records took, however many invocations it was spread over.
    """
    import json
    import sys
    import time

    from hcs_tracer.sweep import load_config, run_sweep

    load, t0, cpu0 = os.getloadavg()[0], time.perf_counter(), cpu_seconds()
    sweep = load_config(config)
    res = run_sweep(sweep, workers=workers, quiet=quiet, command=" ".join(sys.argv))
    spent = {"cpu_seconds": cpu_seconds() - cpu0, "wall_seconds": time.perf_counter() - t0,
             "tasks": res["computed"], "load_average_start": [load]}
    cost = {"cpu_seconds": 0.0, "wall_seconds": 0.0, "tasks": 0, "load_average_start": []}
    if os.path.exists(cost_path):
        with open(cost_path) as fh:
            cost = json.load(fh)
    if res["computed"]:
        cost = {k: cost[k] + spent[k] for k in cost}
        with open(cost_path, "w") as fh:
            json.dump(cost, fh, indent=1)
    return sweep, res, cost
