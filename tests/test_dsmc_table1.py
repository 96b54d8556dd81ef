"""Slow: the four complete rows of Table I (m0/m = sigma0/sigma = 1, alpha = alpha0) by DSMC.

Every ratio c2/c1 .. c5/c4 within 3 combined standard errors (ours and the
paper's; a printed "(0)" is read as 5e-4) plus 0.001.  Run by `make validate`.
"""

import math

import pytest

from hcs_tracer.points import dsmc_point
from theory import TABLE1_COMPLETE_ROWS, TABLE1_SE_RESOLUTION


@pytest.mark.slow
@pytest.mark.parametrize("row", TABLE1_COMPLETE_ROWS, ids=lambda r: f"alpha={r['alpha']}")
def test_complete_row(row):
    out = dsmc_point(row["alpha"], row["alpha0"], row["mass_ratio"], row["size_ratio"],
                    tracer_collisions=10_000_000, replicas=10, seed=77 + row["row"], quiet=True)
    for k in range(4):
        ours, se = out["ratios"][k], out["ratios_se"][k]
        paper = row["ratios"][k]
        paper_se = max(row["ratios_se"][k], TABLE1_SE_RESOLUTION)
        tol = 3 * math.hypot(se, paper_se) + 0.001
        assert abs(ours - paper) <= tol, (k, ours, se, paper, paper_se)
    # the gas reached the HCS: a2 close to van Noije-Ernst for alpha >= 0.7 is tested in
    # test_dsmc.py; here T0/T = 1 for a tracer identical to the gas particles
    assert abs(out["temperature_ratio"] - 1.0) < 5 * out["temperature_ratio_se"] + 0.002
