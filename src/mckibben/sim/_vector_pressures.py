"""Many copies of a two-chamber plant (the joint) under two pressure commands each, in one compiled call.

The template of :mod:`mckibben.sim._vector` for plants whose kernel has
``advance_pressures(pp, ps, m1, m2, dt, hsub, cnt)`` (the antagonistic
joint): row ``i`` is advanced by ``dt`` (s) under the held pressure
commands ``m[i, 0]``, ``m[i, 1]`` (Pa); the external torque (N m) is the
plant's own parameter slot, set per row by the caller. :func:`chain_serial`
and :func:`chain_parallel` put the actuator and sensor chain of
:mod:`mckibben.sim._chain` around each row (both commands).

References
----------
Tondu 2014, Eq. (3)-(6); Section 4 (the antagonistic pair).
"""

from __future__ import annotations

from numba import njit, prange

from mckibben.sim._chain import DT, K, LATENCY, N_POSITION, N_PRESSURE, M_P1, M_P2, M_X, M_XPREV, SLOT1, SLOT2, issue, noisy

# <bindings>
from mckibben.sim._joint import advance_pressures, measure, start
# </bindings>


@njit(cache=True, error_model="numpy")
def _one(pp, ps, m, dt, hsub, active, ok, xm, cnt, i):
    if active[i] and ok[i]:
        ok[i] = advance_pressures(pp[i], ps[i], m[i, 0], m[i, 1], dt, hsub[i], cnt[i])
    xm[i] = measure(pp[i], ps[i])


@njit(cache=True, error_model="numpy")
def step_serial(pp, ps, m, dt, hsub, active, ok, xm, cnt):
    """Advance every active row by ``dt`` s (one thread; row i substeps of at most ``hsub[i]`` s); ``xm[i]``: row i's sensor reading after it."""
    for i in range(ps.shape[0]):
        _one(pp, ps, m, dt, hsub, active, ok, xm, cnt, i)


@njit(cache=True, error_model="numpy", parallel=True)
def step_parallel(pp, ps, m, dt, hsub, active, ok, xm, cnt):
    """:func:`step_serial` with the rows shared among numba's threads (same results, row by row)."""
    for i in prange(ps.shape[0]):
        _one(pp, ps, m, dt, hsub, active, ok, xm, cnt, i)


@njit(cache=True, error_model="numpy")
def start_rows(pp, ps, rows, xm):
    """Settle the mode of the rows ``rows`` at rest (the kernel's ``start``) and read their sensors."""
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
    queue[i, k % r, 1] = cmd[i, 1]
    back = (k - ints[i, LATENCY]) % r  # slots not yet written hold the start commands
    if ok[i]:
        ok[i] = advance_pressures(pp[i], ps[i], queue[i, back, 0], queue[i, back, 1], s[DT], hsub[i], cnt[i])
    k += 1
    ints[i, K] = k
    meas[i, M_XPREV] = meas[i, M_X]
    _read(pp, ps, keys, noise, meas, s, i, k)


@njit(cache=True, error_model="numpy")
def _read(pp, ps, keys, noise, meas, s, i, k):
    meas[i, M_X] = noisy(measure(pp[i], ps[i]), noise[i, N_POSITION], keys[i], k, 0)
    meas[i, M_P1] = noisy(ps[i, int(s[SLOT1])], noise[i, N_PRESSURE], keys[i], k, 1)
    meas[i, M_P2] = noisy(ps[i, int(s[SLOT2])], noise[i, N_PRESSURE], keys[i], k, 2)


@njit(cache=True, error_model="numpy")
def chain_serial(pp, ps, hsub, cnt, ok, active, bad, cmd_in, cmd, queue, ints, keys, noise, meas, s):
    """One period of every active row through its chain (one thread)."""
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
        _read(pp, ps, keys, noise, meas, s, i, ints[i, K])
        meas[i, M_XPREV] = meas[i, M_X]
