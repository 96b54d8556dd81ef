"""The parameter domain of the closed forms and its checks.

Every public function of :mod:`theory` passes its physical parameters through
:func:`validate_parameters` (or one of the single-parameter checks below), so
an out-of-range value raises ``ValueError`` naming the parameter, the value and
the allowed range instead of producing a silent wrong number.
"""

from __future__ import annotations

import numpy as np

__all__ = ["validate_parameters", "check_point", "check_dimension", "NoTwoDimensionalForm"]

DIMENSIONS = (2, 3)  # hard disks, hard spheres


class NoTwoDimensionalForm(ValueError):
    """A closed form asked for in d = 2 that the published sources give only for d = 3.

    The message starts "no 2-D form: " and says what exists instead.
    """


def _first_bad(x: np.ndarray, bad: np.ndarray) -> float:
    return float(np.asarray(x)[bad].ravel()[0])


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or an array of numbers; got {value!r}") from exc
    if np.isnan(x).any():
        raise ValueError(f"{name} must not be NaN")
    return x


def check_restitution(name: str, value) -> np.ndarray:
    """A coefficient of normal restitution: a number in (0, 1]."""
    x = _as_float_array(name, value)
    bad = ~((x > 0.0) & (x <= 1.0))
    if bad.any():
        raise ValueError(
            f"{name} (coefficient of normal restitution) must lie in (0, 1]; "
            f"got {_first_bad(x, bad):g}"
        )
    return x


def check_positive(name: str, value, what: str = "") -> np.ndarray:
    """A strictly positive finite number (a mass, size, density, ...)."""
    x = _as_float_array(name, value)
    bad = ~(np.isfinite(x) & (x > 0.0))
    if bad.any():
        label = f"{name} ({what})" if what else name
        raise ValueError(f"{label} must be a finite number > 0; got {_first_bad(x, bad):g}")
    return x


def check_nonnegative(name: str, value, what: str = "") -> np.ndarray:
    x = _as_float_array(name, value)
    bad = ~(x >= 0.0)  # +inf allowed: t -> infinity is a meaningful limit
    if bad.any():
        label = f"{name} ({what})" if what else name
        raise ValueError(f"{label} must be >= 0; got {_first_bad(x, bad):g}")
    return x


def validate_parameters(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """Check the tracer/gas parameters and broadcast them to float arrays.

    Parameters
    ----------
    alpha : array_like
        Gas-gas coefficient of normal restitution, in (0, 1].
    alpha0 : array_like
        Tracer-gas coefficient of normal restitution, in (0, 1].
    mass_ratio : array_like
        m0/m, > 0.
    size_ratio : array_like
        sigma0/sigma, > 0.
    chi, chi0 : array_like, optional
        Pair correlation functions at contact (gas-gas, tracer-gas), > 0.
        Dilute gas: chi = chi0 = 1 (the default).

    Returns
    -------
    tuple of ndarray
        ``(alpha, alpha0, mass_ratio, size_ratio, chi, chi0)`` as broadcast
        float arrays (0-d for scalar input).

    Raises
    ------
    ValueError
        Naming the offending parameter, its value and the allowed range, or
        saying that the shapes do not broadcast.
    """
    a = check_restitution("alpha", alpha)
    a0 = check_restitution("alpha0", alpha0)
    m = check_positive("mass_ratio", mass_ratio, "m0/m")
    s = check_positive("size_ratio", size_ratio, "sigma0/sigma")
    c = check_positive("chi", chi, "gas-gas pair correlation at contact")
    c0 = check_positive("chi0", chi0, "tracer-gas pair correlation at contact")
    try:
        return tuple(np.broadcast_arrays(a, a0, m, s, c, c0))
    except ValueError as exc:
        raise ValueError(
            "alpha, alpha0, mass_ratio, size_ratio, chi, chi0 have shapes that do not broadcast: "
            f"{a.shape}, {a0.shape}, {m.shape}, {s.shape}, {c.shape}, {c0.shape}"
        ) from exc


def check_dimension(dimension, name: str = "dimension") -> int:
    """The spatial dimension d of a closed form: the integer 2 (hard disks) or 3 (hard spheres).

    Returns it as a Python int.  Anything else (another number, 3.0, True, a string) raises
    ``ValueError`` naming ``name``.
    """
    ok = isinstance(dimension, (int, np.integer)) and not isinstance(dimension, (bool, np.bool_))
    if not ok or int(dimension) not in DIMENSIONS:
        raise ValueError(f"{name} must be 2 (hard disks) or 3 (hard spheres); got {dimension!r}")
    return int(dimension)


def check_point(alpha, alpha0, mass_ratio, size_ratio, *, dimension=3):
    """One parameter point of a simulation: four single numbers, checked as in
    :func:`validate_parameters`, and the dimension, checked by :func:`check_dimension`;
    returns the four parameters as Python floats.

    Raises
    ------
    ValueError
        Naming the offending parameter: out of its range, or not a single number
        (a simulation runs one point; an array would be a sweep); or naming
        ``dimension`` if it is not 2 or 3.
    """
    check_dimension(dimension)
    values = {"alpha": alpha, "alpha0": alpha0, "mass_ratio": mass_ratio,
              "size_ratio": size_ratio}
    for name, v in values.items():
        if isinstance(v, (bool, np.bool_)) or np.ndim(v) != 0:
            raise ValueError(f"{name} must be a single number; got {v!r}")
    checked = validate_parameters(alpha, alpha0, mass_ratio, size_ratio)[:4]
    return tuple(float(x) for x in checked)


def scalar_or_array(x):
    """Return a Python float for 0-d results, the array otherwise (scipy.special style)."""
    x = np.asarray(x)
    return x[()] if x.ndim == 0 else x
