"""Small validators, one per concept; each error names the argument.

Messages follow one pattern: "`name` must <rule>; got <value>".
"""

from __future__ import annotations

import math
from numbers import Real

from .errors import ParameterError


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


def validate_finite(name: str, value: object) -> float:
    """Return ``value`` as a float, refusing non-numbers, NaN and infinities."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"`{name}` must be a finite real number; got {_fmt(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"`{name}` must be a finite real number; got {_fmt(v)}")
    return v


def validate_positive(name: str, value: object, unit: str = "") -> float:
    """A finite number > 0."""
    v = validate_finite(name, value)
    if v <= 0.0:
        raise ParameterError(f"`{name}` must be > 0{_u(unit)}; got {_fmt(v)}")
    return v


def validate_nonnegative(name: str, value: object, unit: str = "") -> float:
    """A finite number >= 0."""
    v = validate_finite(name, value)
    if v < 0.0:
        raise ParameterError(f"`{name}` must be >= 0{_u(unit)}; got {_fmt(v)}")
    return v


def validate_interval(
    name: str,
    value: object,
    lo: float,
    hi: float,
    *,
    unit: str = "",
    open_lo: bool = False,
    open_hi: bool = False,
) -> float:
    """A finite number inside [lo, hi] (either end optionally open)."""
    v = validate_finite(name, value)
    bad = (v <= lo if open_lo else v < lo) or (v >= hi if open_hi else v > hi)
    if bad:
        left = "(" if open_lo else "["
        right = ")" if open_hi else "]"
        raise ParameterError(
            f"`{name}` must lie in {left}{lo:g}, {hi:g}{right}{_u(unit)}; got {_fmt(v)}"
        )
    return v


def validate_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """One of a fixed set of strings."""
    if value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ParameterError(f"`{name}` must be one of {allowed}; got {_fmt(value)}")
    return str(value)


def validate_vector(name: str, value: object):
    """``value`` as a 1-D float array (NaN allowed), else :class:`ParameterError` naming ``name``."""
    import numpy as np

    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be a 1-D array of numbers; got {type(value).__name__}") from None
    if v.ndim != 1:
        raise ParameterError(f"`{name}` must be a 1-D array; got shape {v.shape}")
    return v


def _u(unit: str) -> str:
    return f" {unit}" if unit else ""
