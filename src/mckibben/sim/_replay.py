"""Open-loop replays of recorded commands, many runs in one compiled call: plants of one command ``u``.

A template for :func:`mckibben.sim._specialise.specialise`, bound to one
plant's compiled ``advance`` and ``start`` (see :mod:`mckibben.sim._driver`).
Run ``i`` of the padded arrays is one (plant, log) pair: its packed
parameters ``pp[i]``, its state ``ps[i]`` at rest (set to its start mode
here), its commands ``cmd[i, k, 0]`` (the plant's ``u``, each held over
``[t_k, t_{k+1})``), its intervals ``dts[i, k]`` (s), its RK4 substep bound
``hsub[i]`` (s) and its sample count ``lengths[i]``. No external force acts
(``fe = 0``). Each sample's state slots ``cols`` go to ``out[i, k, :]``; a
run whose state turns non-finite stops there (``ok[i]`` False, the counter
``diverged_at`` the sample, the rest of ``out`` left as the caller filled it,
NaN). Runs never interact, so a run's result does not depend on the others
nor on the thread that ran it.

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

from numba import njit, prange

from mckibben.sim.counters import C_DIVERGED_AT

# <bindings>
from mckibben.sim._twin import advance, start
# </bindings>


@njit(cache=True, error_model="numpy")
def _record(st, cols, out, i, k):
    for c in range(cols.shape[0]):
        out[i, k, c] = st[cols[c]]


@njit(cache=True, error_model="numpy")
def _run(pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt, i):
    q = pp[i]
    st = ps[i]
    start(q, st)
    cnt[i, C_DIVERGED_AT] = -1
    ok[i] = True
    _record(st, cols, out, i, 0)
    for k in range(lengths[i] - 1):
        if not advance(q, st, cmd[i, k, 0], 0.0, dts[i, k], hsub[i], True, cnt[i]):
            ok[i] = False
            cnt[i, C_DIVERGED_AT] = k + 1
            return
        _record(st, cols, out, i, k + 1)


@njit(cache=True, error_model="numpy")
def replay_serial(pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt):
    """Replay every run (one thread); see the module docstring for the arrays."""
    for i in range(ps.shape[0]):
        _run(pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt, i)


@njit(cache=True, error_model="numpy", parallel=True)
def replay_parallel(pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt):
    """:func:`replay_serial` with the runs shared among numba's threads (same results, run by run)."""
    for i in prange(ps.shape[0]):
        _run(pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt, i)
