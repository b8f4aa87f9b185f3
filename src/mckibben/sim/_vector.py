"""Many copies of one plant stepped in one compiled call: the vector form of the driver's ``advance``.

A template for :func:`mckibben.sim._specialise.specialise`, bound to one
plant's compiled pieces (``advance``, ``measure``, ``start``; see
:mod:`mckibben.sim._driver`). Row ``i`` of ``pp`` and ``ps`` is one copy's
parameter and state array (each may carry its own parameters: a load, a
friction scale); every row is advanced by ``dt`` (s) under its own held
command ``u[i]`` in [0, 1] and external force ``fe[i]`` (N; a torque, N m,
on a joint), independently of the others, so a row's result does not
depend on how many rows are stepped with it, nor on the thread that ran it.

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

from numba import njit, prange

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
