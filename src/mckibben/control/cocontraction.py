"""Co-contraction: how one command drives the two muscles of an antagonistic joint.

Every controller of the package commands one number ``u`` in [0, 1]. On a
joint that number is the pressure difference, centred on the co-contraction
pressure ``P0``::

    dP = span (2 u - 1),   P1 = clip(P0 + dP, 0, P_max),   P2 = clip(P0 - dP, 0, P_max)

so ``u = 1/2`` holds both muscles at ``P0`` and a controller's gain in
``1/(rad s)`` is ``k_I / (2 span)`` for a joint gain ``k_I`` in Pa/(rad s)
(:meth:`CoContraction.controller_gain`). ``P0`` sets the joint's stiffness;
it may follow a schedule in time (piecewise linear, held beyond its ends):
the joint stiffens or softens while its controller holds the angle.

This piece is what lets PI, PID or sliding mode run on the joint unchanged:
the plant applies it to the held command, and the rig loop to the command
it writes to the two pressure outputs.

References
----------
Tondu 2014, Section 4 (double effect); Eq. (7) for the integral action.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validate import validate_nonnegative, validate_positive
from ..errors import ParameterError
from ..models.joint_plant import MAX_SCHEDULE, schedule_points

__all__ = ["CoContraction", "split", "schedule_value"]



@njit(cache=True, error_model="numpy")
def split(u, p0, span, p_max):
    """``(P1, P2)`` in Pa for the command ``u`` (dimensionless, [0, 1]), ``P0``, ``span`` and ``P_max`` in Pa.

    A non-finite command vents both muscles (0, 0).

    References
    ----------
    Tondu 2014, Section 4.
    """
    if not math.isfinite(u):
        return 0.0, 0.0
    dp = span * (2.0 * u - 1.0)
    return min(max(p0 + dp, 0.0), p_max), min(max(p0 - dp, 0.0), p_max)


@njit(cache=True, error_model="numpy")
def schedule_value(t, ts, vs, n):
    """The piecewise-linear schedule ``(ts[:n], vs[:n])`` at time ``t`` (s), held beyond its ends."""
    if n <= 1 or t <= ts[0]:
        return vs[0]
    for i in range(1, n):
        if t < ts[i]:
            w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
            return vs[i - 1] + w * (vs[i] - vs[i - 1])
    return vs[n - 1]


@dataclass(frozen=True)
class CoContraction:
    """The mapping from a controller's command to the two muscle pressures.

    Parameters
    ----------
    p0 : float
        Co-contraction pressure ``P0``, Pa (gauge, in [0, p_max]).
    p_max : float
        Full-scale pressure, Pa (> 0).
    span : float or None
        ``dP`` at ``u = 1``, Pa (> 0); None: ``p_max``.
    schedule : tuple of (t_s, p0_Pa) pairs, or None
        ``P0`` over time (at most :data:`MAX_SCHEDULE` points, times
        increasing); replaces ``p0`` when given.

    References
    ----------
    Tondu 2014, Section 4.
    """

    p0: float
    p_max: float
    span: float | None = None
    schedule: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "p_max", validate_positive("p_max", self.p_max, "Pa"))
        set_(self, "p0", _in_range("p0", self.p0, self.p_max))
        set_(self, "span", self.p_max if self.span is None else validate_positive("span", self.span, "Pa"))
        if self.schedule is not None:
            pts = schedule_points(self.schedule)
            if not 1 <= len(pts) <= MAX_SCHEDULE:
                raise ParameterError(f"`schedule` must have 1 to {MAX_SCHEDULE} (t, P0) points; got {len(pts)}")
            ts = [validate_nonnegative(f"schedule[{i}].t", t, "s") for i, (t, _) in enumerate(pts)]
            if any(b <= a for a, b in zip(ts, ts[1:])):
                raise ParameterError(f"`schedule` times must increase strictly; got {ts}")
            for i, (_, p) in enumerate(pts):
                _in_range(f"schedule[{i}].p0", p, self.p_max)
            set_(self, "schedule", pts)
        set_(self, "_arrays", self._slots())  # read every cycle by the rig loop: built once

    def _slots(self) -> tuple[np.ndarray, np.ndarray, int]:
        ts = np.zeros(MAX_SCHEDULE)
        vs = np.zeros(MAX_SCHEDULE)
        pts = self.schedule or ((0.0, self.p0),)
        for i, (t, p) in enumerate(pts):
            ts[i], vs[i] = t, p
        return ts, vs, len(pts)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, int]:
        """``(ts, p0s, n)``: the schedule in :data:`MAX_SCHEDULE` slots (s, Pa), ``n`` points used (copies)."""
        ts, vs, n = self.__dict__["_arrays"]
        return ts.copy(), vs.copy(), n

    def p0_at(self, t) -> np.ndarray:
        """``P0`` at time(s) ``t`` (s), Pa."""
        ts, vs, n = self.__dict__["_arrays"]
        t = np.asarray(t, dtype=float)
        if n == 1:
            return np.full(t.shape, vs[0])
        return np.interp(t, ts[:n], vs[:n])

    def pressures(self, u, t: float = 0.0) -> tuple[float, float]:
        """``(P1, P2)``, Pa, for the command ``u`` (dimensionless) at time ``t`` (s)."""
        return split(float(u), float(self.p0_at(t)), self.span, self.p_max)

    def command(self, dp: float) -> float:
        """The command ``u`` (dimensionless) that asks for the pressure difference ``dP`` (Pa), clipped to [0, 1]."""
        return min(max(0.5 + 0.5 * float(dp) / self.span, 0.0), 1.0)

    def controller_gain(self, k_joint: float) -> float:
        """A controller gain in 1/(rad s) from a joint gain ``k_I`` in Pa/(rad s): ``k_I / (2 span)``."""
        return float(k_joint) / (2.0 * self.span)

    def joint_gain(self, k_controller: float) -> float:
        """The joint gain ``k_I``, Pa/(rad s), of a controller gain in 1/(rad s): ``2 span k``."""
        return 2.0 * self.span * float(k_controller)


def _in_range(name: str, value, p_max: float) -> float:
    v = validate_nonnegative(name, value, "Pa")
    if v > p_max:
        raise ParameterError(f"`{name}` must lie in [0, {p_max:g}] Pa (p_max); got {v:g}")
    return v
