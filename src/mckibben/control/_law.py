"""The sampled integral law as a compiled kernel, shared by the Python
controller object and the simulation engines (one implementation only)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, error_model="numpy")
def lag_factor(dt, lag):
    """Exact discretisation of ``T w' = in - w`` over ``dt`` with a held input."""
    if lag <= 0.0:
        return 1.0
    return -math.expm1(-dt / lag)


@njit(cache=True, error_model="numpy")
def integral_step(z, w, x_ref, x, dt, k_i, lag, lag_on_ref, anti_windup):
    """One sample of ``u = k_I * integral(x_d - x) dt`` clipped to [0, 1].

    State ``(z, w)``: ``z`` the integral, m s; ``w`` the first-order lag
    state (the lagged command, or the lagged reference in m when
    ``lag_on_ref``). The integral uses the current error (backward rectangle),
    so the new measurement acts on the command at once.

    Returns ``(u, z_new, w_new)``.
    """
    a = lag_factor(dt, lag)
    if lag_on_ref:
        w = w + a * (x_ref - w)
        r = w
    else:
        r = x_ref
    z_new = z + dt * (r - x)
    if anti_windup:
        # Conditional integration: the integral never leaves the range that
        # maps onto the unsaturated command, so it cannot wind up.
        z_new = min(max(z_new, 0.0), 1.0 / k_i)
    uc = min(max(k_i * z_new, 0.0), 1.0)
    if lag_on_ref or lag <= 0.0:
        u = uc
    else:
        w = w + a * (uc - w)
        u = w
    return u, z_new, w
