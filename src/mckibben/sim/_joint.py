"""Compiled event-driven kernels of the antagonistic joint (``models.joint_plant.JointPlant``), a template per
friction law.

One degree of freedom (the angle ``th``, rad, and its rate ``om``, rad/s),
two pressures that keep evolving while the link sticks (and, for the twin,
two converter pressures), and the friction law's state per muscle. Both
phases are integrated by RK4 substeps; every event (``om = 0`` under a law
with stiction, a stop, breakaway) is located by bisection on the substep
fraction, re-integrating from the substep's start, as in ``sim._twin``.

A template for :func:`mckibben.sim._specialise.specialise`: the friction
law's compiled pieces (``friction_force``, ``friction_static``,
``friction_state_rate`` and the constants ``FRICTION_STICTION``,
``FRICTION_NSTATE``) are bound per law. Parameters ``q``: layout
``models.joint_plant.JOINT_PARAMS`` then the law's (``fp = q[F0:]``); state
``st``: ``JOINT_STATE`` then the law's states of muscle 1 and of muscle 2.

Pieces for the engine's one driver: :func:`start`, :func:`measure`,
:func:`advance` (the command ``u`` split into two pressures by
``control.cocontraction.split``); for a served rig, :func:`advance_pressures`
(the two pressure commands themselves); for the linearisation, :func:`rates`.

References
----------
Tondu 2014, Section 4, Eq. (6), Section 3.2; ISO 6358-1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mckibben.control.cocontraction import schedule_value, split
from mckibben.models.joint_plant import JOINT_PARAMS, JOINT_STATE, MAX_SCHEDULE
from mckibben.sim._pneumatic import chamber_slope, chamber_volume, mass_flow
from mckibben.sim.counters import (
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

# <bindings>
from mckibben.models.friction.textile import force as friction_force
from mckibben.models.friction.textile import static_ratio as friction_static
from mckibben.models.friction.textile import state_rate as friction_state_rate
from mckibben.models.friction.textile import STICTION as FRICTION_STICTION
from mckibben.models.friction.textile import NSTATE as FRICTION_NSTATE
# </bindings>

(R, X0, TH_S, P_TH, C0, C1, C2, X_MAX, INERTIA, GRAV, TH_G, VISC, TH_LO, TH_HI, P_MAX, SPAN, F_REF, TAU_EXT, TWIN, LAG, T_CONV,
 P_ATM, NRT, N_POLY, C_RHO, B_CRIT, R_LAM, V_DEAD, V_MUSCLE, COS2A0, L0, RESOLUTION, N_SCHED) = \
    JOINT_PARAMS.indices[:33]
SCHED_T = JOINT_PARAMS.index("sched_t0")
SCHED_P = JOINT_PARAMS.index("sched_p0")
F0 = JOINT_PARAMS.size
S_X, S_V, S_P1, S_P2, S_PC1, S_PC2, S_MODE, S_S, S_T = JOINT_STATE.indices
S_Z1 = JOINT_STATE.size
S_Z2 = JOINT_STATE.size + FRICTION_NSTATE
_BISECT = 60
_MAX_EVENTS = MAX_EVENTS_PER_INTERVAL


@njit(cache=True, error_model="numpy")
def muscle_force(q, x, p):
    """One muscle's force, N, at contraction ``x`` (m) and gauge pressure ``p`` (Pa, less the threshold); never
    negative."""
    pe = p - q[P_TH]
    if pe <= 0.0 or x >= q[X_MAX]:
        return 0.0
    f = pe * (q[C0] + x * (q[C1] + x * q[C2]))
    return f if f > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def static_torque(q, th, p1, p2):
    """Muscles minus gravity plus the external torque, N m (no friction, at rest)."""
    r = q[R]
    d = th - q[TH_S]
    return r * (muscle_force(q, q[X0] + r * d, p1) - muscle_force(q, q[X0] - r * d, p2)) \
        - q[GRAV] * math.sin(th - q[TH_G]) + q[TAU_EXT]


@njit(cache=True, error_model="numpy")
def _volume(q, x):
    return chamber_volume(q[V_DEAD], q[V_MUSCLE], q[COS2A0], q[L0], x)


@njit(cache=True, error_model="numpy")
def _dvdx(q, x):
    return chamber_slope(q[V_MUSCLE], q[COS2A0], q[L0], x)


@njit(cache=True, error_model="numpy")
def _flow(q, up, dn):
    return mass_flow(q[C_RHO], q[B_CRIT], q[R_LAM], up, dn)


@njit(cache=True, error_model="numpy")
def _pressure_rate(q, x, vx, p, c):
    """Twin: ``dp/dt`` (Pa/s) of one muscle at contraction ``x`` (m) moving at ``vx`` (m/s), fed at ``c`` (Pa)."""
    patm = q[P_ATM]
    m = _flow(q, c + patm, p + patm)
    return (q[NRT] * m - q[N_POLY] * (p + patm) * _dvdx(q, x) * vx) / _volume(q, x)


@njit(cache=True, error_model="numpy")
def _activation(q, p):
    """The sleeve's activation ``max(p - P_th, 0) / (P_max - P_th)`` (1 at full pressure): the braid is pressed
    by what the bladder does not spend on opening itself (Eq. (6)'s ``u``)."""
    pe = p - q[P_TH]
    return (pe if pe > 0.0 else 0.0) / (q[P_MAX] - q[P_TH])


@njit(cache=True, error_model="numpy")
def _deriv(q, th, om, p1, p2, c1, c2, z1, z2, s, m1, m2, moving):
    """Rates of ``(th, om, p1, p2, c1, c2, z1, z2)``; ``m1``, ``m2``: the pressure commands, Pa."""
    r = q[R]
    x1 = q[X0] + r * (th - q[TH_S])
    x2 = q[X0] - r * (th - q[TH_S])
    w = r * om if moving else 0.0
    if q[TWIN] != 0.0:
        dc1 = (m1 - c1) / q[T_CONV]
        dc2 = (m2 - c2) / q[T_CONV]
        dp1 = _pressure_rate(q, x1, w, p1, c1)
        dp2 = _pressure_rate(q, x2, -w, p2, c2)
    else:
        dc1 = 0.0
        dc2 = 0.0
        if q[LAG] > 0.0:
            dp1 = (m1 - p1) / q[LAG]
            dp2 = (m2 - p2) / q[LAG]
        else:
            dp1 = 0.0
            dp2 = 0.0
    if not moving:
        return 0.0, 0.0, dp1, dp2, dc1, dc2, 0.0, 0.0
    fp = q[F0:]
    u1 = _activation(q, p1)
    u2 = _activation(q, p2)
    fr = friction_force(fp, u1, w, s, z1) - friction_force(fp, u2, -w, -s, z2)
    tau = r * (muscle_force(q, x1, p1) - muscle_force(q, x2, p2)) - q[GRAV] * math.sin(th - q[TH_G]) + q[TAU_EXT] \
        - q[VISC] * om - r * q[F_REF] * fr
    dz1 = 0.0
    dz2 = 0.0
    if FRICTION_NSTATE > 0:
        dz1 = friction_state_rate(fp, u1, w, z1)
        dz2 = friction_state_rate(fp, u2, -w, z2)
    return om, tau / q[INERTIA], dp1, dp2, dc1, dc2, dz1, dz2


@njit(cache=True, error_model="numpy")
def _rk4(q, y, h, s, m1, m2, moving):
    """One RK4 step of ``h`` (s) from the state tuple ``y``; returns the new tuple."""
    a0, a1, a2, a3, a4, a5, a6, a7 = y
    k1 = _deriv(q, a0, a1, a2, a3, a4, a5, a6, a7, s, m1, m2, moving)
    g = 0.5 * h
    k2 = _deriv(q, a0 + g * k1[0], a1 + g * k1[1], a2 + g * k1[2], a3 + g * k1[3], a4 + g * k1[4],
                a5 + g * k1[5], a6 + g * k1[6], a7 + g * k1[7], s, m1, m2, moving)
    k3 = _deriv(q, a0 + g * k2[0], a1 + g * k2[1], a2 + g * k2[2], a3 + g * k2[3], a4 + g * k2[4],
                a5 + g * k2[5], a6 + g * k2[6], a7 + g * k2[7], s, m1, m2, moving)
    k4 = _deriv(q, a0 + h * k3[0], a1 + h * k3[1], a2 + h * k3[2], a3 + h * k3[3], a4 + h * k3[4],
                a5 + h * k3[5], a6 + h * k3[6], a7 + h * k3[7], s, m1, m2, moving)
    c = h / 6.0
    return (a0 + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            a1 + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            a2 + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            a3 + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            a4 + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            a5 + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            a6 + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            a7 + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]))


@njit(cache=True, error_model="numpy")
def _held(y, th, om):
    """``y`` with the angle and rate replaced (the pressures and friction states kept)."""
    return th, om, y[2], y[3], y[4], y[5], y[6], y[7]


@njit(cache=True, error_model="numpy")
def _with_pressures(y, y1):
    """``y`` with the pressures of ``y1`` (the link at rest: angle, rate and friction states kept)."""
    return y[0], y[1], y1[2], y1[3], y1[4], y1[5], y[6], y[7]


@njit(cache=True, error_model="numpy")
def _margin(q, th, p1, p2, at_low, at_high):
    """``(g, dir)``: ``g > 0`` once the static torque beats the muscles' stiction in an allowed direction."""
    net = static_torque(q, th, p1, p2)
    lim = 0.0
    if FRICTION_STICTION:
        lim = q[R] * q[F_REF] * friction_static(q[F0:]) * (_activation(q, p1) + _activation(q, p2))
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
def _rest_mode(q, th):
    if th <= q[TH_LO]:
        return REST_LOW
    if th >= q[TH_HI]:
        return REST_HIGH
    return STICK


@njit(cache=True, error_model="numpy")
def _event_value(q, kind, y, s):
    if kind == 0:
        return s * y[1]
    if kind == 1:
        return y[0] - q[TH_LO]
    return q[TH_HI] - y[0]


@njit(cache=True, error_model="numpy")
def _load(st):
    z1 = st[S_Z1] if FRICTION_NSTATE > 0 else 0.0
    z2 = st[S_Z2] if FRICTION_NSTATE > 0 else 0.0
    return st[S_X], st[S_V], st[S_P1], st[S_P2], st[S_PC1], st[S_PC2], z1, z2


@njit(cache=True, error_model="numpy")
def _store(st, y):
    st[S_X] = y[0]
    st[S_V] = y[1]
    st[S_P1] = y[2]
    st[S_P2] = y[3]
    st[S_PC1] = y[4]
    st[S_PC2] = y[5]
    if FRICTION_NSTATE > 0:
        st[S_Z1] = y[6]
        st[S_Z2] = y[7]


@njit(cache=True, error_model="numpy")
def _finite(y):
    return math.isfinite(y[0]) and math.isfinite(y[1]) and math.isfinite(y[2]) and math.isfinite(y[3])


@njit(cache=True, error_model="numpy")
def _first_event(q, y, y1, hs, s, m1, m2, rev, out_lo, out_hi):
    """``(fraction, kind)`` of the earliest event in a slip substep (kind 0: om = 0, 1: lower stop, 2: upper)."""
    th_best = 1.0
    kind_best = -1
    for kk in range(3):
        if (kk == 0 and not rev) or (kk == 1 and not out_lo) or (kk == 2 and not out_hi):
            continue
        a = 0.0
        b = 1.0
        for _ in range(_BISECT):
            mid = 0.5 * (a + b)
            ym = _rk4(q, y, hs * mid, s, m1, m2, True)
            if _event_value(q, kk, ym, s) > 0.0:
                a = mid
            else:
                b = mid
        if b < th_best or kind_best < 0:
            th_best = b
            kind_best = kk
    return th_best, kind_best


@njit(cache=True, error_model="numpy")
def _breakaway(q, y, hs, m1, m2, at_low, at_high):
    """Fraction of a stuck substep at which the static torque first beats stiction."""
    a = 0.0
    b = 1.0
    for _ in range(_BISECT):
        mid = 0.5 * (a + b)
        ym = _rk4(q, y, hs * mid, 0.0, m1, m2, False)
        gm, _ = _margin(q, y[0], ym[2], ym[3], at_low, at_high)
        if gm > 0.0:
            b = mid
        else:
            a = mid
    return b


@njit(cache=True, error_model="numpy")
def advance_pressures(q, st, m1, m2, dt, hsub, cnt):
    """Advance ``st`` by ``dt`` (s) under held pressure commands ``m1``, ``m2`` (Pa): RK4 substeps of at most
    ``hsub`` (s) with events. ``q[TAU_EXT]`` holds the external torque (N m). Returns False if not finite."""
    y = _load(st)
    if q[TWIN] == 0.0 and q[LAG] <= 0.0:
        y = (y[0], y[1], m1, m2, y[4], y[5], y[6], y[7])
    mode = int(st[S_MODE])
    s = st[S_S]
    lo = q[TH_LO]
    hi = q[TH_HI]
    tau = 0.0
    events = 0
    while tau < dt * (1.0 - 1e-12):
        hs = hsub
        if tau + hs > dt:
            hs = dt - tau
        if mode == SLIP:
            y1 = _rk4(q, y, hs, s, m1, m2, True)
            cnt[C_SUBSTEPS] += 1
            rev = FRICTION_STICTION and s * y1[1] <= 0.0
            if not FRICTION_STICTION:
                s = 1.0 if y1[1] >= 0.0 else -1.0
            out_lo = y1[0] < lo
            out_hi = y1[0] > hi
            if not (rev or out_lo or out_hi) or (rev and y[1] == 0.0 and not out_lo and not out_hi):
                if rev:
                    # Fresh slip whose first substep ends with the wrong sign: rounding at the
                    # breakaway root; decide again at rest.
                    y1 = _held(y1, y1[0], 0.0)
                    g, d = _margin(q, y1[0], y1[2], y1[3], y1[0] <= lo, y1[0] >= hi)
                    if g <= 0.0:
                        mode = _rest_mode(q, y1[0])
                        cnt[C_STICK_SLIP] += 1
                y = y1
                tau += hs
                if not _finite(y):
                    break
                continue
            frac, kind = _first_event(q, y, y1, hs, s, m1, m2, rev, out_lo, out_hi)
            y = _rk4(q, y, hs * frac, s, m1, m2, True)
            tau += hs * frac
            cnt[C_EVENTS] += 1
            events += 1
            th = y[0]
            if kind == 1:
                th = lo
                cnt[C_LANDINGS] += 1
            elif kind == 2:
                th = hi
                cnt[C_HARD_STOP] += 1
            y = _held(y, th, 0.0)
            g, d = _margin(q, y[0], y[2], y[3], y[0] <= lo, y[0] >= hi)
            if g > 0.0:
                if d != s:
                    cnt[C_REVERSALS] += 1
                s = d
            else:
                mode = _rest_mode(q, y[0])
                if mode == STICK:
                    cnt[C_STICK_SLIP] += 1
        else:
            y1 = _rk4(q, y, hs, 0.0, m1, m2, False)
            cnt[C_SUBSTEPS] += 1
            at_low = y[0] <= lo
            at_high = y[0] >= hi
            g1, _ = _margin(q, y[0], y1[2], y1[3], at_low, at_high)
            if g1 <= 0.0:
                y = _with_pressures(y, y1)
                tau += hs
                if not math.isfinite(y[2]):
                    break
                continue
            frac = _breakaway(q, y, hs, m1, m2, at_low, at_high)
            y = _with_pressures(y, _rk4(q, y, hs * frac, 0.0, m1, m2, False))
            tau += hs * frac
            _, d = _margin(q, y[0], y[2], y[3], at_low, at_high)
            if mode == STICK:
                cnt[C_STICK_SLIP] += 1
            else:
                cnt[C_LIFT_OFFS] += 1
            mode = SLIP
            s = d
            y = _held(y, y[0], 0.0)
            cnt[C_EVENTS] += 1
            events += 1
        if events > _MAX_EVENTS:
            cnt[C_STORMS] += 1
            mode = _rest_mode(q, y[0])
            y = _held(y, y[0], 0.0)
            y = _with_pressures(y, _rk4(q, y, dt - tau, 0.0, m1, m2, False))
            tau = dt
    if q[TWIN] == 0.0:
        y = (y[0], y[1], y[2], y[3], y[2], y[3], y[6], y[7])
    _store(st, y)
    st[S_MODE] = mode
    st[S_S] = s
    return _finite(y)


@njit(cache=True, error_model="numpy")
def p0_now(q, t):
    """The co-contraction pressure ``P0`` (Pa) of the packed schedule at time ``t`` (s)."""
    n = int(q[N_SCHED])
    return schedule_value(t, q[SCHED_T:SCHED_T + MAX_SCHEDULE], q[SCHED_P:SCHED_P + MAX_SCHEDULE], n)


@njit(cache=True, error_model="numpy")
def advance(q, st, u, fe, dt, hsub, fresh, cnt):
    """Advance by ``dt`` (s) under the held command ``u`` (split at ``P0`` of the step's start) and an external
    torque ``fe`` (N m, positive raising ``theta``). Returns False if the state became non-finite."""
    t = st[S_T]
    m1, m2 = split(u, p0_now(q, t), q[SPAN], q[P_MAX])
    q[TAU_EXT] = fe
    ok = advance_pressures(q, st, m1, m2, dt, hsub, cnt)
    st[S_T] = t + dt
    return ok


@njit(cache=True, error_model="numpy")
def start(q, st):
    """Set the mode of a state at rest: slipping if the static torque already beats stiction."""
    th = st[S_X]
    st[S_V] = 0.0
    st[S_MODE] = _rest_mode(q, th)
    st[S_S] = 0.0
    q[TAU_EXT] = 0.0
    g0, d0 = _margin(q, th, st[S_P1], st[S_P2], th <= q[TH_LO], th >= q[TH_HI])
    if g0 > 0.0:
        st[S_MODE] = SLIP
        st[S_S] = d0


@njit(cache=True, error_model="numpy")
def measure(q, st):
    """The encoder's reading of the angle, rad: quantised to ``resolution`` (none if 0)."""
    th = st[S_X]
    res = q[RESOLUTION]
    return th if res <= 0.0 else res * math.floor(th / res + 0.5)


@njit(cache=True, error_model="numpy")
def rates(q, y, s, m1, m2, out):
    """The sliding field (for the linearisation): rates of ``y = (th, om, p1, p2, c1, c2, z1, z2)`` (an array)
    into ``out``, with the sliding sign ``s`` and the pressure commands ``m1``, ``m2`` (Pa)."""
    d = _deriv(q, y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], s, m1, m2, True)
    for i in range(8):
        out[i] = d[i]


@njit(cache=True, error_model="numpy")
def friction_power(q, u, v):
    """Power taken by both sleeves at command ``u`` (at ``P0(0)``) and joint speed ``v`` (rad/s), W."""
    m1, m2 = split(u, p0_now(q, 0.0), q[SPAN], q[P_MAX])
    s = 1.0 if v >= 0.0 else -1.0
    w = q[R] * v
    fp = q[F0:]
    fr = friction_force(fp, _activation(q, m1), w, s, 0.0) - friction_force(fp, _activation(q, m2), -w, -s, 0.0)
    return (q[R] * q[F_REF] * fr + q[VISC] * v) * v
