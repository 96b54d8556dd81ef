"""The paper's Table I, only as printed.

TABLE1_PARAMETERS : (24, 4) float array of (alpha, alpha0, m0/m, sigma0/sigma), in the
    paper's row order.
TABLE1_OMEGA : (24,) the paper's Omega column (Eq. Omegafinal, 4 decimals).
TABLE1_COMPLETE_ROWS : the 4 rows whose DSMC columns are printed
    (m0/m = sigma0/sigma = 1, alpha = alpha0): the ratios c2/c1, c3/c2, c4/c3,
    c5/c4 and their standard errors as printed ("0.683(1)" -> 0.683, 0.001).
    The paper rounds to the nearest thousandth and writes "(0)" for an error
    below 5e-4: such an error is stored as 0.0; use TABLE1_SE_RESOLUTION as its
    upper bound.  ``replicas`` is the number M of independent runs behind each
    row (App. B).

The DSMC columns of the other 20 rows are held out of the reference on
purpose; they are absent here and must not be guessed.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TABLE1_PARAMETERS", "TABLE1_OMEGA", "TABLE1_COMPLETE_ROWS", "TABLE1_SE_RESOLUTION"]

_ROWS = (
    # alpha, alpha0, m0/m, sigma0/sigma, Omega (paper)
    (0.4, 0.4, 1.0, 1.0, 0.6720),
    (0.6, 0.6, 1.0, 1.0, 0.5838),
    (0.8, 0.8, 1.0, 1.0, 0.4940),
    (1.0, 1.0, 1.0, 1.0, 0.4058),
    (0.4, 0.4, 2.0, 1.0, 0.8331),
    (0.6, 0.6, 2.0, 1.0, 0.7585),
    (0.8, 0.8, 2.0, 1.0, 0.6749),
    (1.0, 1.0, 2.0, 1.0, 0.5868),
    (0.4, 0.4, 0.5, 1.0, 0.5209),
    (0.6, 0.6, 0.5, 1.0, 0.4241),
    (0.8, 0.8, 0.5, 1.0, 0.3313),
    (1.0, 1.0, 0.5, 1.0, 0.2447),
    (0.4, 0.4, 1.0, 2.0, 0.6143),
    (0.6, 0.6, 1.0, 2.0, 0.5439),
    (0.8, 0.8, 1.0, 2.0, 0.4740),
    (1.0, 1.0, 1.0, 2.0, 0.4058),
    (0.4, 0.4, 1.0, 0.5, 0.7420),
    (0.6, 0.6, 1.0, 0.5, 0.6371),
    (0.8, 0.8, 1.0, 0.5, 0.5220),
    (1.0, 1.0, 1.0, 0.5, 0.4058),
    (0.4, 0.7, 1.0, 1.0, 0.5735),
    (0.6, 0.7, 1.0, 1.0, 0.5526),
    (0.8, 0.7, 1.0, 1.0, 0.5229),
    (1.0, 0.7, 1.0, 1.0, 0.4849),
)

TABLE1_PARAMETERS = np.array([r[:4] for r in _ROWS], dtype=float)
TABLE1_PARAMETERS.setflags(write=False)
TABLE1_OMEGA = np.array([r[4] for r in _ROWS], dtype=float)
TABLE1_OMEGA.setflags(write=False)

TABLE1_SE_RESOLUTION = 5e-4  # a printed "(0)" means a standard error below this

TABLE1_COMPLETE_ROWS = (
    {"row": 0, "alpha": 0.4, "alpha0": 0.4, "mass_ratio": 1.0, "size_ratio": 1.0,
     "ratios": (0.683, 0.683, 0.683, 0.684), "ratios_se": (0.000, 0.001, 0.002, 0.002),
     "omega": 0.6720, "replicas": 18},
    {"row": 1, "alpha": 0.6, "alpha0": 0.6, "mass_ratio": 1.0, "size_ratio": 1.0,
     "ratios": (0.591, 0.595, 0.597, 0.598), "ratios_se": (0.000, 0.001, 0.002, 0.003),
     "omega": 0.5838, "replicas": 17},
    {"row": 2, "alpha": 0.8, "alpha0": 0.8, "mass_ratio": 1.0, "size_ratio": 1.0,
     "ratios": (0.500, 0.506, 0.510, 0.513), "ratios_se": (0.000, 0.001, 0.002, 0.003),
     "omega": 0.4940, "replicas": 22},
    {"row": 3, "alpha": 1.0, "alpha0": 1.0, "mass_ratio": 1.0, "size_ratio": 1.0,
     "ratios": (0.413, 0.421, 0.425, 0.428), "ratios_se": (0.000, 0.001, 0.002, 0.005),
     "omega": 0.4058, "replicas": 20},
)
