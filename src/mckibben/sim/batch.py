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

from ..control.reference import as_reference
from ..errors import ParameterError, SimulationWarning
from ._batch_metrics import segment_cuts
from ._specialise import specialise
from .counters import MAX_EVENTS_PER_INTERVAL
from .engine import _grid, _sample_reference, prepare, start_states, steps_per_period
from . import _batch_metrics
from .kernels import driver_for, plant_kernels

__all__ = ["METRICS", "BatchResult", "simulate_batch"]

METRICS = _batch_metrics.METRICS.names
"""Columns of a batch result (t95_s is NaN where a step of the run has no t95; see :func:`simulate_batch`).

``event_storms`` counts the output steps where the event guard tripped
(more than 200 stick/slip events inside one step; the rest of that step is
skipped), as in ``SimulationResult.counters``.
"""

_NM = len(METRICS)


@dataclass(frozen=True)
class BatchResult:
    """Metrics of N runs: ``table[name]`` is an array of length N (see :data:`METRICS`)."""

    table: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(next(iter(self.table.values())))


def _reference_arrays(x_d, reference, t: np.ndarray, N: int, x_max: float, x_min: float = 0.0):
    """Per-run targets ``XD`` (m), or one shared reference at the left/right ends of the intervals (m)."""
    if (x_d is None) == (reference is None):
        raise ParameterError("give exactly one of `x_d` and `reference`; got "
                             + ("both" if reference is not None else "neither"))
    empty = np.empty((0, t.size - 1))
    if reference is None:
        return np.broadcast_to(np.asarray(x_d, dtype=float), (N,)).copy(), empty, empty
    ra, rb = _sample_reference(as_reference(reference), t, x_max, x_min)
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
    plants : sequence of Plant
        Any plants (runs are grouped by their compiled kernels, and each
        group runs in one parallel loop).
    controllers : sequence of Controller
        Same length; any controller of :mod:`mckibben.control` (a
        PressureController is normalised for a TwinPlant). The lag on the
        reference of a continuous controller is not supported here (use
        :func:`simulate`).
    x_d : float or sequence of float, optional
        Step targets from t = 0, m (one step per run from ``x0``).
    reference : reference object, optional
        Instead of ``x_d``: one reference for every run (e.g. a
        ``StepSequence`` of up and down steps), m.
    t_end, dt : float
        Horizon and output step, s.
    x0 : float or sequence of float
        Start positions, m (rad on a joint, which starts at rest at the equilibrium of ``x0``).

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
    plants = list(plants)
    controllers = list(controllers)
    N = len(plants)
    if N == 0 or len(controllers) != N:
        raise ParameterError(f"`plants` and `controllers` must be non-empty and of equal length; got {N} and {len(controllers)}")
    pairs = [prepare(p, c, dt) for p, c in zip(plants, controllers)]
    t, n = _grid(t_end, dt)
    XD, RA, RB = _reference_arrays(x_d, reference, t, N, min(p.x_max for p, _ in pairs),
                                   max(p.x_min for p, _ in pairs))
    X0 = np.broadcast_to(np.asarray(x0, dtype=float), (N,)).copy()
    groups: dict[tuple, list[int]] = {}
    for i, (p, c) in enumerate(pairs):
        _check_run(i, p, c, XD, X0, reference, dt, t_end)
        continuous = c.period is None
        key = (plant_kernels(p).__name__, continuous, c.LAW, p.pack().size, c.pack().size, c.STATE.size)
        groups.setdefault(key, []).append(i)
    out = np.full((N, _NM), np.nan)
    cuts = _cuts(RA, RB, n)
    for (_, continuous, *_), idx in groups.items():
        sel = [pairs[i] for i in idx]
        rows = _run_group(sel, idx, XD, RA, RB, cuts, X0, t_end, dt, n, continuous)
        out[idx] = rows
    storms = out[:, METRICS.index("event_storms")]
    if np.any(storms > 0):
        warnings.warn(
            f"event guard tripped in {int(np.count_nonzero(storms))} of {N} run(s): more than "
            f"{MAX_EVENTS_PER_INTERVAL} stick/slip events inside one output step (see `event_storms`)",
            SimulationWarning, stacklevel=2,
        )
    return BatchResult({name: out[:, j].copy() for j, name in enumerate(METRICS)})


def _check_run(i, p, c, XD, X0, reference, dt, t_end) -> None:
    if c.period is None and getattr(c, "lag_on", "control") == "reference" and getattr(c, "lag", 0.0) > 0:
        raise ParameterError("`lag_on='reference'` with a continuous controller is not supported by the batch engine")
    steps_per_period(c, dt, t_end, name=f"controllers[{i}]")
    unit = p.POSITION_UNIT
    if reference is None and not p.x_min < XD[i] < p.x_max:
        raise ParameterError(f"`x_d[{i}]` must lie in ({p.x_min:g}, {p.x_max:g}) {unit}; got {XD[i]:g}")
    if not p.x_min <= X0[i] <= p.x_max:
        raise ParameterError(f"`x0[{i}]` must lie in [{p.x_min:g}, {p.x_max:g}] {unit}; got {X0[i]:g}")


def _cuts(RA, RB, n: int) -> np.ndarray:
    """The segments of every run's reference at the n + 1 samples, cut once: the shared reference's, or a
    constant target's (one step from t = 0; the targets differ per run, not where they change)."""
    if RA.shape[0] == 0:
        return segment_cuts(np.zeros(n + 1))
    xref = np.empty(n + 1)
    xref[:n] = RA[0]
    xref[n] = RB[0, n - 1]
    return segment_cuts(xref)


def _run_group(pairs, idx, XD, RA, RB, cuts, X0, t_end, dt, n, continuous) -> np.ndarray:
    """One parallel loop over runs that share their compiled kernels."""
    from . import _continuous

    m = len(pairs)
    out = np.full((m, _NM), np.nan)
    xd = XD[idx]
    x0 = X0[idx]
    p0, c0 = pairs[0]
    if continuous:
        kern = plant_kernels(p0)
        loops = specialise("mckibben.sim._batch_loops", _bindings(p0, c0, kern))
        P = np.stack([p.pack() for p, _ in pairs])
        C = np.stack([_continuous.controller_array(kern, c, c.lag, 1) for _, c in pairs])
        extra = [1.0 / c.lag if c.lag > 0.0 else 0.0 for _, c in pairs]
        NSUB = np.array([p.substeps(dt, e) for (p, _), e in zip(pairs, extra)], dtype=np.int64)
        loops.run_hybrid(P, C, xd, RA, RB, cuts, x0, NSUB, dt, n, out)
        return out
    loops = specialise("mckibben.sim._batch_loops", _bindings(p0, c0, plant_kernels(p0)))
    PP = np.stack([p.pack() for p, _ in pairs])
    starts = [start_states(p, c, x) for (p, c), x in zip(pairs, x0)]
    PS0 = np.stack([ps for ps, _, _ in starts])
    CP = np.stack([c.pack() for _, c in pairs])
    CS0 = np.stack([cs for _, cs, _ in starts])
    PER = np.array([steps_per_period(c, dt, t_end) for _, c in pairs], dtype=np.int64)
    PERIOD = np.array([float(c.period) for _, c in pairs])
    HSUB = np.array([dt / p.substeps(dt) for p, _ in pairs])
    sat = c0.SATURATION
    sat_col = c0.STATE.index(sat[0]) if sat else -1
    SAT_GAIN = np.array([getattr(c, sat[1]) if sat else 0.0 for _, c in pairs])
    x_col = p0.layouts()[1].index("x")
    loops.run_driver(PP, PS0, CP, CS0, xd, RA, RB, cuts, dt, n, PER, PERIOD, HSUB, x_col, sat_col, SAT_GAIN,
                     c0.output_range[1], out)
    return out


def _bindings(plant, controller, kern) -> dict[str, str]:
    """The batch loops' pieces: the plant's continuous kernel (if any) and the pair's driver."""
    drv = driver_for(plant, controller).__name__
    b = {"drive": f"{drv}:drive"}
    if hasattr(kern, "simulate_hybrid"):
        b["hybrid"] = f"{kern.__name__}:simulate_hybrid"
        b["K_I"] = f"{kern.__name__}:K_I"
    else:
        # A plant without a continuous kernel: bind the muscle's, never called (the loop is not compiled).
        b["hybrid"] = "mckibben.sim._kernels:simulate_hybrid"
        b["K_I"] = "mckibben.sim._kernels:K_I"
    return b
