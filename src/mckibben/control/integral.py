"""The single integral action of Tondu 2014, Eq. (7)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from .._validate import validate_choice, validate_nonnegative, validate_positive
from ._law import integral_step

__all__ = ["IntegralController", "ControllerState", "LAG_TARGETS"]

LAG_TARGETS = ("control", "reference")
"""Where the first-order lag acts: on the control ``u`` (the default) or on the reference."""


class ControllerState(NamedTuple):
    """State of :class:`IntegralController`: the integral ``z`` (m s) and the lag state ``w``."""

    z: float
    w: float


@dataclass(frozen=True)
class IntegralController:
    """``u = k_I * integral_0^t (x_d - x) dt``, clipped to [0, 1] (single effect).

    A negative integral gives ``u = 0``: the muscle deflates open-loop, as on
    the paper's rig. The paper adds a first-order transmission lag
    ``(1 - exp(-t/T))``; its text allows two readings, both offered:

    * ``lag_on="control"`` (default): the command passes through
      ``T u' = u_c - u`` before reaching the muscle (a slow valve/transmission);
    * ``lag_on="reference"``: the set-point is smoothed instead,
      ``x_d(t) = x_d (1 - exp(-t/T))`` for a step.

    The object is stateless: ``init()`` returns the state and ``step()``
    returns the command with the next state, so the same object runs in the
    simulator and against a rig clock. In continuous mode (``period=None``)
    the engine integrates the same law together with the plant.

    Parameters
    ----------
    k_i : float
        Integral gain ``k_I``, 1/(m s) (> 0).
    lag : float
        Lag time constant ``T``, s (>= 0; 0 disables it). Paper: 0.05 s.
    lag_on : {"control", "reference"}
    anti_windup : bool
        Conditional integration (off by default, as in the paper).
    period : float or None
        Sampling period, s, for a sampled (zero-order-hold) controller;
        ``None`` for continuous control.

    References
    ----------
    Tondu 2014, Eq. (7) and Section 2.2.
    """

    k_i: float
    lag: float = 0.05
    lag_on: str = "control"
    anti_windup: bool = False
    period: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_i", validate_positive("k_i", self.k_i, "1/(m s)"))
        object.__setattr__(self, "lag", validate_nonnegative("lag", self.lag, "s"))
        validate_choice("lag_on", self.lag_on, LAG_TARGETS)
        object.__setattr__(self, "anti_windup", bool(self.anti_windup))
        if self.period is not None:
            object.__setattr__(self, "period", validate_positive("period", self.period, "s"))

    @property
    def sampled(self) -> bool:
        """True for a sampled controller (``period`` set)."""
        return self.period is not None

    def init(self, x0: float = 0.0) -> ControllerState:
        """Initial state: empty integral; the reference lag starts at the measured ``x0`` (m)."""
        w = float(x0) if self.lag_on == "reference" else 0.0
        return ControllerState(0.0, w)

    def step(
        self, state: ControllerState, x_ref: float, x: float, dt: float
    ) -> tuple[float, ControllerState]:
        """Advance one sample of length ``dt`` (s) with reference and measurement in m.

        Returns the command ``u`` in [0, 1] to hold until the next sample, and the new state.
        """
        u, z, w = integral_step(
            float(state.z),
            float(state.w),
            float(x_ref),
            float(x),
            float(dt),
            self.k_i,
            self.lag,
            self.lag_on == "reference",
            self.anti_windup,
        )
        return u, ControllerState(z, w)
