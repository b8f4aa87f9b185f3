"""Batch simulation: many parameter sets of one model structure, in parallel, metrics only.

Each run is a step response from rest at ``x0`` to ``x_d`` (the paper's
experiment), simulated by the same compiled kernels as :func:`simulate`,
in a ``numba.prange`` loop over runs (one thread per core). Trajectories
live only inside the loop; what comes back is one row of metrics per run,
computed by a compiled twin of :func:`~mckibben.analysis.metrics.step_metrics`
(a test holds the two equal).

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

from ..analysis.metrics import SETTLING_BAND
from ..control.integral import IntegralController
from ..errors import ParameterError, SimulationWarning
from ..models.plant import MusclePlant
from ..models.rig import TwinPlant
from . import _kernels, _twin
from .engine import _controller_array, _steps_per_period, _substeps, _twin_substeps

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
"""Columns of a batch result (t95_s is NaN where the run does not settle).

``event_storms`` counts the output steps where the event guard tripped
(more than 200 stick/slip events inside one step; the rest of that step is
skipped), as in ``SimulationResult.counters``.
"""

_NM = len(METRICS)


@njit(cache=True, error_model="numpy")
def _metrics(xs, zs, ki, x_target, x_start, dt, cnt, out):
    n = xs.shape[0]
    step = x_target - x_start
    band = SETTLING_BAND * abs(step)
    diverged = cnt[8] >= 0
    for k in range(n):
        if not math.isfinite(xs[k]):
            diverged = True
    last_out = -1
    mx = -math.inf
    over = 0.0
    sgn = 1.0 if step > 0 else -1.0
    for k in range(n):
        x = xs[k]
        if not math.isfinite(x):
            last_out = k
            continue
        if abs(x - x_target) > band:
            last_out = k
        if x > mx:
            mx = x
        b = (x - x_target) * sgn
        if b > over:
            over = b
    t_end = (n - 1) * dt
    if diverged:
        t95 = math.nan
    elif last_out < 0:
        t95 = 0.0
    else:
        t_in = min(last_out + 1, n - 1) * dt
        if last_out == n - 1 or t_in > t_end - 0.05 * t_end:
            t95 = math.nan
        else:
            t95 = t_in
    lo = math.inf
    hi = -math.inf
    tail_ok = True
    for k in range(int(0.9 * n), n):
        x = xs[k]
        if not math.isfinite(x):
            tail_ok = False
            break
        if x < lo:
            lo = x
        if x > hi:
            hi = x
    if tail_ok and hi - lo >= band:
        tail_ok = False
    saturated = False
    for k in range(n):
        if ki * zs[k] >= 1.0:
            saturated = True
            break
    out[0] = xs[n - 1]
    out[1] = mx
    out[2] = over / abs(step) * 100.0
    out[3] = t95
    out[4] = x_target - xs[n - 1]
    out[5] = 1.0 if (math.isfinite(t95) and tail_ok and not diverged) else 0.0
    out[6] = 1.0 if saturated else 0.0
    out[7] = 1.0 if (cnt[1] > 0 or cnt[2] > 0) else 0.0
    out[8] = cnt[0]
    out[9] = 1.0 if diverged else 0.0
    out[10] = cnt[6]
    out[11] = cnt[7]


@njit(parallel=True, cache=True, error_model="numpy")
def _batch_phen(P, C, XD, X0, NSUB, dt, n, out):
    for i in prange(P.shape[0]):
        ra = np.full(n, XD[i])
        xs = np.empty(n + 1)
        vs = np.empty(n + 1)
        zs = np.empty(n + 1)
        ws = np.empty(n + 1)
        us = np.empty(n + 1)
        modes = np.empty(n + 1, dtype=np.int8)
        cnt = np.zeros(9, dtype=np.int64)
        _kernels.simulate_hybrid(P[i], C[i], ra, ra, dt, NSUB[i], X0[i], 0.0, 0.0, xs, vs, zs, ws, us, modes, cnt)
        _metrics(xs, zs, C[i, 0], XD[i], X0[i], dt, cnt, out[i])


@njit(parallel=True, cache=True, error_model="numpy")
def _batch_twin(Q, C, XD, X0, NSUB, dt, n, out):
    for i in prange(Q.shape[0]):
        ra = np.full(n, XD[i])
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
        _metrics(xs, zs, C[i, 0], XD[i], X0[i], dt, cnt, out[i])


@dataclass(frozen=True)
class BatchResult:
    """Metrics of N runs: ``table[name]`` is an array of length N (see :data:`METRICS`)."""

    table: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.table.values())))


def simulate_batch(plants, controllers, x_d, *, t_end: float, dt: float = 1e-3, x0=0.0) -> BatchResult:
    """Simulate N step responses in parallel and return their metrics.

    Parameters
    ----------
    plants : sequence of MusclePlant, or of TwinPlant
        One model structure for the whole batch.
    controllers : sequence of IntegralController
        Same length (a PressureController is normalised for a TwinPlant).
        The lag on the reference is not supported here (use :func:`simulate`).
    x_d : float or sequence of float
        Step targets, m.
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
    XD = np.broadcast_to(np.asarray(x_d, dtype=float), (N,)).copy()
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
        per = _steps_per_period(c, dt, name=f"controllers[{i}]")
        if not 0.0 < XD[i] < p.x_max:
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
        _batch_twin(P, C, XD, X0, NSUB, dt, n, out)
    else:
        _batch_phen(P, C, XD, X0, NSUB, dt, n, out)
    storms = out[:, METRICS.index("event_storms")]
    if np.any(storms > 0):
        warnings.warn(
            f"event guard tripped in {int(np.count_nonzero(storms))} of {N} run(s): more than "
            f"{_kernels._MAX_EVENTS_PER_INTERVAL} stick/slip events inside one output step (see `event_storms`)",
            SimulationWarning, stacklevel=2,
        )
    return BatchResult({name: out[:, j].copy() for j, name in enumerate(METRICS)})
