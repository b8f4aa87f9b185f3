"""Step-response and tracking metrics of a simulated or measured run."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["StepMetrics", "step_metrics", "SETTLING_BAND"]

SETTLING_BAND = 0.05
"""Fraction of the step size defining the 95 % response time."""


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of a response to a step from ``x_start`` to ``x_target``.

    Attributes
    ----------
    final_x_m, max_x_m : float
        Last and largest contraction, m.
    overshoot_pct : float
        Largest excursion beyond the target, % of the step size (0 if none).
    t95_s : float or None
        95 % response time: after it, ``|x - x_target|`` stays within 5 % of
        the step size, s from the step instant; None if the run is not inside
        the band over at least its final 5 %.
    steady_state_error_m : float
        ``x_target - final_x_m``, m (positive when short of the target).
    tracking_error_min_m, tracking_error_max_m : float
        Range of ``x_ref - x`` over the run, m.
    saturated : bool
        The command reached the upper bound u = 1.
    limit_contact : bool
        The hard stop was hit or the muscle fell back onto its rest stop.
    settled : bool
        ``t95_s`` exists and the last 10 % of the run moves by less than the band.
    stick_slip_transitions : int
    diverged : bool
    """

    final_x_m: float
    max_x_m: float
    overshoot_pct: float
    t95_s: float | None
    steady_state_error_m: float
    tracking_error_min_m: float
    tracking_error_max_m: float
    saturated: bool
    limit_contact: bool
    settled: bool
    stick_slip_transitions: int
    diverged: bool

    @property
    def not_settled(self) -> bool:
        """Flag: the response did not settle inside the horizon."""
        return not self.settled

    def as_dict(self) -> dict:
        """Plain-Python dictionary (JSON-ready)."""
        d = asdict(self)
        d["not_settled"] = self.not_settled
        return d


def step_metrics(result, *, x_target: float | None = None, x_start: float | None = None,
                 t_step: float = 0.0) -> StepMetrics:
    """Compute :class:`StepMetrics` of a simulation result.

    Parameters
    ----------
    result : SimulationResult
    x_target : float, optional
        Step target, m; default the raw reference at the end of the run.
    x_start : float, optional
        Level before the step, m; default the initial contraction.
    t_step : float
        Step instant, s.
    """
    t = np.asarray(result.t)
    x = np.asarray(result.x)
    if x_target is None:
        x_target = float(result.x_ref[-1])
    if x_start is None:
        x_start = float(x[0])
    step = x_target - x_start
    if step == 0.0:
        raise ParameterError(f"`x_target` must differ from `x_start`; both are {x_start:g} m")
    diverged = bool(result.diverged) or not np.all(np.isfinite(x))
    xf = np.where(np.isfinite(x), x, np.inf)
    band = SETTLING_BAND * abs(step)
    after = t >= t_step
    dev = np.abs(xf - x_target)
    outside = np.where(after & (dev > band))[0]
    if diverged:
        t95 = None
    elif outside.size == 0:
        t95 = 0.0
    else:
        t_in = float(t[min(outside[-1] + 1, t.size - 1)])
        # Entering the band just before the end proves nothing: demand that
        # the run stays inside over at least its final 5 %.
        t95 = None if outside[-1] == t.size - 1 or t_in > t[-1] - 0.05 * (t[-1] - t_step) else t_in - t_step
    beyond = (x[after] - x_target) * np.sign(step)
    overshoot = float(max(0.0, np.nanmax(beyond)) / abs(step) * 100.0) if beyond.size else 0.0
    err = np.asarray(result.x_ref) - x
    tail = x[int(0.9 * x.size):]
    tail_ok = bool(np.all(np.isfinite(tail)) and np.ptp(tail) < band)
    return StepMetrics(
        final_x_m=float(x[-1]),
        max_x_m=float(np.nanmax(x)),
        overshoot_pct=overshoot,
        t95_s=t95,
        steady_state_error_m=float(x_target - x[-1]),
        tracking_error_min_m=float(np.nanmin(err)),
        tracking_error_max_m=float(np.nanmax(err)),
        saturated=bool(result.saturated),
        limit_contact=bool(result.limit_contact),
        settled=(t95 is not None) and tail_ok and not diverged,
        stick_slip_transitions=int(result.stick_slip_transitions),
        diverged=diverged,
    )
