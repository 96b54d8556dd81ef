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
