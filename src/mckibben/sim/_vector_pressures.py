"""Many copies of a two-chamber plant (the joint) under two pressure commands each, in one compiled call.

The template of :mod:`mckibben.sim._vector` for plants whose kernel has
``advance_pressures(pp, ps, m1, m2, dt, hsub, cnt)`` (the antagonistic
joint): row ``i`` is advanced by ``dt`` (s) under the held pressure
commands ``m[i, 0]``, ``m[i, 1]`` (Pa); the external torque (N m) is the
plant's own parameter slot, set per row by the caller.

References
----------
Tondu 2014, Eq. (3)-(6); Section 4 (the antagonistic pair).
"""

from __future__ import annotations

from numba import njit, prange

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
