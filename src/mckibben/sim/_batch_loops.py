"""The batch's parallel loops over runs: a template specialised per plant and controller.

``run_driver`` runs sampled controllers through the one driver
(``sim._driver.drive``, bound below); ``run_hybrid`` runs the continuous
integral law through the plant's own exact kernel (``simulate_hybrid``).
One row of metrics per run comes back
(:func:`mckibben.sim._batch_metrics.metrics`), and the trajectories asked
for: ``TR[j, ROWS[i], :]`` receives column ``COLS[j]`` of run ``i`` (a plant
state slot, or :data:`TRACE_U` for the applied command); ``TR`` is a
(1, 1, 1) dummy and ``COLS`` empty when none is asked for.

References
----------
Tondu 2014, Eq. (3)-(7).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from mckibben.sim._batch_metrics import metrics, reference
from mckibben.sim.counters import COUNTERS

# <bindings>
from mckibben.sim._driver import drive
from mckibben.sim._kernels import simulate_hybrid as hybrid
from mckibben.sim._kernels import K_I
# </bindings>

_NC = COUNTERS.size
TRACE_U = -1
"""The trace column code of the applied command (other codes: a plant state slot)."""


@njit(cache=True, error_model="numpy")
def _trace(TR, COLS, row, rec_p, us, u0):
    """Run ``row``'s asked-for columns of ``rec_p`` (or ``us``, its first sample ``u0``) into ``TR``."""
    for j in range(COLS.shape[0]):
        c = COLS[j]
        if c == TRACE_U:
            TR[j, row, 0] = u0
            for k in range(1, us.shape[0]):
                TR[j, row, k] = us[k]
        else:
            for k in range(rec_p.shape[0]):
                TR[j, row, k] = rec_p[k, c]


@njit(parallel=True, cache=True, error_model="numpy")
def run_driver(PP, PS0, CP, CS0, U0, XD, RA, RB, CUTS, dt, n, PER, PERIOD, HSUB, SENSE, FE, ROWS, TR, COLS,
               x_col, sat_col, SAT_GAIN, hi, out):
    """Sampled runs: plant/controller parameter and initial-state rows, per-run period and substep.

    ``CUTS``: the segments of the runs' reference (``_batch_metrics.segment_cuts``), shared by all runs;
    ``SENSE``: one sensor row per run (layout SENSOR); ``FE``: the external force (N) over each output
    step, one row shared (shape (1, n)) or row ``ROWS[i]`` for run ``i``; ``U0``: the command recorded
    at t = 0 (the one that holds the start).
    """
    for i in prange(PP.shape[0]):
        ra, rb, xref = reference(XD, RA, RB, i, n)
        fe = FE[0] if FE.shape[0] == 1 else FE[ROWS[i]]
        ps = PS0[i].copy()
        cs = CS0[i].copy()
        rec_p = np.empty((n + 1, ps.shape[0]))
        rec_c = np.empty((n + 1, cs.shape[0]))
        us = np.empty(n + 1)
        cnt = np.zeros(_NC, dtype=np.int64)
        drive(PP[i], ps, CP[i], cs, ra, fe, dt, PER[i], PERIOD[i], HSUB[i], SENSE[i], rec_p, rec_c, us, cnt)
        _trace(TR, COLS, ROWS[i], rec_p, us, U0[i])
        xs = rec_p[:, x_col]
        if sat_col >= 0:
            metrics(xs, rec_c[:, sat_col], SAT_GAIN[i], hi, xref, CUTS, dt, cnt, out[i])
        else:
            metrics(xs, us, 1.0, hi, xref, CUTS, dt, cnt, out[i])


@njit(parallel=True, cache=True, error_model="numpy")
def run_hybrid(P, C, XD, RA, RB, CUTS, X0, NSUB, dt, n, ROWS, TR, COLS, out):
    """Continuous integral runs on the plant's exact kernel (``C``: its CONTINUOUS_INTEGRAL rows; ``CUTS``:
    as in :func:`run_driver`; traces: only the position, any code but TRACE_U, and the command)."""
    for i in prange(P.shape[0]):
        ra, rb, xref = reference(XD, RA, RB, i, n)
        xs = np.empty(n + 1)
        vs = np.empty(n + 1)
        zs = np.empty(n + 1)
        ws = np.empty(n + 1)
        zfs = np.empty(n + 1)
        us = np.empty(n + 1)
        modes = np.empty(n + 1, dtype=np.int8)
        cnt = np.zeros(_NC, dtype=np.int64)
        hybrid(P[i], C[i], ra, rb, dt, NSUB[i], X0[i], 0.0, 0.0, 0.0, xs, vs, zs, ws, zfs, us, modes, cnt)
        for j in range(COLS.shape[0]):
            src = us if COLS[j] == TRACE_U else xs
            for k in range(n + 1):
                TR[j, ROWS[i], k] = src[k]
        metrics(xs, zs, C[i, K_I], 1.0, xref, CUTS, dt, cnt, out[i])
