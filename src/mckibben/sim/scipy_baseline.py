"""The same closed loop written for scipy's ``solve_ivp``: a baseline, not an engine.

Used by the tests (an independent integration of the viscous model) and by
the benchmarks. The textile law's stiction cannot be expressed as an ODE;
here it is regularised, ``sgn(v) -> tanh(v / eps)``, so the mass creeps
instead of sticking, by an amount set by ``eps``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..control.integral import IntegralController
from ..errors import ParameterError
from ..models.plant import MusclePlant

__all__ = ["solve_ivp_step_response"]


def solve_ivp_step_response(
    plant: MusclePlant,
    controller: IntegralController,
    x_d: float,
    t_eval: np.ndarray,
    *,
    method: str = "LSODA",
    rtol: float = 1e-8,
    atol: float = 1e-11,
    eps: float = 1e-3,
):
    """Step response from rest at x = 0 with continuous control and the lag on the control.

    Parameters
    ----------
    x_d : float
        Step target, m. ``t_eval`` output times, s. ``eps`` tanh width, m/s.

    Returns
    -------
    (x, sol) : the contraction at ``t_eval`` (m) and scipy's solution object.
    """
    if controller.sampled or controller.lag_on != "control" or controller.anti_windup:
        raise ParameterError("`controller` must be continuous, lag on the control, no anti-windup")
    p = plant.kernel_parameters()
    xmax, G, rM, law, cv, rs, rk, vk = p
    law = int(law)
    ki = controller.k_i
    lag = controller.lag

    def rhs(t, y):
        x, v, z, w = y
        uc = min(max(ki * z, 0.0), 1.0)
        u = w if lag > 0 else uc
        shape = max(0.0, 1.0 - x / xmax)
        if law == 1:
            f = cv * v
        elif law == 2:
            f = u * math.tanh(v / eps) * ((rs - rk) * math.exp(-abs(v) / vk) + rk)
        elif law == 3:
            f = u * math.tanh(v / eps) * rs
        else:
            f = 0.0
        a = G * (u * shape - f - rM)
        dx = v
        if x <= 0.0 and v <= 0.0:
            # Resting on the rest stop: the support takes any downward force.
            dx = max(v, 0.0)
            a = max(a, 0.0)
        dw = (uc - w) / lag if lag > 0 else 0.0
        return (dx, a, x_d - x, dw)

    t_eval = np.asarray(t_eval, dtype=float)
    sol = solve_ivp(
        rhs, (float(t_eval[0]), float(t_eval[-1])), [0.0, 0.0, 0.0, 0.0],
        method=method, t_eval=t_eval, rtol=rtol, atol=atol,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol.y[0], sol
