"""Simulation-based least squares of a model's parameters on recorded runs.

Each candidate parameter set is driven open loop by every log's recorded
pressure commands from the log's first state (:mod:`mckibben.sim.replay`,
all logs and all parameter sets of a Jacobian in one compiled batch call),
and its outputs (position or angle, and the pressures where the log has
them) are compared with the log's, each signal weighted by the noise level
estimated in the data (:func:`~mckibben.analysis.calibration.logs.noise_level`).
The search runs in scaled coordinates (the log of a positive parameter that
spans decades, else the value over its search span) with bounded trust-region
least squares from several starts; the Jacobian is by forward differences.

A candidate whose plant cannot be built (its model file refuses it: a stroke that no longer holds a stop, a
mounting beyond a stop) costs what a diverged replay costs (:data:`PENALTY` on every sample), and a
forward-difference step onto one is taken backward; the start must build, so the fit never ends on one.

Intervals: the residuals of a model on real data are not white (the model's
own error is smooth in time), so the covariance ``s^2 (J^T J)^-1`` is
inflated by ``n / n_eff``, the AR(1) effective sample size ``n_eff`` summed
over the residuals' signals (:func:`effective_samples`: each log's output and
each of its pressures, with its own lag-one autocorrelation), with Student's t
on the effective degrees of freedom. A free parameter without effect (a zero
Jacobian column) is left out of the inverse and not determined; a still
singular ``J^T J`` takes its pseudo-inverse, with a note. A parameter whose 95 %
interval is wider than :data:`PINNED_LOG_FACTOR` (log scale) or its absolute
tolerance (:attr:`~mckibben.analysis.calibration.parameters.Parameter.pin_tol`,
linear), that sits on a bound, or whose correlation with another exceeds
:data:`PINNED_CORRELATION`, is named in a warning: the data do not pin it.

References
----------
Tondu 2014, Eq. (1)-(6) (the model fitted); scipy.optimize.least_squares (trust region reflective);
Ljung, System Identification (1999), Section 7 (output-error fits) and 9 (intervals).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..._validate import validate_positive
from ...errors import DataError, MckibbenError, ParameterError
from ...models.mckibben import BAR
from .logs import CalibrationLog, noise_level
from .parameters import CALIBRATION_TABLE, DEFAULT_FREE, PARAMETERS, ModelSpec, check_free, set_key

__all__ = ["Calibration", "calibrate", "simulate_logs", "initial_state_of", "commands_of", "PINNED_LOG_FACTOR",
           "PINNED_LINEAR_SHARE", "PINNED_CORRELATION", "LOG_STEP", "LINEAR_STEP", "to_z", "from_z", "fd_steps",
           "start_points", "start_notes", "pinning", "initial_output_of", "effective_samples", "PENALTY",
           "check_search", "check_spec", "MAX_STARTS", "MAX_EVALUATIONS"]

MAX_STARTS = 100
"""Most starts of a search (each is a least-squares run; more than a few rarely find another minimum)."""
MAX_EVALUATIONS = 10_000
"""Most evaluations (residuals or Jacobians, each one batch call over every log) of one start."""
PINNED_LOG_FACTOR = 1.5
"""A log-scale parameter whose 95 % interval reaches beyond this factor either way is not pinned."""
PINNED_LINEAR_SHARE = 0.25
"""A linear parameter without a ``pin_tol`` whose 95 % half-width exceeds this share of max(|value|, 2 % of its search
span) is not pinned."""
PINNED_CORRELATION = 0.95
"""Parameters correlated beyond this are pinned as a combination, not each."""
LOG_STEP = 1e-2
"""Forward-difference step in the log of a log-scale parameter (1 %)."""
LINEAR_STEP = 2e-3
"""Forward-difference step of a linear parameter, as a share of its search span."""
SCREEN_SHARE = 4
"""With several starts, each runs ``max_evaluations // SCREEN_SHARE`` evaluations (at least 3) and only the best
goes on to ``max_evaluations`` in all: most of a search's gain comes in its first few steps."""
INITIAL_SAMPLES = 10
"""The replay's start is the mean of at most this many first samples (while the commands hold)."""
NOISE_FLOOR = {"m": 1e-6, "rad": 1e-5, "Pa": 10.0}
"""The smallest noise level a signal is weighted with (an exact or quantised signal estimates ~0)."""
PENALTY = 1e6
"""The weighted residual of every sample of a diverged replay, or of a candidate whose plant cannot be built: large
and finite, so that the search moves away from it."""


def _check_logs(logs, kind: str) -> tuple[CalibrationLog, ...]:
    if isinstance(logs, CalibrationLog):
        logs = (logs,)
    if isinstance(logs, (str, bytes)) or not hasattr(logs, "__iter__"):
        raise DataError(f"`logs` must be a sequence of CalibrationLog objects; got {type(logs).__name__}")
    logs = tuple(logs)
    if not logs:
        raise DataError("`logs` must hold at least one log")
    for lg in logs:
        if not isinstance(lg, CalibrationLog):
            raise DataError(f"`logs` must hold CalibrationLog objects; got {type(lg).__name__}")
        if lg.kind != kind:
            raise DataError(f"{lg.name}: a {lg.kind} log cannot calibrate a {kind} model")
    return logs


def initial_state_of(plant, log: CalibrationLog, gain: float, offset: float):
    """``(x0, pressures0)`` of a replay of ``log``: the measured output (minus ``offset``, m or rad) and the
    measured pressures (else the commands times ``gain``, Pa), each the mean over the log's first samples while
    its commands hold their first value (at most :data:`INITIAL_SAMPLES`): a single noisy sample would start
    every replay off the log's state."""
    k = _initial_samples(log)
    p0 = log.pressures[:k].mean(axis=0) if log.pressures is not None else gain * log.commands[0]
    return initial_output_of(log) - offset, np.asarray(p0, dtype=float)


def _initial_samples(log: CalibrationLog) -> int:
    """How many first samples hold the first commands (at least 1, at most :data:`INITIAL_SAMPLES`)."""
    same = np.all(log.commands[:INITIAL_SAMPLES] == log.commands[0], axis=1)
    k = int(np.argmin(same)) if not np.all(same) else same.size
    return max(k, 1)


def initial_output_of(log: CalibrationLog) -> float:
    """The measured output a replay of ``log`` starts from (m or rad): the mean over its first samples while the
    commands hold (:func:`initial_state_of`); the linear baseline starts there too
    (:func:`~mckibben.analysis.calibration.validate.validate`)."""
    return float(np.mean(log.output[:_initial_samples(log)]))


def commands_of(plant, pressures: np.ndarray) -> np.ndarray:
    """The plant's own commands for pressure commands ``pressures`` (n, m), Pa: the two pressures themselves on a
    two-pressure plant (the joint), else ``u = P / p_max`` (the twin's converter at full scale ``p_max``)."""
    if plant.PRESSURE_COMMANDS == 2:
        return np.ascontiguousarray(pressures, dtype=float)
    p_max = plant.pneumatics.converter.p_max_bar * BAR
    return np.ascontiguousarray(pressures[:, :1] / p_max, dtype=float)


def _run_of(spec: ModelSpec, log: CalibrationLog, plant, gain: float, offset: float):
    from ...sim.replay import ReplayRun

    x0, p0 = initial_state_of(plant, log, gain, offset)
    return ReplayRun(plant=plant, t=log.t, commands=commands_of(plant, gain * log.commands), x0=x0, pressures0=p0)


def _pressure_names(kind: str) -> tuple[str, ...]:
    return ("p",) if kind == "muscle" else ("p1", "p2")


def simulate_logs(specs, logs, *, pressures: bool = True) -> list[list[dict]]:
    """Replay every log on every model, in one batch call.

    Parameters
    ----------
    specs : ModelSpec or sequence of ModelSpec
        The models (same kind as the logs).
    logs : sequence of CalibrationLog
    pressures : bool
        Also return the simulated pressures.

    Returns
    -------
    list (per spec) of list (per log) of dict
        ``output`` (m or rad, the offset added: comparable with the log's), ``pressures`` (n, m) Pa or None,
        ``ok`` (False: the state went non-finite, NaN from there).

    References
    ----------
    Tondu 2014, Eq. (1)-(6).
    """
    specs = [specs] if isinstance(specs, ModelSpec) else _check_specs(specs)
    logs = _check_logs(logs, specs[0].kind)
    models = [(spec.plant(), spec.command_gain, spec.offset) for spec in specs]
    return _replay(models, logs, specs[0].kind, pressures)


def check_spec(spec) -> ModelSpec:
    """``spec`` if it is a ModelSpec, else ParameterError saying how to make one."""
    if not isinstance(spec, ModelSpec):
        raise ParameterError("`spec` must be a ModelSpec (ModelSpec.from_preset(name, kind) or "
                             f"ModelSpec.from_file(path)); got {type(spec).__name__} {spec!r:.60}")
    return spec


def _check_specs(specs) -> list[ModelSpec]:
    """``specs`` as a non-empty list of ModelSpec of one kind, else ParameterError."""
    specs = list(specs) if hasattr(specs, "__iter__") and not isinstance(specs, (str, bytes)) else [specs]
    if not specs or not all(isinstance(s, ModelSpec) for s in specs):
        raise ParameterError("`specs` must be a ModelSpec or a non-empty sequence of them (ModelSpec.from_preset, "
                             f"from_file); got {[type(s).__name__ for s in specs]}")
    if len({s.kind for s in specs}) > 1:
        raise ParameterError(f"`specs` must all be of one kind; got {sorted({s.kind for s in specs})}")
    return specs


def _replay(models, logs, kind: str, pressures: bool) -> list[list[dict]]:
    """:func:`simulate_logs` of built models ``(plant, command gain, offset)``, in one batch call."""
    from ...sim.replay import replay_batch

    runs, extra = [], []
    for plant, gain, offset in models:
        for lg in logs:
            runs.append(_run_of(None, lg, plant, gain, offset))
            extra.append(offset)
    names = ("x", *_pressure_names(kind)) if pressures else ("x",)
    res = replay_batch(runs, outputs=names)
    out, k = [], 0
    for _model in models:
        row = []
        for _lg in logs:
            pr = np.column_stack([res.outputs[n][k] for n in names[1:]]) if pressures else None
            row.append({"output": res.outputs["x"][k] + extra[k], "pressures": pr, "ok": bool(res.ok[k])})
            k += 1
        out.append(row)
    return out


@dataclass(frozen=True)
class _Problem:
    """The fit's fixed data: the model, the logs, the free parameters and each signal's weight."""

    spec: ModelSpec
    logs: tuple
    free: tuple
    sigma_out: tuple
    sigma_p: tuple
    use_pressures: bool

    @property
    def params(self):
        return [self.spec.parameter(n) for n in self.free]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([_to_z(p, p.lo) for p in self.params])
        hi = np.array([_to_z(p, p.hi) for p in self.params])
        return lo, hi

    def spec_at(self, z) -> ModelSpec:
        return self.spec.with_values({p.name: _from_z(p, zi) for p, zi in zip(self.params, z)})


def to_z(p, v: float) -> float:
    """The search's scaled coordinate of value ``v`` (in ``p.unit``) of parameter ``p``: ``log v`` on a log
    scale, else ``v`` over the search span ``p.hi - p.lo``."""
    return math.log(v) if p.log else v / (p.hi - p.lo)


def from_z(p, z: float) -> float:
    """The value (in ``p.unit``) of parameter ``p`` at scaled coordinate ``z`` (the inverse of :func:`to_z`)."""
    return math.exp(z) if p.log else z * (p.hi - p.lo)


_to_z, _from_z = to_z, from_z


def _sigmas(logs, use_pressures: bool, unit: str):
    """One noise level per signal, the median of the logs' estimates (a log's own estimate would weight a
    quiet log tens of times more than a noisy one of the same sensor); floored at :data:`NOISE_FLOOR`."""
    s_out = max(float(np.nanmedian([noise_level(lg.output) for lg in logs])), NOISE_FLOOR[unit])
    with_p = [lg for lg in logs if use_pressures and lg.pressures is not None]
    s_p = (np.maximum(np.nanmedian([[noise_level(c) for c in lg.pressures.T] for lg in with_p], axis=0),
                      NOISE_FLOOR["Pa"]) if with_p else None)
    return (tuple(s_out for _ in logs),
            tuple(s_p if (use_pressures and lg.pressures is not None) else None for lg in logs))


def _series(prob: _Problem) -> list[int]:
    """The lengths of the residual vector's contiguous series, in its order: per log, the output, then each
    measured pressure (one channel after the other)."""
    out = []
    for lg, sp in zip(prob.logs, prob.sigma_p):
        out.append(lg.t.size)
        if sp is not None:
            out.extend([lg.t.size] * lg.pressures.shape[1])
    return out


def _residual(prob: _Problem, sims: list[dict]) -> np.ndarray:
    """The weighted residuals: per log, the output's, then each pressure channel's (see :func:`_series`)."""
    parts = []
    for lg, sim, so, sp in zip(prob.logs, sims, prob.sigma_out, prob.sigma_p):
        parts.append((sim["output"] - lg.output) / so)
        if sp is not None:
            parts.append(((sim["pressures"] - lg.pressures) / sp).T.ravel())
    r = np.concatenate(parts)
    bad = ~np.isfinite(r)
    if np.any(bad):  # a diverged replay: a large, finite residual the search moves away from
        r[bad] = PENALTY
    return r


class _Counter:
    def __init__(self) -> None:
        self.simulations = 0
        self.calls = 0


def _built(spec: ModelSpec, logs=()):
    """``(plant, command gain, offset)`` of a candidate, or the one-line reason its file refuses it (or why it is
    too stiff to replay ``logs``: :data:`~mckibben.sim.replay.MAX_REPLAY_STEPS`)."""
    from ...sim.replay import MAX_REPLAY_STEPS, replay_steps

    try:
        plant = spec.plant()
    except MckibbenError as exc:
        return str(exc)
    if any(replay_steps(plant, lg.t) > MAX_REPLAY_STEPS for lg in logs):
        return "too stiff to replay"
    return plant, spec.command_gain, spec.offset


def _evaluate(prob: _Problem, zs, counter: _Counter, built: list | None = None) -> list[np.ndarray]:
    """Residual vectors of the parameter sets ``zs``, from one batch replay of every log on every set. A set whose
    plant cannot be built (the model file refuses it: a stroke that no longer holds a stop, a mounting beyond a
    stop) gets the diverged replay's residual, :data:`PENALTY` everywhere; ``built`` (a list) receives whether
    each could be."""
    models = [_built(prob.spec_at(z), prob.logs) for z in zs]
    ok = [not isinstance(m, str) for m in models]
    if built is not None:
        built[:] = ok
    good = [m for m in models if not isinstance(m, str)]
    sims = iter(_replay(good, prob.logs, prob.spec.kind, prob.use_pressures)) if good else iter(())
    counter.simulations += len(good) * len(prob.logs)
    counter.calls += 1 if good else 0
    size = sum(_series(prob))
    return [_residual(prob, next(sims)) if k else np.full(size, PENALTY) for k in ok]


def fd_steps(params, z: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Forward-difference steps in scaled coordinates (:data:`LOG_STEP`, :data:`LINEAR_STEP`) of ``params`` at
    ``z``, backward where a forward step would pass the upper bound ``hi``."""
    h = np.array([LOG_STEP if p.log else LINEAR_STEP for p in params])
    return np.where(z + h > hi, -h, h)


def _steps(prob: _Problem, z: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return fd_steps(prob.params, z, hi)


def _search(prob: _Problem, z0, counter: _Counter, max_evaluations: int, progress):
    from scipy.optimize import least_squares

    lo, hi = prob.bounds()
    cache = {}

    def fun(z):
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _evaluate(prob, [z], counter)[0]
        r = cache[key]
        if progress is not None:
            progress(counter.simulations, 0.5 * float(r @ r))
        return r

    def jac(z):
        h = _steps(prob, z, hi)
        r0, built = fun(z), []
        cols = _evaluate(prob, [z + np.eye(z.size)[i] * h[i] for i in range(z.size)], counter, built)
        back = [i for i, b in enumerate(built) if not b and z[i] - h[i] >= lo[i]]
        if back:  # a step to a candidate the file refuses: the other way
            h[back] = -h[back]
            for i, c in zip(back, _evaluate(prob, [z + np.eye(z.size)[i] * h[i] for i in back], counter)):
                cols[i] = c
        return np.column_stack([(c - r0) / hi_ for c, hi_ in zip(cols, h)])

    return least_squares(fun, np.clip(z0, lo, hi), jac=jac, bounds=(lo, hi), method="trf", x_scale=1.0,
                         max_nfev=max_evaluations)


def _starts(prob: _Problem, starts: int, seed: int) -> list[np.ndarray]:
    lo, hi = prob.bounds()
    return start_points(prob.params, list(prob.spec.values(prob.free).values()), lo, hi, starts, seed)


def start_notes(params, values) -> list[str]:
    """The notes of the starts :func:`start_points` moves: a log-scale parameter at 0 (or below) starts at its
    lower bound."""
    return [f"`{p.name}` is {v:g}{' ' + p.unit if p.unit else ''} in the file: a log-scale search cannot start "
            f"there; it starts at its lower bound {p.lo:g}" for p, v in zip(params, values) if p.log and not v > 0.0]


def start_points(params, values, lo: np.ndarray, hi: np.ndarray, starts: int, seed: int) -> list[np.ndarray]:
    """``starts`` points of the search in scaled coordinates: the model's own ``values`` (in each parameter's
    unit; a log-scale one at 0 or below taken at its lower bound ``p.lo``: :func:`start_notes`), then random
    points about them (a factor 2 either way on a log scale, else 10 % of the value or 2 % of the span), each
    clipped to the bounds ``lo, hi``."""
    z0 = np.clip([_to_z(p, v if v > 0.0 or not p.log else p.lo) for p, v in zip(params, values)], lo, hi)
    rng = np.random.default_rng(seed)
    out = [z0]
    for _ in range(starts - 1):
        spread = np.array([math.log(2.0) if p.log else max(0.1 * abs(_from_z(p, z)), 0.02 * (p.hi - p.lo))
                           / (p.hi - p.lo) for p, z in zip(params, z0)])
        out.append(np.clip(z0 + rng.uniform(-1.0, 1.0, z0.size) * spread, lo, hi))
    return out


def _autocorrelation(r: np.ndarray) -> float:
    """Lag-one autocorrelation of the residuals, clipped to [0, 0.999]."""
    if r.size < 3 or not np.any(r):
        return 0.0
    c = float(np.dot(r[1:], r[:-1]) / np.dot(r, r))
    return min(max(c, 0.0), 0.999)


def effective_samples(r: np.ndarray, series) -> float:
    """The AR(1) effective sample size of residuals ``r`` made of contiguous ``series`` (their lengths, in order):
    ``sum n_i (1 - rho_i) / (1 + rho_i)``, ``rho_i`` each series' own lag-one autocorrelation (a log's output
    and each of its pressures are separate signals: one series' end is not the next one's neighbour)."""
    n_eff, k0 = 0.0, 0
    for n in series:
        rho = _autocorrelation(r[k0:k0 + n])
        n_eff += n * (1.0 - rho) / (1.0 + rho)
        k0 += n
    return n_eff


def _covariance(jac: np.ndarray, s2: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(cov, determined, singular)``: ``s2 (J^T J)^-1`` over the columns of ``J`` that are not all zero (a free
    parameter without effect: inf variance, ``determined`` False), its pseudo-inverse where still singular."""
    k = jac.shape[1]
    determined = np.any(jac != 0.0, axis=0)
    cov = np.full((k, k), np.nan)
    cov[~determined, ~determined] = np.inf
    sub = jac[:, determined]
    singular = False
    if sub.shape[1]:
        a = sub.T @ sub
        try:
            inv = np.linalg.inv(a)
            singular = not np.all(np.isfinite(inv)) or np.linalg.cond(a) > 1e15
        except np.linalg.LinAlgError:
            singular = True
        if singular:
            inv = np.linalg.pinv(a)
        cov[np.ix_(determined, determined)] = inv * s2
    return cov, determined, singular


def _intervals(prob: _Problem, res, level: float = 0.95):
    """``(values, intervals, stderr_z, correlation, t_quantile, n_effective, notes)`` at the solution."""
    from scipy.special import stdtrit

    r, jac, n, k = res.fun, res.jac, res.fun.size, res.x.size
    n_eff = max(k + 1.0, effective_samples(r, _series(prob)))
    s2 = float(r @ r) / max(n - k, 1) * n / n_eff
    cov, determined, singular = _covariance(jac, s2)
    se = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    notes = [f"`{name}` has no effect on the residuals (a zero Jacobian column): the data do not determine it"
             for name, d in zip(prob.free, determined) if not d]
    if singular:
        notes.append("the Jacobian is singular: the intervals come from the pseudo-inverse of J^T J (a combination "
                     "of parameters is not determined; see the correlations)")
    tq = float(stdtrit(n_eff - k, 0.5 + level / 2.0))
    values, intervals = {}, {}
    for p, z, s in zip(prob.params, res.x, se):
        v = _from_z(p, z)
        values[p.name] = v
        w = tq * s
        with np.errstate(over="ignore"):
            intervals[p.name] = ((v * float(np.exp(-w)), v * float(np.exp(w))) if p.log
                                 else (v - w * (p.hi - p.lo), v + w * (p.hi - p.lo)))
    return values, intervals, se, corr, tq, n_eff, notes


def _pinning(prob: _Problem, res, values, intervals, corr) -> tuple[dict, list[str]]:
    """``(pinned, notes)``: whether each parameter is pinned, and the warnings that name those that are not."""
    return pinning(prob.params, res.x, *prob.bounds(), values, intervals, corr)


def _why_not_pinned(p, v: float, a: float, b: float, x: float, lo: float, hi: float) -> str | None:
    """Why parameter ``p`` at value ``v`` with 95 % interval ``a..b`` (its unit) is not pinned, or None."""
    u = f" {p.unit}" if p.unit else ""
    if not (math.isfinite(a) and math.isfinite(b)):
        return "the data do not determine it"
    if p.log and (b / v > PINNED_LOG_FACTOR or v / a > PINNED_LOG_FACTOR):
        return f"95 % interval {a:.4g} to {b:.4g}{u}, wider than a factor {PINNED_LOG_FACTOR:g}"
    if not p.log:
        tol = getattr(p, "pin_tol", None)
        wide = (0.5 * (b - a) > tol if tol is not None
                else 0.5 * (b - a) > PINNED_LINEAR_SHARE * max(abs(v), 0.02 * (p.hi - p.lo)))
        if wide:
            return f"95 % interval {a:.4g} to {b:.4g}{u}" + (f", wider than +-{tol:g}{u}" if tol is not None else "")
    if min(x - lo, hi - x) < 1e-6 * max(1.0, abs(x)):
        return f"it sits on a bound of its search ({p.lo:g} to {p.hi:g}{u})"
    return None


def pinning(params, x, lo, hi, values, intervals, corr) -> tuple[dict, list[str]]:
    """``(pinned, notes)`` of a fit of ``params`` ending at scaled coordinates ``x`` within ``lo, hi``.

    A parameter is pinned where its 95 % interval is finite, within :data:`PINNED_LOG_FACTOR` either way (log
    scale), within +- its ``pin_tol`` (a linear parameter's absolute tolerance, in its unit; without one, a
    half-width within :data:`PINNED_LINEAR_SHARE` of max(|value|, 2 % of its span)), and it is off its
    search's bounds. The notes name those that are not, the intervals that cross a search bound (kept as
    computed: the bounds are the search's, not the statistics'), and the pairs correlated beyond
    :data:`PINNED_CORRELATION`. ``values``, ``intervals``: by name, in each parameter's unit.
    """
    free = [p.name for p in params]
    pinned, notes = {}, []
    for i, p in enumerate(params):
        v, (a, b) = values[p.name], intervals[p.name]
        u = f" {p.unit}" if p.unit else ""
        why = _why_not_pinned(p, v, a, b, x[i], lo[i], hi[i])
        pinned[p.name] = why is None
        if why:
            notes.append(f"`{p.name}` is not pinned by the data: {why} (value {v:.4g}{u})")
        if math.isfinite(a) and math.isfinite(b) and (a < p.lo or b > p.hi):
            notes.append(f"`{p.name}`: its 95 % interval {a:.4g} to {b:.4g}{u} crosses the search's bounds "
                         f"({p.lo:g} to {p.hi:g}{u}); the interval is the statistics', not clipped")
    for i, a in enumerate(free):
        for j in range(i + 1, len(free)):
            if abs(corr[i, j]) > PINNED_CORRELATION:
                b = free[j]
                notes.append(f"`{a}` and `{b}` are strongly correlated ({corr[i, j]:+.3f}): the data pin their "
                             "combination, not each; fix one (leave it out of --free) and fit the rest")
    return pinned, notes


@dataclass(frozen=True)
class Calibration:
    """A fitted model, how far each parameter is pinned, and how well it reproduces its logs.

    Attributes
    ----------
    spec : ModelSpec
        The calibrated model file (the start's text with the fitted values and a ``[calibration]`` record).
    start : ModelSpec
        The model it started from.
    free : tuple of str
    values, start_values : dict
        Fitted and starting value of each free parameter, in its key's unit (:data:`PARAMETERS`).
    intervals : dict
        ``name -> (low, high)``: 95 % intervals, same units.
    pinned : dict
        ``name -> bool``.
    correlation : ndarray, shape (k, k)
        Of the free parameters (in the search's scaled coordinates).
    notes : list of str
        The warnings (parameters the data do not pin, strong correlations).
    rms : dict
        ``log name -> rms`` of simulated minus measured output (m or rad), at the fit (inf where it diverged).
    noise : dict
        ``log name -> noise level`` of the output used as its weight (m or rad).
    cost : float
        Half the sum of squared weighted residuals at the fit.
    simulations : int
        Replays run (parameter sets times logs).
    batch_calls : int
        Compiled batch calls made.
    starts : int
    effective_samples : float
        The residuals' effective sample size (AR(1)).
    time_s : float
        Wall time of the fit, s.
    baseline : object or None
        The linear baseline fitted on the same logs (:class:`~mckibben.analysis.baseline.LinearBaseline`).
    logs : tuple of str
    """

    spec: ModelSpec
    start: ModelSpec
    free: tuple
    values: dict
    start_values: dict
    intervals: dict
    pinned: dict
    correlation: np.ndarray
    notes: list
    rms: dict
    noise: dict
    cost: float
    simulations: int
    batch_calls: int
    starts: int
    effective_samples: float
    time_s: float
    baseline: object = None
    logs: tuple = field(default_factory=tuple)

    def summary(self) -> dict:
        """A JSON-ready summary (values, intervals, pinned, correlation, rms, cost, simulations, notes)."""
        return {"kind": self.spec.kind, "source": self.start.source, "logs": list(self.logs),
                "free": list(self.free),
                "parameters": {n: {"value": self.values[n], "start": self.start_values[n],
                                   "ci95": list(self.intervals[n]), "pinned": self.pinned[n],
                                   "unit": self.spec.parameter(n).unit} for n in self.free},
                "correlation": {f"{a}~{b}": float(self.correlation[i, j]) for i, a in enumerate(self.free)
                                for j, b in enumerate(self.free) if j > i},
                "rms": self.rms, "noise": self.noise, "cost": self.cost, "simulations": self.simulations,
                "batch_calls": self.batch_calls, "starts": self.starts, "time_s": self.time_s,
                "notes": list(self.notes)}


def _record(spec: ModelSpec, cal: dict) -> ModelSpec:
    """``spec`` with the calibration's record in its ``[calibration]`` table (and the baseline's)."""
    text = spec.text
    for key, value in cal.items():
        text = set_key(text, CALIBRATION_TABLE, key, value)
    return ModelSpec(spec.kind, text, spec.source)


def _with_baseline(spec: ModelSpec, baseline) -> ModelSpec:
    if baseline is None:
        return spec
    text = spec.text
    for key, value in baseline.to_dict().items():
        text = set_key(text, "baseline", key, value)
    return ModelSpec(spec.kind, text, spec.source)


def calibrate(logs, spec: ModelSpec, *, free=None, starts: int = 3, seed: int = 0, max_evaluations: int = 30,
              use_pressures: bool = True, baseline: bool = True, progress=None) -> Calibration:
    """Fit the ``free`` parameters of ``spec`` to ``logs`` (simulation-based least squares).

    Parameters
    ----------
    logs : sequence of CalibrationLog
        The fit logs (same kind as ``spec``).
    spec : ModelSpec
        The model to start from (a preset or a file); whatever is not freed keeps its value.
    free : sequence of str or str, optional
        Names of :data:`PARAMETERS` (default :data:`DEFAULT_FREE` of the kind).
    starts : int
        Starts of the search (the model's own values, then random points about them); with more than one,
        each is screened with a quarter of ``max_evaluations`` (:data:`SCREEN_SHARE`) and the best goes on.
    seed : int
        Seed of the random starts (a whole number >= 0).
    max_evaluations : int
        Residual evaluations per start (each Jacobian costs one batch replay of ``len(free)`` sets).
    use_pressures : bool
        Fit the measured pressures too, where the logs have them.
    baseline : bool
        Also fit the linear baseline (:func:`~mckibben.analysis.baseline.fit_baseline`) on the same logs.
    progress : callable, optional
        ``progress(simulations, cost)`` after each residual evaluation.

    Returns
    -------
    Calibration

    Notes
    -----
    A log-scale parameter at 0 in the file starts at its lower bound (:func:`start_notes`); the notes also say
    which parameters the data do not pin or determine, the intervals crossing a search bound, a diverged replay
    of the fitted model (its rms inf) and a ``[control] tuning_step_m`` dropped from the fitted file.

    References
    ----------
    Tondu 2014, Eq. (1)-(6); scipy.optimize.least_squares.
    """
    t0 = time.perf_counter()
    logs = _check_logs(logs, check_spec(spec).kind)
    free = check_free(spec.kind, _default_free(spec) if free is None else free, spec)
    starts, seed, n = _check_settings(starts, seed, max_evaluations)
    if not isinstance(use_pressures, (bool, np.bool_)):
        raise ParameterError(f"`use_pressures` must be True or False; got {use_pressures!r}")
    if progress is not None and not callable(progress):
        raise ParameterError(f"`progress` must be a callable or None; got {type(progress).__name__}")
    unit = "rad" if spec.kind == "joint" else "m"
    s_out, s_p = _sigmas(logs, use_pressures, unit)
    prob = _Problem(spec, logs, free, s_out, s_p, use_pressures)
    points = _starts(prob, starts, seed)
    why = _built(prob.spec_at(points[0]))
    if isinstance(why, str):
        raise ParameterError(f"the start model cannot be built at its values within the search bounds: {why}")
    counter = _Counter()
    screen = max(3, n // SCREEN_SHARE) if starts > 1 else n
    best = min((_search(prob, z0, counter, screen, progress) for z0 in points), key=lambda r: r.cost)
    if n > screen:  # the best screened start goes on to the whole budget
        best = _search(prob, best.x, counter, n - screen, progress)
    notes = start_notes(prob.params, list(spec.values(free).values()))
    return _result(prob, best, counter, starts, t0, baseline, notes)


def check_search(starts, seed, max_evaluations) -> tuple[int, int, int]:
    """``(starts, seed, max_evaluations)`` checked: whole numbers in [1, :data:`MAX_STARTS`], [0, 2**53) and
    [2, :data:`MAX_EVALUATIONS`], else ParameterError naming the argument."""
    for name, value, least, most in (("starts", starts, 1, MAX_STARTS), ("seed", seed, 0, 2 ** 53 - 1),
                                     ("max_evaluations", max_evaluations, 2, MAX_EVALUATIONS)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not least <= value <= most:
            raise ParameterError(f"`{name}` must be a whole number from {least} to {most}; got {value!r}")
    return int(starts), int(seed), int(max_evaluations)


_check_settings = check_search


def _default_free(spec: ModelSpec) -> tuple[str, ...]:
    """:data:`DEFAULT_FREE` of the kind; a joint with the ``"lag"`` pressure model frees ``pressure_lag`` instead
    of ``converter_lag``."""
    free = DEFAULT_FREE[spec.kind]
    if spec.kind == "joint" and spec.physics().pressure_model == "lag":
        free = tuple("pressure_lag" if n == "converter_lag" else n for n in free)
    return free


def _fitted_rms(prob: _Problem, fitted: ModelSpec) -> tuple[dict, list[str]]:
    """``(rms per log, notes)`` of the fitted model's output (m or rad): inf, and a note, where its replay diverged."""
    sims = simulate_logs(fitted, prob.logs, pressures=False)[0]
    rms, notes = {}, []
    for lg, sim in zip(prob.logs, sims):
        e = sim["output"] - lg.output
        rms[lg.name] = float(np.sqrt(np.mean(e ** 2))) if np.all(np.isfinite(e)) else math.inf
        if not math.isfinite(rms[lg.name]):
            notes.append(f"the fitted model's replay of {lg.name} diverged (rms inf): the fit is not usable on it")
    return rms, notes


def _result(prob: _Problem, best, counter: _Counter, starts: int, t0: float, baseline: bool,
            notes: list) -> Calibration:
    values, intervals, _se, corr, _tq, n_eff, cov_notes = _intervals(prob, best)
    pinned, pin_notes = _pinning(prob, best, values, intervals, corr)
    comments = {n: f"[CAL] fitted by mckibben calibrate: 95 % {intervals[n][0]:.4g} to {intervals[n][1]:.4g}"
                   + ("" if pinned[n] else " (not pinned)") for n in prob.free}
    fitted = prob.spec.with_values(values, comments)
    why = _built(fitted)
    if isinstance(why, str):  # cannot happen from a start that builds (a refused candidate costs PENALTY)
        raise ParameterError(f"the fit ended at a candidate its model file refuses: {why}")
    fitted, step_note = fitted.with_tuning_step_held()
    rms, rms_notes = _fitted_rms(prob, fitted)
    notes = [*notes, *cov_notes, *pin_notes, *rms_notes, *([step_note] if step_note else [])]
    bl = _fit_baseline(prob.logs) if baseline else None
    record = {"kind": prob.spec.kind, "started_from": prob.spec.source, "logs": [lg.name for lg in prob.logs],
              "free": list(prob.free), "rms_fit": [rms[lg.name] for lg in prob.logs],
              **{f"ci95_{n}": list(intervals[n]) for n in prob.free}}
    fitted = _with_baseline(_record(fitted, record), bl)
    return Calibration(spec=fitted, start=prob.spec, free=prob.free, values=values,
                       start_values=prob.spec.values(prob.free), intervals=intervals, pinned=pinned,
                       correlation=corr, notes=notes, rms=rms, noise=dict(zip([lg.name for lg in prob.logs],
                                                                              prob.sigma_out)),
                       cost=float(best.cost), simulations=counter.simulations, batch_calls=counter.calls,
                       starts=starts, effective_samples=float(n_eff), time_s=time.perf_counter() - t0,
                       baseline=bl, logs=tuple(lg.name for lg in prob.logs))


def baseline_data(logs):
    """The logs as the linear baseline's data: inputs the pressure commands (Pa), output the measured one."""
    from ..baseline import BaselineData

    return [BaselineData(t=lg.t, inputs=lg.commands, output=lg.output, name=lg.name) for lg in logs]


def _fit_baseline(logs):
    from ..baseline import fit_baseline

    kind = logs[0].kind
    names = ("p1_Pa", "p2_Pa") if kind == "joint" else ("p_Pa",)
    return fit_baseline(baseline_data(logs), input_names=names, output_name="theta_rad" if kind == "joint" else "x_m")
