"""Compiled pieces of the pneumatic chain shared by the twins' kernels (``sim._twin``, ``sim._joint``).

The muscle chamber's volume and its slope (the ideal cylinder of
``models.mckibben.TonduLopezMuscle.volume``, plus a dead volume) and the ISO
6358 mass flow through the orifice (``models.pneumatics.Orifice``), each of
plain arguments so that every kernel passes its own packed parameters.

References
----------
Tondu 2014, Section 3.2; ISO 6358-1:2013.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["chamber_volume", "chamber_slope", "flow_function", "mass_flow"]


@njit(cache=True, error_model="numpy")
def chamber_volume(v_dead, v_muscle, cos2a0, l0, x):
    """Chamber volume, m^3, at contraction ``x`` (m): ``V_dead + V_m [(1 - e) - (1 - e)^3 cos^2(alpha0)]``,
    with ``V_m = pi r0^2 l0 / sin^2(alpha0)`` (m^3) and ``e = x / l0``."""
    e = 1.0 - x / l0
    return v_dead + v_muscle * (e - e * e * e * cos2a0)


@njit(cache=True, error_model="numpy")
def chamber_slope(v_muscle, cos2a0, l0, x):
    """``dV/dx``, m^2, at contraction ``x`` (m)."""
    e = 1.0 - x / l0
    return v_muscle * (3.0 * e * e * cos2a0 - 1.0) / l0


@njit(cache=True, error_model="numpy")
def flow_function(r, b, rl):
    """ISO 6358's flow function of the pressure ratio ``r`` (critical ratio ``b``, laminar from ``rl``)."""
    if r <= b:
        return 1.0
    if r < rl:
        t = (r - b) / (1.0 - b)
        return math.sqrt(1.0 - t * t)
    t = (rl - b) / (1.0 - b)
    return math.sqrt(1.0 - t * t) * (1.0 - r) / (1.0 - rl)


@njit(cache=True, error_model="numpy")
def mass_flow(c_rho, b, rl, up, dn):
    """Mass flow, kg/s, from absolute pressure ``up`` to ``dn`` (Pa), signed (negative: back from ``dn``);
    ``c_rho`` = sonic conductance times the reference density, kg/(s Pa)."""
    if up >= dn:
        return c_rho * up * flow_function(dn / up, b, rl)
    return -c_rho * dn * flow_function(up / dn, b, rl)
