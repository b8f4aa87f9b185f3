"""Batch simulation: many parameter sets of one model structure, in parallel, metrics only.

Each run is a step response from rest at ``x0`` to ``x_d`` (the paper's
experiment), or follows one reference shared by the batch (up and down
steps), simulated by the same compiled kernels as :func:`simulate`,
in a ``numba.prange`` loop over runs (one thread per core). Trajectories
live only inside the loop; what comes back is one row of metrics per run,
computed by a compiled twin of :func:`~mckibben.analysis.metrics.segment_metrics`
with the same rules (a test holds the two equal).

References
----------
Tondu 2014, Eq. (3)-(7).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..analysis.metrics import (
    INSIDE_BAND_FRACTION,
    LEVEL_TOLERANCE_M,
    MIN_SEGMENT_SAMPLES,
    SETTLED_TAIL_FRACTION,
    SETTLING_BAND,
)
from ..control.integral import IntegralController
from ..control.reference import as_reference
from ..errors import ParameterError, SimulationWarning
from ..models.plant import MusclePlant
from ..models.rig import TwinPlant
from . import _kernels, _twin
from .engine import _controller_array, _sample_reference, _steps_per_period, _substeps, _twin_substeps

__all__ = ["METRICS", "BatchResult", "simulate_batch"]

METRICS = (
    "final_x_m",
    "max_x_m",
    "overshoot_pct",
    "t95_s",
    "steady_state_error_m",
    "settled",
    "saturated",
    "limit_contact",
    "stick_slip_transitions",
    "diverged",
    "substeps",
    "event_storms",
)
"""Columns of a batch result (t95_s is NaN where a step of the run has no t95; see :func:`simulate_batch`).

``event_storms`` counts the output steps where the event guard tripped
(more than 200 stick/slip events inside one step; the rest of that step is
skipped), as in ``SimulationResult.counters``.
"""

_NM = len(METRICS)


@njit(cache=True, error_model="numpy")
def _segment(xs, k0, k1, x_from, x_to, dt, res):
    """Overshoot (m), t95 (s, NaN if none) and settled (0/1) of one step over samples k0..k1."""
    step = x_to - x_from
    band = SETTLING_BAND * abs(step)
    sgn = 1.0 if step > 0 else -1.0
    last_out = -1
    over = 0.0
    for k in range(k0, k1 + 1):
        x = xs[k]
        if not math.isfinite(x):
            last_out = k
            continue
        if abs(x - x_to) > band:
            last_out = k
        b = (x - x_to) * sgn
        if b > over:
            over = b
    if last_out < 0:
        t95 = 0.0
    elif last_out == k1 or (last_out + 1) * dt > k1 * dt - INSIDE_BAND_FRACTION * (k1 - k0) * dt:
        t95 = math.nan
    else:
        t95 = (last_out + 1 - k0) * dt
    m = k1 - k0 + 1
    lo = math.inf
    hi = -math.inf
    tail_ok = True
    for k in range(k0 + min(int((1.0 - SETTLED_TAIL_FRACTION) * m), m - 2), k1 + 1):
        x = xs[k]
        if not math.isfinite(x):
            tail_ok = False
            break
        lo = min(lo, x)
        hi = max(hi, x)
    res[0] = over
    res[1] = t95
    res[2] = 1.0 if (math.isfinite(t95) and tail_ok and hi - lo < band) else 0.0


@njit(cache=True, error_model="numpy")
def _segments_summary(xs, xref, dt, out):
    """Worst overshoot (%), slowest t95 (s; NaN if a step has none), all settled, last level (m).

    Cuts ``xref`` as :func:`~mckibben.analysis.metrics.segment_bounds` does.
    """
    n = xref.shape[0]
    res = np.empty(3)
    worst = 0.0
    slow = 0.0
    settled = True
    steps = 0
    a = 0
    prev_step = False
    level = xref[n - 1]
    for k in range(1, n + 1):
        if k < n and abs(xref[k] - xref[k - 1]) <= LEVEL_TOLERANCE_M:
            continue
        b = k - 1
        if b - a + 1 < MIN_SEGMENT_SAMPLES:
            prev_step = False
            a = k
            continue
        k1 = min(b + 1, n - 1)
        x_to = xref[a]
        level = x_to
        if a == 0:
            x_from = xs[0]
        elif prev_step:
            x_from = xref[a - 1]
        else:
            x_from = x_to
        prev_step = True
        if abs(x_to - x_from) > LEVEL_TOLERANCE_M:
            _segment(xs, a, k1, x_from, x_to, dt, res)
            steps += 1
            worst = max(worst, res[0] / abs(x_to - x_from) * 100.0)
            slow = math.nan if (math.isnan(slow) or math.isnan(res[1])) else max(slow, res[1])
            settled = settled and res[2] > 0.0
        a = k
    out[0] = worst if steps else math.nan
    out[1] = slow if steps else math.nan
    out[2] = 1.0 if (settled and steps) else 0.0
    out[3] = level


@njit(cache=True, error_model="numpy")
def _metrics(xs, zs, ki, xref, dt, cnt, out):
    n = xs.shape[0]
    diverged = cnt[8] >= 0
    mx = -math.inf
    for k in range(n):
        if not math.isfinite(xs[k]):
            diverged = True
        elif xs[k] > mx:
            mx = xs[k]
    seg = np.empty(4)
    _segments_summary(xs, xref, dt, seg)
    saturated = False
    for k in range(n):
        if ki * zs[k] >= 1.0:
            saturated = True
            break
    out[0] = xs[n - 1]
    out[1] = mx
    out[2] = seg[0]
    out[3] = math.nan if diverged else seg[1]
    out[4] = seg[3] - xs[n - 1]
    out[5] = 1.0 if (seg[2] > 0.0 and not diverged) else 0.0
    out[6] = 1.0 if saturated else 0.0
    out[7] = 1.0 if (cnt[1] > 0 or cnt[2] > 0) else 0.0
    out[8] = cnt[0]
    out[9] = 1.0 if diverged else 0.0
    out[10] = cnt[6]
    out[11] = cnt[7]


@njit(cache=True)
def _reference(XD, RA, RB, i, n):
    """Run i's reference at the left and right ends of the intervals, and at the samples (m)."""
    if RA.shape[0] == 0:
        ra = np.full(n, XD[i])
        rb = ra
    else:
        ra = RA[0]
        rb = RB[0]
    xref = np.empty(n + 1)
    xref[:n] = ra
    xref[n] = rb[n - 1]
    return ra, rb, xref


@njit(parallel=True, cache=True, error_model="numpy")
def _batch_phen(P, C, XD, RA, RB, X0, NSUB, dt, n, out):
    for i in prange(P.shape[0]):
        ra, rb, xref = _reference(XD, RA, RB, i, n)
        xs = np.empty(n + 1)
        vs = np.empty(n + 1)
        zs = np.empty(n + 1)
        ws = np.empty(n + 1)
        us = np.empty(n + 1)
        modes = np.empty(n + 1, dtype=np.int8)
        cnt = np.zeros(9, dtype=np.int64)
        _kernels.simulate_hybrid(P[i], C[i], ra, rb, dt, NSUB[i], X0[i], 0.0, 0.0, xs, vs, zs, ws, us, modes, cnt)
        _metrics(xs, zs, C[i, 0], xref, dt, cnt, out[i])


@njit(parallel=True, cache=True, error_model="numpy")
def _batch_twin(Q, C, XD, RA, RB, X0, NSUB, dt, n, out):
    for i in prange(Q.shape[0]):
        ra, rb, xref = _reference(XD, RA, RB, i, n)
        xref[n] = ra[n - 1]  # the twin holds the last interval's left value, as simulate() records it
        fe = np.zeros(n)
        xs = np.empty(n + 1)
        vs = np.empty(n + 1)
        zs = np.empty(n + 1)
        ws = np.empty(n + 1)
        us = np.empty(n + 1)
        ps = np.empty(n + 1)
        pcs = np.empty(n + 1)
        modes = np.empty(n + 1, dtype=np.int8)
        cnt = np.zeros(9, dtype=np.int64)
        _twin.simulate_twin(Q[i], C[i], ra, fe, dt, NSUB[i], X0[i], 0.0, 0.0, 0.0, xs, vs, zs, ws, us, ps, pcs,
                            modes, cnt)
        _metrics(xs, zs, C[i, 0], xref, dt, cnt, out[i])


@dataclass(frozen=True)
class BatchResult:
    """Metrics of N runs: ``table[name]`` is an array of length N (see :data:`METRICS`)."""

    table: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.table.values())))


def _reference_arrays(x_d, reference, t: np.ndarray, N: int, x_max: float):
    """Per-run targets ``XD`` (m), or one shared reference at the left/right ends of the intervals (m)."""
    if (x_d is None) == (reference is None):
        raise ParameterError("give exactly one of `x_d` and `reference`; got "
                             + ("both" if reference is not None else "neither"))
    empty = np.empty((0, t.size - 1))
    if reference is None:
        return np.broadcast_to(np.asarray(x_d, dtype=float), (N,)).copy(), empty, empty
    ra, rb = _sample_reference(as_reference(reference), t, x_max)
    return np.full(N, np.nan), ra[None, :].copy(), rb[None, :].copy()


def simulate_batch(plants, controllers, x_d=None, *, reference=None, t_end: float, dt: float = 1e-3,
                   x0=0.0) -> BatchResult:
    """Simulate N closed-loop runs in parallel and return their metrics.

    Each row holds the run's summary over its step segments, by the rules
    of :mod:`mckibben.analysis.metrics` (cut at every change of the
    reference, each step measured from its own change and size):
    ``overshoot_pct`` is the worst over the steps, ``t95_s`` the slowest
    (NaN if any step has none), ``settled`` that every step settled, and
    ``steady_state_error_m`` is the last level minus the final position.
    ``final_x_m``, ``max_x_m`` and the flags cover the whole run.

    Parameters
    ----------
    plants : sequence of MusclePlant, or of TwinPlant
        One model structure for the whole batch.
    controllers : sequence of IntegralController
        Same length (a PressureController is normalised for a TwinPlant).
        The lag on the reference is not supported here (use :func:`simulate`).
    x_d : float or sequence of float, optional
        Step targets from t = 0, m (one step per run from ``x0``).
    reference : reference object, optional
        Instead of ``x_d``: one reference for every run (e.g. a
        ``StepSequence`` of up and down steps), m.
    t_end, dt : float
        Horizon and output step, s.
    x0 : float or sequence of float
        Start positions, m.

    Warns
    -----
    SimulationWarning
        Once, if the event guard tripped in any run (see the ``event_storms``
        column). Divergence is reported by the ``diverged`` column only: a
        sweep over gains meets it by design.

    References
    ----------
    Tondu 2014, Eq. (3)-(7); Section 3.2 (up and down steps).
    """
    from ..control.pressure import PressureController
    from .engine import _grid

    plants = list(plants)
    controllers = list(controllers)
    N = len(plants)
    if N == 0 or len(controllers) != N:
        raise ParameterError(f"`plants` and `controllers` must be non-empty and of equal length; got {N} and {len(controllers)}")
    twin = isinstance(plants[0], TwinPlant)
    kind = TwinPlant if twin else MusclePlant
    for i, p in enumerate(plants):
        if not isinstance(p, kind):
            raise ParameterError(f"`plants[{i}]` must be a {kind.__name__} like plants[0]; got {type(p).__name__}")
    t, n = _grid(t_end, dt)
    XD, RA, RB = _reference_arrays(x_d, reference, t, N, min(p.x_max for p in plants))
    X0 = np.broadcast_to(np.asarray(x0, dtype=float), (N,)).copy()
    C = np.empty((N, 7))
    NSUB = np.empty(N, dtype=np.int64)
    P = None
    for i, (p, c) in enumerate(zip(plants, controllers)):
        if twin and isinstance(c, PressureController):
            c = c.normalised(p)
        if twin and isinstance(c, IntegralController) and c.period is None:
            import dataclasses

            c = dataclasses.replace(c, period=p.mechanics.period)
        if not isinstance(c, IntegralController):
            raise ParameterError(f"`controllers[{i}]` must be an IntegralController; got {type(c).__name__}")
        if c.lag_on == "reference" and c.lag > 0 and not c.sampled:
            raise ParameterError("`lag_on='reference'` with a continuous controller is not supported by the batch engine")
        per = _steps_per_period(c, dt, t_end, name=f"controllers[{i}]")
        if reference is None and not 0.0 < XD[i] < p.x_max:
            raise ParameterError(f"`x_d[{i}]` must lie in (0, {p.x_max:g}) m; got {XD[i]:g}")
        if not 0.0 <= X0[i] <= p.x_max:
            raise ParameterError(f"`x0[{i}]` must lie in [0, {p.x_max:g}] m; got {X0[i]:g}")
        row = p.kernel_parameters()
        if P is None:
            P = np.empty((N, row.size))
        P[i] = row
        C[i] = _controller_array(c, c.lag, per)
        NSUB[i] = _twin_substeps(p, dt) if twin else _substeps(p, c, dt)
    out = np.full((N, _NM), np.nan)
    if twin:
        _batch_twin(P, C, XD, RA, RB, X0, NSUB, dt, n, out)
    else:
        _batch_phen(P, C, XD, RA, RB, X0, NSUB, dt, n, out)
    storms = out[:, METRICS.index("event_storms")]
    if np.any(storms > 0):
        warnings.warn(
            f"event guard tripped in {int(np.count_nonzero(storms))} of {N} run(s): more than "
            f"{_kernels._MAX_EVENTS_PER_INTERVAL} stick/slip events inside one output step (see `event_storms`)",
            SimulationWarning, stacklevel=2,
        )
    return BatchResult({name: out[:, j].copy() for j, name in enumerate(METRICS)})
