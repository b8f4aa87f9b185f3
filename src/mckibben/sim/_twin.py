"""Compiled event-driven engine for the rig twin (``models.rig.TwinPlant``).

Same modes, counters and controller law as ``_kernels``; the plant has two
more states (muscle and converter pressure) that keep evolving while the
muscle sticks, so both phases are integrated by RK4 substeps and every
event (v = 0, a stop, breakaway) is located by bisection on the substep
fraction, re-integrating from the substep's start.

Plant parameter array ``q``: layout ``models.rig.TWIN_PARAMS``; state
array ``st``: layout ``models.rig.TWIN_STATE``. The pieces named for the
engine's one driver (``sim._driver``): :func:`start`, :func:`measure`,
:func:`advance`.

References
----------
Tondu 2014, Section 3.2, Eq. (6); ISO 6358-1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..models.rig import TWIN_PARAMS, TWIN_STATE
from ._pneumatic import chamber_slope, chamber_volume, mass_flow
from .counters import (
    C_DIVERGED_AT,
    C_EVENTS,
    C_HARD_STOP,
    C_LANDINGS,
    C_LIFT_OFFS,
    C_REVERSALS,
    C_STICK_SLIP,
    C_STORMS,
    C_SUBSTEPS,
    MAX_EVENTS_PER_INTERVAL,
    REST_HIGH,
    REST_LOW,
    SLIP,
    STICK,
)

(LENGTH, SECTION, TL_A, TL_B, TL_K, MASS, WEIGHT, LOAD, RS, RK, VK, X_HI, P_ATM, NRT, N_POLY, C_RHO, B_CRIT,
 R_LAM, V_DEAD, V_MUSCLE, COS2A0, T_CONV, RESOLUTION, P_MAX, EPS_MAX, K_BLADDER) = TWIN_PARAMS.indices
S_X, S_V, S_P, S_PC, S_MODE, S_S = TWIN_STATE.indices

_MAX_EVENTS_PER_INTERVAL = MAX_EVENTS_PER_INTERVAL
_BISECT = 60


@njit(cache=True, error_model="numpy")
def _force(q, p, x):
    """Muscle force on the load, N: the braid's (never negative) minus the bladder's spring."""
    e = x / q[LENGTH]
    f = 0.0
    if p > 0.0 and e < q[EPS_MAX]:
        f = q[SECTION] * p * (q[TL_A] * (1.0 - q[TL_K] * e) ** 2 - q[TL_B])
        if f < 0.0:
            f = 0.0
    return f - q[K_BLADDER] * x


@njit(cache=True, error_model="numpy")
def _volume(q, x):
    return chamber_volume(q[V_DEAD], q[V_MUSCLE], q[COS2A0], q[LENGTH], x)


@njit(cache=True, error_model="numpy")
def _dvdx(q, x):
    return chamber_slope(q[V_MUSCLE], q[COS2A0], q[LENGTH], x)


@njit(cache=True, error_model="numpy")
def _flow(q, up, dn):
    return mass_flow(q[C_RHO], q[B_CRIT], q[R_LAM], up, dn)


@njit(cache=True, error_model="numpy")
def _fric(q, p, v, s):
    if p <= 0.0:
        return 0.0
    a = s * v
    if a < 0.0:
        a = 0.0
    return s * p * ((q[RS] - q[RK]) * math.exp(-a / q[VK]) + q[RK])


@njit(cache=True, error_model="numpy")
def _deriv(q, x, v, p, pc, s, pcmd, moving):
    dpc = (pcmd - pc) / q[T_CONV]
    vol = _volume(q, x)
    dvol = _dvdx(q, x) * v if moving else 0.0
    patm = q[P_ATM]
    m = _flow(q, pc + patm, p + patm)
    dp = (q[NRT] * m - q[N_POLY] * (p + patm) * dvol) / vol
    if not moving:
        return 0.0, 0.0, dp, dpc
    dv = (_force(q, p, x) - _fric(q, p, v, s) - q[LOAD]) / q[MASS]
    return v, dv, dp, dpc


@njit(cache=True, error_model="numpy")
def _rk4(q, x, v, p, pc, h, s, pcmd, moving):
    k1x, k1v, k1p, k1c = _deriv(q, x, v, p, pc, s, pcmd, moving)
    h2 = 0.5 * h
    k2x, k2v, k2p, k2c = _deriv(q, x + h2 * k1x, v + h2 * k1v, p + h2 * k1p, pc + h2 * k1c, s, pcmd, moving)
    k3x, k3v, k3p, k3c = _deriv(q, x + h2 * k2x, v + h2 * k2v, p + h2 * k2p, pc + h2 * k2c, s, pcmd, moving)
    k4x, k4v, k4p, k4c = _deriv(q, x + h * k3x, v + h * k3v, p + h * k3p, pc + h * k3c, s, pcmd, moving)
    c = h / 6.0
    return (
        x + c * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
        v + c * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        p + c * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
        pc + c * (k1c + 2.0 * k2c + 2.0 * k3c + k4c),
    )


@njit(cache=True, error_model="numpy")
def _margin(q, p, x, at_low, at_high):
    """> 0 once the net force beats static friction in an allowed direction; returns (g, dir)."""
    net = _force(q, p, x) - q[LOAD]
    lim = q[RS] * p if p > 0.0 else 0.0
    g = -1.0e300
    d = 0.0
    if not at_high:
        g = net - lim
        d = 1.0
    if not at_low:
        gd = -net - lim
        if gd > g:
            g = gd
            d = -1.0
    return g, d


@njit(cache=True, error_model="numpy")
def _rest_mode(q, x):
    if x <= 0.0:
        return REST_LOW
    if x >= q[X_HI]:
        return REST_HIGH
    return STICK


@njit(cache=True, error_model="numpy")
def _event_value(q, kind, x, v, s):
    if kind == 0:
        return s * v
    if kind == 1:
        return x
    return q[X_HI] - x



@njit(cache=True, error_model="numpy")
def advance(q, st, u, fe, dt, hsub, fresh, cnt):
    """Advance the plant state ``st`` (layout ``TWIN_STATE``) by ``dt`` (s) under a held
    command ``u`` (the converter's set pressure ``u * p_max``) and an upward external
    force ``fe`` (N) on the load: RK4 substeps of at most ``hsub`` (s) with events.
    ``fresh`` (a new command this step) is not needed: the twin integrates its stick phase.

    Returns False if the state became non-finite.
    """
    pcmd = u * q[P_MAX]
    q[LOAD] = q[WEIGHT] - fe
    x = st[S_X]
    v = st[S_V]
    p = st[S_P]
    pc = st[S_PC]
    mode = int(st[S_MODE])
    s = st[S_S]
    xhi = q[X_HI]
    tau = 0.0
    events = 0
    while tau < dt * (1.0 - 1e-12):
        hs = hsub
        if tau + hs > dt:
            hs = dt - tau
        if mode == SLIP:
            x1, v1, p1, pc1 = _rk4(q, x, v, p, pc, hs, s, pcmd, True)
            cnt[C_SUBSTEPS] += 1
            kind = -1
            if s * v1 <= 0.0:
                kind = 0
            if x1 < 0.0:
                kind = 1 if kind < 0 else kind
            if x1 > xhi:
                kind = 2 if kind < 0 else kind
            if kind < 0 or (kind == 0 and v == 0.0 and x1 >= 0.0 and x1 <= xhi):
                if kind == 0:
                    # Fresh slip whose first substep ends with the wrong sign:
                    # rounding at the breakaway root; decide again at rest.
                    x, p, pc = x1, p1, pc1
                    v = 0.0
                    g, d = _margin(q, p, x, x <= 0.0, x >= xhi)
                    if g <= 0.0:
                        mode = _rest_mode(q, x)
                        cnt[C_STICK_SLIP] += 1
                else:
                    x, v, p, pc = x1, v1, p1, pc1
                tau += hs
                if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(p)):
                    break
                continue
            # Earliest event among v = 0, x = 0, x = xhi, by bisection.
            th_best = 1.0
            kind_best = -1
            for kk in range(3):
                if kk == 0 and not (s * v1 <= 0.0):
                    continue
                if kk == 1 and not (x1 < 0.0):
                    continue
                if kk == 2 and not (x1 > xhi):
                    continue
                lo = 0.0
                hi = 1.0
                for _ in range(_BISECT):
                    mid = 0.5 * (lo + hi)
                    xm2, vm2, pm2, cm2 = _rk4(q, x, v, p, pc, hs * mid, s, pcmd, True)
                    if _event_value(q, kk, xm2, vm2, s) > 0.0:
                        lo = mid
                    else:
                        hi = mid
                if hi < th_best or kind_best < 0:
                    th_best = hi
                    kind_best = kk
            x, v, p, pc = _rk4(q, x, v, p, pc, hs * th_best, s, pcmd, True)
            tau += hs * th_best
            cnt[C_EVENTS] += 1
            events += 1
            v = 0.0
            if kind_best == 1:
                x = 0.0
                cnt[C_LANDINGS] += 1
            elif kind_best == 2:
                x = xhi
                cnt[C_HARD_STOP] += 1
            g, d = _margin(q, p, x, x <= 0.0, x >= xhi)
            if g > 0.0:
                if d != s:
                    cnt[C_REVERSALS] += 1
                s = d
            else:
                mode = _rest_mode(q, x)
                if mode == STICK:
                    cnt[C_STICK_SLIP] += 1
            if events > _MAX_EVENTS_PER_INTERVAL:
                cnt[C_STORMS] += 1
                mode = _rest_mode(q, x)
                # Hold still for the rest of the interval; the pressures still evolve.
                _, _, p, pc = _rk4(q, x, 0.0, p, pc, dt - tau, 0.0, pcmd, False)
                tau = dt
        else:
            x1, v1, p1, pc1 = _rk4(q, x, 0.0, p, pc, hs, 0.0, pcmd, False)
            cnt[C_SUBSTEPS] += 1
            at_low = x <= 0.0
            at_high = x >= xhi
            g1, d1 = _margin(q, p1, x, at_low, at_high)
            if g1 <= 0.0:
                p, pc = p1, pc1
                tau += hs
                if not math.isfinite(p):
                    break
                continue
            lo = 0.0
            hi = 1.0
            for _ in range(_BISECT):
                mid = 0.5 * (lo + hi)
                _, _, pm2, cm2 = _rk4(q, x, 0.0, p, pc, hs * mid, 0.0, pcmd, False)
                gm, _ = _margin(q, pm2, x, at_low, at_high)
                if gm > 0.0:
                    hi = mid
                else:
                    lo = mid
            _, _, p, pc = _rk4(q, x, 0.0, p, pc, hs * hi, 0.0, pcmd, False)
            tau += hs * hi
            _, d = _margin(q, p, x, at_low, at_high)
            if mode == STICK:
                cnt[C_STICK_SLIP] += 1
            elif mode == REST_LOW:
                cnt[C_LIFT_OFFS] += 1
            mode = SLIP
            s = d
            v = 0.0
            cnt[C_EVENTS] += 1
            events += 1
            if events > _MAX_EVENTS_PER_INTERVAL:
                cnt[C_STORMS] += 1
                mode = _rest_mode(q, x)
                _, _, p, pc = _rk4(q, x, 0.0, p, pc, dt - tau, 0.0, pcmd, False)
                tau = dt
    st[S_X] = x
    st[S_V] = v
    st[S_P] = p
    st[S_PC] = pc
    st[S_MODE] = mode
    st[S_S] = s
    return math.isfinite(x) and math.isfinite(v) and math.isfinite(p)


@njit(cache=True, error_model="numpy")
def friction_power(q, u, v):
    """Power taken by the sleeve friction at command ``u`` (pressure ``u p_max``) and speed ``v`` (m/s), W."""
    s = 1.0 if v >= 0.0 else -1.0
    return _fric(q, u * q[P_MAX], v, s) * v


@njit(cache=True, error_model="numpy")
def start(q, st):
    """Set the mode of a state at rest: slipping if the pressure already beats static friction."""
    x = st[S_X]
    p = st[S_P]
    st[S_V] = 0.0
    st[S_MODE] = _rest_mode(q, x)
    st[S_S] = 0.0
    g0, d0 = _margin(q, p, x, x <= 0.0, x >= q[X_HI])
    if g0 > 0.0:
        st[S_MODE] = SLIP
        st[S_S] = d0


@njit(cache=True, error_model="numpy")
def measure(q, st):
    """The encoder's reading of ``x``, m: quantised to ``resolution`` (none if 0)."""
    x = st[S_X]
    res = q[RESOLUTION]
    return x if res <= 0.0 else res * math.floor(x / res + 0.5)
