"""Many copies of one plant stepped in one compiled call: the vector form of the driver's ``advance``.

A template for :func:`mckibben.sim._specialise.specialise`, bound to one
plant's compiled pieces (``advance``, ``measure``, ``start``; see
:mod:`mckibben.sim._driver`). Row ``i`` of ``pp`` and ``ps`` is one copy's
parameter and state array (each may carry its own parameters: a load, a
friction scale); every row is advanced by ``dt`` (s) under its own held
command ``u[i]`` in [0, 1] and external force ``fe[i]`` (N; a torque, N m,
on a joint), independently of the others, so a row's result does not
depend on how many rows are stepped with it, nor on the thread that ran it.

:func:`chain_serial` / :func:`chain_parallel` put the actuator and sensor
chain of :mod:`mckibben.sim._chain` around each row: the command (Pa) is
rate-limited, clamped and delayed, the plant takes ``u = P / p_scale``,
and the encoder and the pressure are read with each row's noise.

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

from numba import njit, prange

from mckibben.sim._chain import DT, K, LATENCY, N_POSITION, N_PRESSURE, M_P1, M_X, M_XPREV, P_SCALE, SLOT1, issue, noisy

# <bindings>
from mckibben.sim._twin import advance, measure, start
# </bindings>


@njit(cache=True, error_model="numpy")
def _one(pp, ps, u, fe, dt, hsub, active, ok, xm, cnt, i):
    if active[i] and ok[i]:
        ok[i] = advance(pp[i], ps[i], u[i], fe[i], dt, hsub[i], True, cnt[i])
    xm[i] = measure(pp[i], ps[i])


@njit(cache=True, error_model="numpy")
def step_serial(pp, ps, u, fe, dt, hsub, active, ok, xm, cnt):
    """Advance every active row by ``dt`` s (one thread; row i substeps of at most ``hsub[i]`` s); ``xm[i]``: row i's sensor reading after it."""
    for i in range(ps.shape[0]):
        _one(pp, ps, u, fe, dt, hsub, active, ok, xm, cnt, i)


@njit(cache=True, error_model="numpy", parallel=True)
def step_parallel(pp, ps, u, fe, dt, hsub, active, ok, xm, cnt):
    """:func:`step_serial` with the rows shared among numba's threads (same results, row by row)."""
    for i in prange(ps.shape[0]):
        _one(pp, ps, u, fe, dt, hsub, active, ok, xm, cnt, i)


@njit(cache=True, error_model="numpy")
def start_rows(pp, ps, rows, xm):
    """Settle the mode of the rows ``rows`` at rest (the driver's ``start``) and read their sensors."""
    for j in range(rows.shape[0]):
        i = rows[j]
        start(pp[i], ps[i])
        xm[i] = measure(pp[i], ps[i])


@njit(cache=True, error_model="numpy")
def _chain_one(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s, i):
    if not active[i]:
        return
    issue(cmd_in[i], cmd[i], bad[i], s)
    r = queue.shape[1]
    k = ints[i, K]
    queue[i, k % r, 0] = cmd[i, 0]
    applied = queue[i, (k - ints[i, LATENCY]) % r, 0]  # slots not yet written hold the start command
    if ok[i]:
        ok[i] = advance(pp[i], ps[i], applied / s[P_SCALE], 0.0, s[DT], hsub[i], True, cnt[i])
    k += 1
    ints[i, K] = k
    meas[i, M_XPREV] = meas[i, M_X]
    meas[i, M_X] = noisy(measure(pp[i], ps[i]), noise[i, N_POSITION], keys[i], k, 0)
    slot = int(s[SLOT1])
    meas[i, M_P1] = noisy(ps[i, slot] if slot >= 0 else applied, noise[i, N_PRESSURE], keys[i], k, 1)


@njit(cache=True, error_model="numpy")
def chain_serial(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s):
    """One period of every active row through its chain (one thread); see the module docstring."""
    for i in range(ps.shape[0]):
        _chain_one(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s, i)


@njit(cache=True, error_model="numpy", parallel=True)
def chain_parallel(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s):
    """:func:`chain_serial` with the rows shared among numba's threads (same results, row by row)."""
    for i in prange(ps.shape[0]):
        _chain_one(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s, i)


@njit(cache=True, error_model="numpy")
def sense_rows(pp, ps, rows, cmd, ints, keys, noise, meas, s):
    """The readings of ``rows`` at their step counter (after a reset: both positions the same)."""
    for j in range(rows.shape[0]):
        i = rows[j]
        k = ints[i, K]
        meas[i, M_X] = noisy(measure(pp[i], ps[i]), noise[i, N_POSITION], keys[i], k, 0)
        meas[i, M_XPREV] = meas[i, M_X]
        slot = int(s[SLOT1])
        meas[i, M_P1] = noisy(ps[i, slot] if slot >= 0 else cmd[i, 0], noise[i, N_PRESSURE], keys[i], k, 1)
