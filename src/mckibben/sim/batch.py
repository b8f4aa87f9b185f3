"""Batch simulation: many parameter sets of one model structure, in parallel: metrics, and traces on request.

Each run is a step response from rest at ``x0`` to ``x_d`` (the paper's
experiment), or follows one reference shared by the batch (up and down
steps), simulated by the same compiled kernels as :func:`simulate`,
in a ``numba.prange`` loop over runs (one thread per core), with a sensor
chain and an external force per run if given. What comes back is one row of
metrics per run, computed by a compiled twin of
:func:`~mckibben.analysis.metrics.segment_metrics` with the same rules (a
test holds the two equal), and the trajectories named in ``traces``.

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
from .engine import _external_force, _grid, _sample_reference, check_sensor_sampled, prepare, start_states, steps_per_period
from . import _batch_metrics
from .kernels import driver_for, plant_kernels
from .sensing import SENSOR, Sensor, pack_sensor

__all__ = ["METRICS", "BatchResult", "simulate_batch"]

METRICS = _batch_metrics.METRICS.names
"""Columns of a batch result (t95_s is NaN where a step of the run has no t95; see :func:`simulate_batch`).

``event_storms`` counts the output steps where the event guard tripped
(more than 200 stick/slip events inside one step; the rest of that step is
skipped), as in ``SimulationResult.counters``.
"""

_NM = len(METRICS)
_TRACE_U = -1
"""Trace column code of the applied command (``_batch_loops.TRACE_U``); other codes: a plant state slot."""
_MAX_TRACE_BYTES = 4 * 2**30
"""The largest block of traces a batch allocates, bytes (4 GiB)."""


@dataclass(frozen=True)
class BatchResult:
    """Metrics of N runs: ``table[name]`` is an array of length N (see :data:`METRICS`).

    Attributes
    ----------
    table : dict of str to ndarray, shape (N,)
        The metrics (:data:`METRICS`).
    traces : dict of str to ndarray, shape (N, n+1), or None
        The trajectories asked for by ``traces`` (``"u"``: the command
        applied to the plant; a plant state by its layout name, e.g. ``"x"``
        in m or rad, ``"p"`` in Pa), NaN after a run diverged; None if none.
    t : ndarray, shape (n+1,)
        The sample times, s.
    """

    table: dict[str, np.ndarray]
    traces: dict[str, np.ndarray] | None = None
    t: np.ndarray | None = None

    def __len__(self) -> int:
        return len(next(iter(self.table.values())))


def _reference_arrays(x_d, reference, t: np.ndarray, N: int, x_max: float, x_min: float = 0.0, unit: str = "m"):
    """Per-run targets ``XD`` (m; rad on a joint), or one shared reference at the left/right ends of the
    intervals (in the plants' position ``unit``, which its refusal names)."""
    if (x_d is None) == (reference is None):
        raise ParameterError("give exactly one of `x_d` and `reference`; got "
                             + ("both" if reference is not None else "neither"))
    empty = np.empty((0, t.size - 1))
    if reference is None:
        return np.broadcast_to(np.asarray(x_d, dtype=float), (N,)).copy(), empty, empty
    ra, rb = _sample_reference(as_reference(reference), t, x_max, x_min, unit)
    return np.full(N, np.nan), ra[None, :].copy(), rb[None, :].copy()


def simulate_batch(plants, controllers, x_d=None, *, reference=None, t_end: float, dt: float = 1e-3,
                   x0=0.0, sensor=None, external_force=None, traces=()) -> BatchResult:
    """Simulate N closed-loop runs in parallel and return their metrics (and traces on request).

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
    sensor : Sensor or sequence of Sensor, optional
        The sensor chain (:class:`~mckibben.sim.Sensor`: noise, resolution,
        dead time) of every run, or one per run (None entries: ideal), as in
        :func:`simulate`; refused (unless idle) for a continuous controller.
    external_force : callable t -> N, array of shape (n,) or (N, n), optional
        The force on the load over each of the n output steps (N; a torque
        in N m on a joint), as in :func:`simulate`: a callable of the array
        of the steps' left ends (s), one row shared by the runs, or one row
        per run. A run whose plant takes no force (``EXTERNAL_FORCE``
        False) or whose controller is continuous must get zeros.
    traces : sequence of str
        Trajectories to keep, shape (N, n+1) each (``BatchResult.traces``):
        ``"u"`` (the command applied to the plant) and the names of the
        plants' state layout (``plant.layouts()[1].names``: ``"x"``, ``"v"``,
        ``"p"`` on a twin, ``"p1"``, ``"p2"`` on a joint); a continuous
        controller's runs keep ``"x"`` and ``"u"`` only. At most 4 GiB.

    Returns
    -------
    BatchResult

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
                                   max(p.x_min for p, _ in pairs), plants[0].POSITION_UNIT)
    X0 = np.broadcast_to(np.asarray(x0, dtype=float), (N,)).copy()
    extras = _Extras.build(sensor, external_force, traces, t, N, dt)
    groups: dict[tuple, list[int]] = {}
    for i, (p, c) in enumerate(pairs):
        _check_run(i, p, c, XD, X0, reference, dt, t_end)
        extras.check_run(i, p, c)
        continuous = c.period is None
        key = (plant_kernels(p).__name__, continuous, c.LAW, p.pack().size, c.pack().size, c.STATE.size)
        groups.setdefault(key, []).append(i)
    out = np.full((N, _NM), np.nan)
    cuts = _cuts(RA, RB, n)
    for (_, continuous, *_), idx in groups.items():
        sel = [pairs[i] for i in idx]
        rows = _run_group(sel, idx, XD, RA, RB, cuts, X0, t_end, dt, n, continuous, extras)
        out[idx] = rows
    storms = out[:, METRICS.index("event_storms")]
    if np.any(storms > 0):
        warnings.warn(
            f"event guard tripped in {int(np.count_nonzero(storms))} of {N} run(s): more than "
            f"{MAX_EVENTS_PER_INTERVAL} stick/slip events inside one output step (see `event_storms`)",
            SimulationWarning, stacklevel=2,
        )
    table = {name: out[:, j].copy() for j, name in enumerate(METRICS)}
    return BatchResult(table, extras.result(), t)


class _Extras:
    """A batch's per-run sensor rows, external force rows and trace block, checked run by run."""

    def __init__(self, sensors, sense, fe, names, tr):
        self.sensors = sensors  # (name for messages, Sensor or None) per run
        self.sense = sense      # (N, SENSOR.size)
        self.fe = fe            # (1, n) shared or (N, n) per run, N
        self.names = names      # trace names
        self.tr = tr            # (len(names), N, n+1), or a (1, 1, 1) dummy

    @classmethod
    def build(cls, sensor, external_force, traces, t, N: int, dt: float) -> "_Extras":
        sensors = _sensor_list(sensor, N)
        sense = np.stack([pack_sensor(s, dt, name) for name, s in sensors]) if N else np.zeros((0, SENSOR.size))
        fe = _force_rows(external_force, t, N)
        names = _trace_names(traces, N, t.size)
        tr = np.full((len(names), N, t.size), np.nan) if names else np.full((1, 1, 1), np.nan)
        return cls(sensors, sense, fe, names, tr)

    def check_run(self, i: int, p, c) -> None:
        """Refuse what run ``i`` (plant ``p``, controller ``c``) cannot take: a force, a sensor, a trace."""
        continuous = c.period is None
        name, s = self.sensors[i]
        if continuous:
            check_sensor_sampled(s, c, name=name)
        row = self.fe[0] if self.fe.shape[0] == 1 else self.fe[i]
        if (continuous or not p.EXTERNAL_FORCE) and np.any(row != 0.0):
            why = f"a continuous {c.name!r} controller" if continuous else f"a {type(p).__name__} (takes no force)"
            raise ParameterError(f"`external_force` must be zero for run {i}: it has {why}")
        allowed = ("x", "u") if continuous else ("u",) + tuple(p.layouts()[1].names)
        for nm in self.names:
            if nm not in allowed:
                raise ParameterError(
                    f"`traces` name {nm!r} is not available in run {i} ({type(p).__name__}, "
                    f"{'continuous' if continuous else 'sampled'} {c.name!r} controller); allowed: {', '.join(allowed)}"
                )

    def cols(self, plant, continuous: bool) -> np.ndarray:
        """The trace column codes of a group of runs of ``plant``'s kind."""
        layout = plant.layouts()[1]
        return np.array([_TRACE_U if nm == "u" else (0 if continuous else layout.index(nm)) for nm in self.names],
                        dtype=np.int64)

    def result(self) -> dict[str, np.ndarray] | None:
        return {nm: self.tr[j] for j, nm in enumerate(self.names)} if self.names else None


def _sensor_list(sensor, N: int) -> list[tuple[str, Sensor | None]]:
    """(name in messages, sensor) for each run: one sensor for all, or a sequence of N."""
    if sensor is None or isinstance(sensor, Sensor):
        return [("sensor", sensor)] * N
    if isinstance(sensor, (str, bytes)) or not hasattr(sensor, "__len__"):
        raise ParameterError(f"`sensor` must be a Sensor, None or a sequence of {N}; got {type(sensor).__name__}")
    sensors = list(sensor)
    if len(sensors) != N:
        raise ParameterError(f"`sensor` must hold one Sensor per run ({N}); got {len(sensors)}")
    return [(f"sensor[{i}]", s) for i, s in enumerate(sensors)]


def _force_rows(external_force, t: np.ndarray, N: int) -> np.ndarray:
    """The external force over each output step (N): shape (1, n) shared, or (N, n) per run."""
    n = t.size - 1
    if external_force is None:
        return np.zeros((1, n))
    if callable(external_force):
        return _external_force(external_force, t[:-1])[None, :]
    try:
        fe = np.array(external_force, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`external_force` must be a callable t -> N or an array; got {type(external_force).__name__}") from None
    if fe.shape == (n,):
        fe = fe[None, :]
    if fe.shape not in ((1, n), (N, n)):
        raise ParameterError(
            f"`external_force` must have shape (n,) = ({n},) or (N, n) = ({N}, {n}) (n output steps); got {fe.shape}"
        )
    if not np.all(np.isfinite(fe)):
        raise ParameterError("`external_force` must be finite; it holds NaN or infinite values")
    return fe


def _trace_names(traces, N: int, samples: int) -> tuple[str, ...]:
    """The trace names, checked for type, repetition and the memory they take."""
    if isinstance(traces, str) or not all(isinstance(nm, str) for nm in traces):
        raise ParameterError(f"`traces` must be a sequence of names (str), e.g. ('x', 'u'); got {traces!r}")
    names = tuple(traces)
    if len(set(names)) != len(names):
        raise ParameterError(f"`traces` must not repeat a name; got {names}")
    size = N * samples * len(names) * 8
    if size > _MAX_TRACE_BYTES:
        raise ParameterError(
            f"`traces` would take {size / 2**30:.3g} GiB (N = {N} runs x {samples} samples x {len(names)} "
            f"names x 8 bytes); at most 4 GiB: fewer runs, names or samples"
        )
    return names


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


def _run_group(pairs, idx, XD, RA, RB, cuts, X0, t_end, dt, n, continuous, extras) -> np.ndarray:
    """One parallel loop over runs that share their compiled kernels."""
    m = len(pairs)
    out = np.full((m, _NM), np.nan)
    rows = np.asarray(idx, dtype=np.int64)
    p0, c0 = pairs[0]
    cols = extras.cols(p0, continuous)
    loops = specialise("mckibben.sim._batch_loops", _bindings(p0, c0, plant_kernels(p0)))
    if continuous:
        _run_hybrid_group(loops, pairs, XD[idx], RA, RB, cuts, X0[idx], dt, n, rows, extras.tr, cols, out)
        return out
    starts = [start_states(p, c, x) for (p, c), x in zip(pairs, X0[idx])]
    PP = np.stack([p.pack() for p, _ in pairs])
    PS0 = np.stack([ps for ps, _, _ in starts])
    CP = np.stack([c.pack() for _, c in pairs])
    CS0 = np.stack([cs for _, cs, _ in starts])
    U0 = np.array([u0 for _, _, u0 in starts])
    PER = np.array([steps_per_period(c, dt, t_end) for _, c in pairs], dtype=np.int64)
    PERIOD = np.array([float(c.period) for _, c in pairs])
    HSUB = np.array([dt / p.substeps(dt) for p, _ in pairs])
    sat = c0.SATURATION
    sat_col = c0.STATE.index(sat[0]) if sat else -1
    SAT_GAIN = np.array([getattr(c, sat[1]) if sat else 0.0 for _, c in pairs])
    x_col = p0.layouts()[1].index("x")
    loops.run_driver(PP, PS0, CP, CS0, U0, XD[idx], RA, RB, cuts, dt, n, PER, PERIOD, HSUB, extras.sense[idx],
                     extras.fe, rows, extras.tr, cols, x_col, sat_col, SAT_GAIN, c0.output_range[1], out)
    return out


def _run_hybrid_group(loops, pairs, xd, RA, RB, cuts, x0, dt, n, rows, tr, cols, out) -> None:
    """The continuous integral law of a group on its plants' exact kernel."""
    from . import _continuous

    kern = plant_kernels(pairs[0][0])
    P = np.stack([p.pack() for p, _ in pairs])
    C = np.stack([_continuous.controller_array(kern, c, c.lag, 1) for _, c in pairs])
    extra = [1.0 / c.lag if c.lag > 0.0 else 0.0 for _, c in pairs]
    NSUB = np.array([p.substeps(dt, e) for (p, _), e in zip(pairs, extra)], dtype=np.int64)
    loops.run_hybrid(P, C, xd, RA, RB, cuts, x0, NSUB, dt, n, rows, tr, cols, out)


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
