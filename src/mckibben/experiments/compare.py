"""Is a single integral action the right choice? A fair controller comparison on every plant.

The paper's claim (Tondu 2014, Section 2.3 and the conclusion) is that a
pure integral action is robust and accurate on a McKibben muscle because the
muscle's own spring-like force and its friction do what P and D terms do
elsewhere. This study tests it against the usual alternatives on the same
plants with the same tuning effort:

* contenders: the integral law (Eq. (7)), PI, PID with a filtered
  derivative, sliding mode with a boundary layer, and a learned policy
  (trained elsewhere: it is run as it is, not tuned here);
* fair tuning (:func:`tune`): every tuned contender gets the same optimiser
  (a Latin hypercube in its log-gain box, then two boxes shrunk about the
  best so far) with the same budget of simulations, run through the batch
  engine, on each nominal plant, for the same objective (:data:`OBJECTIVE`),
  within the same margin (the gains times :data:`MARGIN` must still give a
  settled, non-hunting run: each candidate costs two simulations);
* test matrix (:func:`run_study`): the plants of :data:`DEFAULT_PLANTS`, the
  tasks of :data:`TASKS` and the conditions of :data:`CONDITIONS`; each
  contender keeps the gains tuned on the nominal plant;
* measures per run (:data:`RESULT_COLUMNS`), computed from the batch's
  trajectories by :mod:`mckibben.analysis.performance` and
  :mod:`mckibben.analysis.hunting`.

Everything returns data; :mod:`mckibben.report.compare` writes the files.

References
----------
Tondu 2014, Eq. (7), Section 2.3, Section 3.2.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .._validate import validate_choice
from ..errors import ParameterError, SimulationWarning

__all__ = [
    "CONTENDERS",
    "TUNED",
    "TASKS",
    "CONDITIONS",
    "DEFAULT_PLANTS",
    "PLANTS",
    "QUICK",
    "MARGIN",
    "OVERSHOOT_WEIGHT_S",
    "OBJECTIVE",
    "RESULT_COLUMNS",
    "GAIN_COLUMNS",
    "StudyPlant",
    "Tuned",
    "BoxSearch",
    "Candidate",
    "CompareStudy",
    "study_plant",
    "search_space",
    "gain_names",
    "SearchSpace",
    "TaskSetup",
    "ConditionSetup",
    "make_contender",
    "objective",
    "tune",
    "search_box",
    "margin_gains",
    "check_budget",
    "check_seed",
    "task_setup",
    "condition_setup",
    "evaluate_task",
    "run_study",
    "DT",
    "STEP_TIMES",
    "STEPS_END",
    "SINE_HOLD",
    "LOAD_CATCH",
    "LOAD_END",
    "HUNT_AFTER_RELEASE_S",
    "PID_FILTER_S",
    "SMC_FILTER_S",
]

CONTENDERS = ("integral", "pi", "pid", "smc", "policy")
"""Every contender, in table order (``policy`` only where a policy file is given)."""
TUNED = ("integral", "pi", "pid", "smc")
"""The contenders tuned here, each with the same budget."""
TASKS = ("steps", "sine_0.1Hz", "sine_0.2Hz", "sine_0.5Hz", "sine_1Hz", "load")
"""Up and down steps, sinusoids, the load caught and released (0.5 and 1 Hz: the joint only)."""
CONDITIONS = ("nominal", "load_x0.5", "load_x1.5", "friction_x0.5", "friction_x2", "noise", "period_10ms",
              "period_100ms", "delay_20ms")
"""Nominal plant, then one change each (the gains stay those tuned on the nominal plant)."""
DEFAULT_PLANTS = ("viscous", "textile", "rayon-1kg", "rayon-5kg", "rayon-15kg", "plastic-0.2kg", "plastic-2kg",
                  "metal-0.2kg", "metal-2kg", "joint")
"""The plants of the full study (see :func:`study_plant`)."""
QUICK = {"plants": ("textile", "rayon-5kg", "joint"), "tasks": ("steps", "sine_0.2Hz", "load"),
         "conditions": ("nominal", "friction_x2", "delay_20ms"), "budget": 16}
"""The small study of ``quick=True`` (tests, CI, docs)."""
MARGIN = 1.5
"""Gain margin of every tuned contender: its loop gains times 1.5 must still neither diverge nor hunt."""
OVERSHOOT_WEIGHT_S = 0.1
"""Weight of the overshoot in the objective, s per % of the step."""
OBJECTIVE = ("J = sum over step segments of (IAE / |step| + 0.1 s x overshoot in %), on the steps task of "
             "the nominal plant; a candidate whose run diverges or hunts, or whose run with its loop gains x 1.5 "
             "does, is refused")
"""The tuning objective, in words (dimensionless seconds)."""
DT = 1e-3
"""Output step of every run, s."""
STEP_TIMES = (0.0, 1.0, 7.0, 13.0)
"""Times of the steps task's levels, s (the first holds the start)."""
STEPS_END = 19.0
"""Horizon of the steps task, s."""
SINE_HOLD = 4.0
"""Hold at the sinusoid's lower level before it starts, s."""
LOAD_CATCH = (6.0, 9.0)
"""The load is caught from 6 s and released at 9 s (holding at the task's level)."""
LOAD_END = 15.0
"""Horizon of the load task, s."""
HUNT_AFTER_RELEASE_S = 0.5
"""Hunting is looked for on the steps task, and on the load task from this long after the release, s (the
sinusoids have no constant level but their start's hold; the caught phase is a perturbation, not a level)."""

RESULT_COLUMNS = (
    "plant", "plant_kind", "position_unit", "contender", "task", "condition", "applicable", "note", "diverged",
    "overshoot_pct", "t95_s", "steady_error", "iae", "score", "tracking_rms", "tracking_max",
    "perturbation_peak", "recovery_s", "air_g", "hunting_cycles", "hunting",
)
"""Columns of :attr:`CompareStudy.results` (positions in the plant's unit: m, or rad on the joint)."""
GAIN_COLUMNS = ("plant", "contender", "gains", "gains_si", "objective", "simulations", "admissible", "budget", "note")
"""Columns of :attr:`CompareStudy.gains` (``gains``: rounded, with units; ``gains_si``: the same as a JSON
object of SI numbers at full precision, which rebuilds the controller exactly)."""
_STR_COLUMNS = {"plant", "plant_kind", "position_unit", "contender", "task", "condition", "note", "gains", "gains_si"}
_BOOL_COLUMNS = {"applicable", "diverged", "hunting"}
_INT_COLUMNS = {"hunting_cycles", "simulations", "admissible", "budget"}


# ------------------------------------------------------------------ plants
@dataclass(frozen=True)
class StudyPlant:
    """One plant of the study: how to build it under a condition, and its tasks' levels.

    Attributes
    ----------
    name, kind : str
        Study name; ``"muscle"`` (phenomenological, Eq. (1)-(6)), ``"twin"`` or ``"joint"``.
    unit : str
        Position unit, ``"m"`` or ``"rad"``.
    stroke : float
        Useful range of the position, m or rad (scales the gain boxes).
    start : float
        Position at rest at t = 0, m or rad.
    steps : tuple of float
        Levels of the steps task at :data:`STEP_TIMES` (the first is ``start``).
    sine : (float, float)
        Lower and upper level of the sinusoids.
    hold : float
        Level of the load task.
    period : float
        Nominal control period, s (1 ms on the phenomenological plants, the rig's 10 ms elsewhere).
    lag : float
        The command's first-order lag, s, the same for every contender (the paper's transmission lag of
        0.05 s on the phenomenological plants, whose pressure has no dynamics of its own; 0 on the twins
        and the joint, whose pneumatic chains are modelled).
    tasks : tuple of str
        The tasks this plant runs.
    catch : float
        External force of the load task while caught, N (N m on the joint; 0: the plant takes none).
    """

    name: str
    kind: str
    unit: str
    stroke: float
    start: float
    steps: tuple[float, ...]
    sine: tuple[float, float]
    hold: float
    period: float
    lag: float
    tasks: tuple[str, ...]
    catch: float
    build: Callable = field(repr=False, compare=False)

    def plant(self, load: float = 1.0, friction: float = 1.0):
        """The plant with its load times ``load`` (the masses; on the joint the link's mass and inertia) and
        its friction forces times ``friction``."""
        return self.build(load, friction)


def _phenomenological(name: str) -> StudyPlant:
    from ..models import Load, MusclePlant
    from ..models.friction import scale_forces

    base = MusclePlant.from_ratios(friction=name)

    def build(fl, ff):
        ld = base.load
        load = Load(mass=ld.mass * fl, mobile_mass=ld.mobile_mass * fl, g=ld.g)
        return dataclasses.replace(base, load=load, damping=scale_forces(base.damping, ff))

    xm = base.x_max
    return StudyPlant(name, "muscle", "m", xm, 0.0, (0.0, 0.55 * xm, 0.25 * xm, 0.45 * xm), (0.25 * xm, 0.55 * xm),
                      0.45 * xm, 1e-3, 0.05, ("steps", "sine_0.1Hz", "sine_0.2Hz", "load"), 0.0, build)


def _twin(preset: str, load_kg: float) -> StudyPlant:
    from ..models.friction import scale_forces
    from ..models.presets import load_preset

    pre = load_preset(preset)

    def build(fl, ff):
        p = pre.plant(load_kg * fl)
        return dataclasses.replace(p, friction=scale_forces(p.friction, ff))

    nominal = build(1.0, 1.0)
    xm = nominal.x_max
    return StudyPlant(f"{preset}-{load_kg:g}kg", "twin", "m", xm, 0.0, (0.0, 0.55 * xm, 0.25 * xm, 0.45 * xm),
                      (0.25 * xm, 0.55 * xm), 0.45 * xm, nominal.default_period, 0.0,
                      ("steps", "sine_0.1Hz", "sine_0.2Hz", "load"), nominal.weight, build)


def _joint() -> StudyPlant:
    from ..models.friction import scale_forces
    from ..models.joint_presets import load_joint_preset

    base = load_joint_preset("laas-elbow").plant()

    def build(fl, ff):
        j = dataclasses.replace(base.joint, link_mass=base.joint.link_mass * fl, load_mass=base.joint.load_mass * fl,
                                inertia=base.joint.inertia * fl)
        return dataclasses.replace(base, joint=j, friction=scale_forces(base.friction, ff))

    rest, j = base.rest_position, base.joint
    hold = 0.9
    catch = j.gravity_torque * math.sin(hold - j.gravity_zero)  # the hand takes the link's weight, N m
    return StudyPlant("joint", "joint", "rad", 1.2, rest, (rest, 1.3, 0.5, 1.0), (0.6, 1.2), hold,
                      base.default_period, 0.0, TASKS, catch, build)


PLANTS: dict[str, Callable[[], StudyPlant]] = {
    "viscous": lambda: _phenomenological("viscous"),
    "textile": lambda: _phenomenological("textile"),
    "rayon-1kg": lambda: _twin("rayon", 1.0),
    "rayon-5kg": lambda: _twin("rayon", 5.0),
    "rayon-15kg": lambda: _twin("rayon", 15.0),
    "plastic-0.2kg": lambda: _twin("plastic", 0.2),
    "plastic-2kg": lambda: _twin("plastic", 2.0),
    "metal-0.2kg": lambda: _twin("metal", 0.2),
    "metal-2kg": lambda: _twin("metal", 2.0),
    "joint": _joint,
}
"""Study plant name -> builder: the paper's phenomenological viscous and textile cases (Fig. 1d), the
rayon, plastic and metal twins at loads of Section 3.2, and the LAAS elbow (issue 14's joint)."""


def study_plant(name: str) -> StudyPlant:
    """The study plant ``name`` (one of :data:`PLANTS`)."""
    validate_choice("plant", name, tuple(PLANTS))
    return PLANTS[name]()


# ------------------------------------------------------------------ contenders
class _Box(NamedTuple):
    """One gain's box: its field, low and high bounds per stroke power, and that power of the stroke S
    (None: linear and unscaled, else searched on a log scale)."""

    name: str
    low: float
    high: float
    stroke_power: int | None


_SPACES = {
    "integral": (_Box("k_i", 1e-3, 100.0, -1),),
    "pi": (_Box("k_p", 1e-3, 30.0, -1), _Box("k_i", 1e-3, 100.0, -1)),
    "pid": (_Box("k_p", 1e-3, 30.0, -1), _Box("k_i", 1e-3, 100.0, -1), _Box("k_d", 1e-5, 3.0, -1)),
    "smc": (_Box("u_0", 0.0, 1.0, None), _Box("k_s", 1e-3, 1.0, 0), _Box("lam", 0.3, 30.0, 0),
            _Box("phi", 1e-3, 10.0, 1), _Box("k_i", 1e-3, 100.0, -1)),
}
"""Gain boxes of the tuned contenders, one :class:`_Box` per gain."""
_LOOP_GAINS = {"integral": ("k_i",), "pi": ("k_p", "k_i"), "pid": ("k_p", "k_i", "k_d"), "smc": ("k_s", "k_i")}
"""The gains multiplied by :data:`MARGIN` in the margin run."""
_UNITS = {"k_p": "1/{u}", "k_i": "1/({u} s)", "k_d": "s/{u}", "u_0": "", "k_s": "", "lam": "1/s", "phi": "{u}/s"}
PID_FILTER_S = 0.02
"""Derivative filter time constant of the PID, s (fixed, not tuned)."""
SMC_FILTER_S = 0.01
"""Rate filter time constant of the sliding mode, s (fixed, not tuned)."""


def gain_names(contender: str) -> tuple[str, ...]:
    """The gains tuned for ``contender`` (one of :data:`TUNED`), in their search order."""
    validate_choice("contender", contender, TUNED)
    return tuple(b.name for b in _SPACES[contender])


class SearchSpace(NamedTuple):
    """A contender's gain box on a study plant: gain names, lower and upper bounds (SI) and which gains
    are searched on a log scale."""

    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray
    log: np.ndarray


def search_space(contender: str, sp: StudyPlant) -> SearchSpace:
    """Names, lower and upper bounds (SI, scaled by the plant's stroke) and the log-scale mask of a box.

    Gains on the position are per stroke (``k_i`` in [1e-3, 100] / (S s), ``k_p`` in [1e-3, 30] / S,
    ``k_d`` in [1e-5, 3] s / S, ``phi`` in [1e-3, 10] S/s, ``k_s`` in [1e-3, 1], ``lam`` in [0.3, 30] 1/s),
    so one box serves a 10 cm muscle and a 1.2 rad joint; ``u_0`` is linear in [0, 1]. The boxes of PI
    and PID reach down to gains small enough that each contains the integral law's best (``k_p``, ``k_d``
    near 0 act as nothing), so a richer law is never barred from what the integral law can do.
    """
    validate_choice("contender", contender, TUNED)
    boxes = _SPACES[contender]
    scale = [1.0 if b.stroke_power is None else sp.stroke ** b.stroke_power for b in boxes]
    return SearchSpace(names=tuple(b.name for b in boxes),
                       lo=np.array([b.low * s for b, s in zip(boxes, scale)]),
                       hi=np.array([b.high * s for b, s in zip(boxes, scale)]),
                       log=np.array([b.stroke_power is not None for b in boxes]))


def make_contender(name: str, gains: dict, sp: StudyPlant, *, period: float | None = None, policy=None):
    """The controller ``name`` with ``gains`` (SI) on study plant ``sp`` at ``period`` (s; None: nominal).

    Every contender gets the same lag (``sp.lag``), conditional integration and period; ``policy``
    (a ``.npz`` path) for the learned policy, which keeps its own period.
    """
    from ..control.registry import controller_class

    if name == "policy":
        return controller_class("policy")(policy=str(policy))
    period = sp.period if period is None else period
    extra = {"pid": {"t_f": PID_FILTER_S}, "smc": {"t_f": SMC_FILTER_S}}.get(name, {})
    return controller_class(name)(**gains, **extra, lag=sp.lag, anti_windup=True, period=period)


def margin_gains(contender: str, gains: dict, margin: float = MARGIN) -> dict:
    """``gains`` (SI) with the loop gains of ``contender`` (``k_i``; ``k_p``, ``k_d``; the sliding mode's
    ``k_s``) times ``margin``: the gains of the margin run."""
    return {k: v * margin if k in _LOOP_GAINS[contender] else v for k, v in gains.items()}


_margin_gains = margin_gains


def _gain_text(gains: dict | None, unit: str) -> str:
    if gains is None:
        return ""
    return ", ".join(f"{k}={v:.4g}" + (f" {_UNITS[k].format(u=unit)}" if _UNITS[k] else "") for k, v in gains.items())


# ------------------------------------------------------------------ tasks and conditions
def _sine_reference(lo: float, hi: float, freq: float):
    from ..control.reference import CallableReference

    off, amp = 0.5 * (lo + hi), 0.5 * (hi - lo)

    def ref(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < SINE_HOLD, lo, off - amp * np.cos(2.0 * np.pi * freq * (t - SINE_HOLD)))

    return CallableReference(ref)


def _frequency(task: str) -> float:
    return float(task[len("sine_"):-len("Hz")])


class TaskSetup(NamedTuple):
    """A task's reference, its horizon ``t_end`` (s) and the start position ``x0`` (m or rad)."""

    reference: object
    t_end: float
    x0: float


def task_setup(sp: StudyPlant, task: str) -> TaskSetup:
    """The reference, horizon (s) and start position of ``task`` on ``sp``; a joint starts at rest at the
    equilibrium of the reference's first level, a muscle at rest at its start (vented)."""
    from ..control.reference import StepSequence

    if task == "steps":
        return TaskSetup(StepSequence(STEP_TIMES, sp.steps), STEPS_END, sp.start)
    if task == "load":
        return TaskSetup(StepSequence((0.0,), (sp.hold,)), LOAD_END, sp.hold if sp.kind == "joint" else sp.start)
    f = _frequency(task)
    periods = 2 if f < 0.5 else 3
    lo = sp.sine[0]
    return TaskSetup(_sine_reference(*sp.sine, f), SINE_HOLD + periods / f, lo if sp.kind == "joint" else sp.start)


_NOISE = {"m": (2e-4, 1e-4), "rad": (2e-3, 1e-3)}
"""Sensor noise (std) and quantum of the ``noise`` condition: 0.2 mm and 0.1 mm; 2 and 1 mrad."""


class ConditionSetup(NamedTuple):
    """A condition's load and friction factors (times the nominal), control ``period`` (s) and
    ``sensor`` (a :class:`~mckibben.sim.sensing.Sensor`, or None for the ideal one)."""

    load: float
    friction: float
    period: float
    sensor: object


def condition_setup(sp: StudyPlant, condition: str, seed: int = 0) -> ConditionSetup:
    """The load factor, friction factor, control period (s) and sensor of ``condition`` on ``sp``."""
    from ..sim.sensing import Sensor

    validate_choice("condition", condition, CONDITIONS)
    nominal = ConditionSetup(load=1.0, friction=1.0, period=sp.period, sensor=None)
    if condition.startswith("load_x"):
        return nominal._replace(load=float(condition[6:]))
    if condition.startswith("friction_x"):
        return nominal._replace(friction=float(condition[10:]))
    if condition.startswith("period_"):
        return nominal._replace(period=float(condition[7:-2]) * 1e-3)
    if condition == "noise":
        noise, quantum = _NOISE[sp.unit]
        return nominal._replace(sensor=Sensor(noise=noise, quantum=quantum, seed=seed))
    if condition == "delay_20ms":
        return nominal._replace(sensor=Sensor(delay=0.02))
    return nominal


# ------------------------------------------------------------------ measures of one run
def _batch(plants, controllers, reference, t_end: float, x0: float, *, sensors=None, force=None, traces=("x",)):
    """One batch call (every run shares the reference, the horizon and the start), warnings kept quiet:
    divergence and event storms are read from the table."""
    from ..sim.batch import simulate_batch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return simulate_batch(plants, controllers, reference=reference, t_end=t_end, dt=DT, x0=x0,
                              sensor=sensors, external_force=force, traces=traces)


class _Segment(NamedTuple):
    """One step segment of a reference: its index, first and last sample, the level before and the level."""

    index: int
    k0: int
    k1: int
    x_from: float
    x_to: float


def _step_segments(x_ref: np.ndarray, x_start: float) -> list[_Segment]:
    """Every step segment of ``x_ref`` (not the start hold); ``x_start`` is the level before the first."""
    from ..analysis.metrics import segment_bounds
    from ..sim.segments import LEVEL_TOLERANCE_M

    out = []
    for i, (k0, k1, _jump) in enumerate(segment_bounds(x_ref)[0]):
        x_from = x_ref[k0 - 1] if k0 > 0 else x_start
        if abs(x_ref[k0] - x_from) > LEVEL_TOLERANCE_M:
            out.append(_Segment(i, k0, k1, float(x_from), float(x_ref[k0])))
    return out


def _overshoot_pct(x: np.ndarray, x_from: float, x_to: float) -> float:
    sgn = 1.0 if x_to > x_from else -1.0
    return 100.0 * max(0.0, float(np.max((x - x_to) * sgn))) / abs(x_to - x_from)


def objective(t: np.ndarray, x: np.ndarray, x_ref: np.ndarray) -> float:
    """The tuning objective ``J`` of one run, s (see :data:`OBJECTIVE`); inf if the run diverged.

    ``J = sum_seg IAE_seg / |step_seg| + OVERSHOOT_WEIGHT_S * overshoot_seg (%)`` over the step segments
    of ``x_ref`` (cut as :func:`mckibben.analysis.metrics.segment_bounds` does; the start hold is no step).
    """
    from ..analysis.performance import segment_iae

    if not np.all(np.isfinite(x)):
        return math.inf
    iaes = segment_iae(t, x, x_ref)
    total = 0.0
    for i, k0, k1, x_from, x_to in _step_segments(x_ref, float(x[0])):
        total += iaes[i] / abs(x_to - x_from) + OVERSHOOT_WEIGHT_S * _overshoot_pct(x[k0:k1 + 1], x_from, x_to)
    return float(total)


def _steps_measures(t, x, x_ref) -> dict:
    segs = _step_segments(x_ref, float(x[0]))
    return {
        "overshoot_pct": max(_overshoot_pct(x[k0:k1 + 1], a, b) for _, k0, k1, a, b in segs),
        "steady_error": max(abs(x[k1] - b) for _, _, k1, _, b in segs),
        "score": objective(t, x, x_ref),
    }


def _tracking_measures(t, x, x_ref, task: str) -> dict:
    from ..analysis.performance import tracking_error

    rms, worst = tracking_error(t, x, x_ref, t[-1] - 1.0 / _frequency(task), t[-1])
    return {"tracking_rms": rms, "tracking_max": worst}


def _load_measures(sp: StudyPlant, t, x) -> dict:
    from ..analysis.performance import recovery

    caught = t >= LOAD_CATCH[0]
    _, rec = recovery(t, x, sp.hold, LOAD_CATCH[1], 0.01 * sp.stroke)
    return {"perturbation_peak": float(np.max(np.abs(x[caught] - sp.hold))), "recovery_s": rec}


def _air_columns(sp: StudyPlant) -> tuple[str, ...]:
    return {"twin": ("p",), "joint": ("p1", "p2")}.get(sp.kind, ())


def _air_g(plant, states: dict) -> float:
    from ..analysis.performance import exhausted_air

    try:
        return 1e3 * exhausted_air(plant, states)
    except ParameterError:
        return math.nan


def _empty_row(sp: StudyPlant, contender: str, task: str, condition: str, note: str = "") -> dict:
    row = {name: math.nan for name in RESULT_COLUMNS}
    row.update(plant=sp.name, plant_kind=sp.kind, position_unit=sp.unit, contender=contender, task=task,
               condition=condition, applicable=not note, note=note, diverged=False, hunting_cycles=-1, hunting=False)
    return row


def _run_row(sp: StudyPlant, run: _Run, task: str, res, i: int, x_ref: np.ndarray) -> dict:
    """The measures of run ``i`` of a batch (see :data:`RESULT_COLUMNS`)."""
    from ..analysis.hunting import detect_hunting
    from ..analysis.performance import iae

    row = _empty_row(sp, run.contender, task, run.condition)
    t, x = res.t, res.traces["x"][i]
    if bool(res.table["diverged"][i]) or not np.all(np.isfinite(x)):
        bad = int(np.argmin(np.isfinite(x))) if not np.all(np.isfinite(x)) else x.size - 1
        row.update(diverged=True, note=f"diverged at t = {t[bad]:.2f} s")
        return row
    row["iae"] = iae(t, x, x_ref)
    if task == "steps":
        row.update(_steps_measures(t, x, x_ref), t95_s=float(res.table["t95_s"][i]))
    elif task == "load":
        row.update(_load_measures(sp, t, x))
    else:
        row.update(_tracking_measures(t, x, x_ref, task))
    if task in ("steps", "load"):
        k = 0 if task == "steps" else int(np.searchsorted(t, LOAD_CATCH[1] + HUNT_AFTER_RELEASE_S))
        hunt = detect_hunting(t[k:], x[k:], x_ref[k:])
        row.update(hunting_cycles=int(hunt.cycles), hunting=bool(hunt.hunting))
    row["air_g"] = _air_g(run.plant, {name: res.traces[name][i] for name in ("x",) + _air_columns(sp)})
    return row


# ------------------------------------------------------------------ tuning
@dataclass(frozen=True)
class Tuned:
    """A contender's gains on a study plant and what finding them cost.

    ``gains`` is None where no candidate within the budget was admissible; ``objective`` is ``J`` (s) of
    the nominal steps run with them; ``simulations`` counts the batch runs used (nominal and margin runs);
    ``admissible`` the candidates that passed the margin test.
    """

    plant: str
    contender: str
    gains: dict | None
    objective: float
    simulations: int
    admissible: int
    budget: int
    note: str = ""


def _stage_sizes(budget: int) -> tuple[int, int, int]:
    """Candidates per stage: half of them in the first box, a quarter in each shrunk box (2 runs each)."""
    c = budget // 2
    q = c // 4
    return c - 2 * q, q, q


def _unit_samples(rng, centre: np.ndarray, half: float, n: int) -> np.ndarray:
    from scipy.stats import qmc

    lo = np.clip(centre - half, 0.0, 1.0)
    hi = np.clip(centre + half, 0.0, 1.0)
    return lo + qmc.LatinHypercube(d=centre.size, seed=rng).random(n) * (hi - lo)


def _to_gains(names, lo, hi, log, u: np.ndarray) -> dict:
    val = np.where(log, lo * (hi / np.where(log, lo, 1.0)) ** u, lo + u * (hi - lo))
    return {k: float(v) for k, v in zip(names, val)}


def _score_candidates(sp: StudyPlant, contender: str, plant, gains: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """``J`` of each candidate's nominal run and whether the candidate is admissible (2 runs each)."""
    from ..analysis.hunting import detect_hunting

    ref, t_end, x0 = task_setup(sp, "steps")
    ctls = [make_contender(contender, g, sp) for g in gains]
    ctls += [make_contender(contender, _margin_gains(contender, g), sp) for g in gains]
    res = _batch([plant] * len(ctls), ctls, ref, t_end, x0)
    x_ref = ref.value(res.t)
    m = len(gains)
    ok = np.zeros(2 * m, dtype=bool)
    J = np.full(m, math.inf)
    for i in range(2 * m):
        x = res.traces["x"][i]
        good = not res.table["diverged"][i] and np.all(np.isfinite(x))
        ok[i] = good and not detect_hunting(res.t, x, x_ref).hunting
        if i < m and ok[i]:
            J[i] = objective(res.t, x, x_ref)
    return J, ok[:m] & ok[m:]


class Candidate(NamedTuple):
    """One candidate of :func:`search_box`: its ``gains`` (SI), ``objective`` and whether it was admissible."""

    gains: dict
    objective: float
    admissible: bool


@dataclass(frozen=True)
class BoxSearch:
    """What :func:`search_box` found: the best admissible gains (None if none), their objective, what it cost.

    ``candidates`` holds every :class:`Candidate` in the order tried.
    """

    gains: dict | None
    objective: float
    simulations: int
    admissible: int
    candidates: tuple = ()


def search_box(names, lo, hi, log, score: Callable, *, budget: int, rng) -> BoxSearch:
    """The optimiser of :func:`tune`: a Latin hypercube in a (log-)gain box, then two boxes shrunk about the best.

    Half the candidates of ``budget`` (each costs two simulations: its run and its margin run) are a Latin
    hypercube of the box ``[lo, hi]`` (log scale where ``log``), then a quarter in a box a third as wide
    about the best admissible candidate so far, twice. ``score(list of gains dicts)`` returns the objective
    of each candidate (lower is better) and whether it is admissible (a bool array); ``rng`` is a numpy
    ``Generator`` (the only source of randomness).
    """
    centre, half = np.full(len(names), 0.5), 0.5
    best_u, best_j, used, admissible, tried = None, math.inf, 0, 0, []
    for n in _stage_sizes(budget):
        units = _unit_samples(rng, centre, half, n)
        gains = [_to_gains(names, lo, hi, log, u) for u in units]
        J, ok = score(gains)
        used += 2 * n
        admissible += int(ok.sum())
        tried += [Candidate(g, float(j), bool(a)) for g, j, a in zip(gains, J, ok)]
        if np.any(ok) and np.min(J[ok]) < best_j:
            k = int(np.flatnonzero(ok)[np.argmin(J[ok])])
            best_u, best_j = units[k], float(J[k])
        if best_u is not None:
            centre, half = best_u, half / 3.0
    best = None if best_u is None else _to_gains(names, lo, hi, log, best_u)
    return BoxSearch(best, best_j, used, admissible if best is not None else 0, tuple(tried))


def tune(sp: StudyPlant, contender: str, *, budget: int = 96, seed: int = 0) -> Tuned:
    """Tune ``contender`` on the nominal ``sp`` with ``budget`` simulations (see :data:`OBJECTIVE`).

    The same optimiser for every contender (:func:`search_box`): a Latin hypercube of half the candidates
    in the log-gain box (:func:`search_space`), then a quarter in a box a third as wide about the best
    admissible candidate so far, twice; each candidate is one batch run with its gains and one with its
    loop gains times :data:`MARGIN`. The seed is ``(seed, plant, contender)``, so a study is reproducible
    run by run.
    """
    names, lo, hi, log = search_space(contender, sp)
    budget, seed = _check_budget(budget), _check_seed(seed)
    rng = np.random.default_rng([seed, _key(sp.name), TUNED.index(contender)])
    plant = sp.plant()
    found = search_box(names, lo, hi, log, lambda gains: _score_candidates(sp, contender, plant, gains),
                       budget=budget, rng=rng)
    if found.gains is None:
        return Tuned(sp.name, contender, None, math.inf, found.simulations, 0, budget,
                     "no admissible gains within the budget")
    return Tuned(sp.name, contender, found.gains, found.objective, found.simulations, found.admissible, budget)


MAX_BUDGET = 4000
"""Most simulations of one tuning: a stage's candidates run in one batch call, whose traces it holds at once."""


def check_budget(budget) -> int:
    """``budget`` as an int: an even number of simulations from 8 (two per candidate) to :data:`MAX_BUDGET`,
    else ParameterError."""
    if (isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or not 8 <= budget <= MAX_BUDGET
            or budget % 2):
        raise ParameterError(f"`budget` must be an even integer number of simulations from 8 to {MAX_BUDGET}; "
                             f"got {budget!r}")
    return int(budget)


def check_seed(seed) -> int:
    """``seed`` as an int in [0, 2**53), else ParameterError."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**53:
        raise ParameterError(f"`seed` must be an integer in [0, 2**53); got {seed!r}")
    return int(seed)


_check_budget, _check_seed = check_budget, check_seed


def _key(name: str) -> int:
    import zlib

    return zlib.crc32(name.encode())


# ------------------------------------------------------------------ the test matrix
@dataclass(frozen=True)
class CompareStudy:
    """The study's data: see :data:`RESULT_COLUMNS` and :data:`GAIN_COLUMNS`.

    ``overlays[plant][contender]`` holds ``(t s, x, x_ref)`` of the nominal steps run (every 10th
    sample); ``meta`` the settings (budget, seed, objective, margin, plants, contenders, tasks, conditions,
    policy) and what it cost (simulations, tuning_s, evaluation_s, elapsed_s).
    """

    results: dict[str, np.ndarray]
    gains: dict[str, np.ndarray]
    overlays: dict
    meta: dict

    def __len__(self) -> int:
        return len(self.results["plant"])


def _not_applicable(sp: StudyPlant, task: str, contender: str, condition: str, tuned: dict, policy_period) -> str:
    """Why a (contender, task, condition) cannot run on ``sp`` ('' if it can)."""
    if task == "load" and sp.catch == 0.0:
        return "the phenomenological plant takes no external force (no load to catch)"
    if condition == "period_10ms" and abs(sp.period - 0.01) < 1e-12:
        return "the nominal period already is 10 ms (the runs would be the nominal ones)"
    if contender == "policy":
        if not (sp.kind == "twin" and sp.name.startswith("rayon")):
            return "the policy was trained on the rayon twin only"
        period = condition_setup(sp, condition).period
        if condition.startswith("period_") and abs(period - policy_period) > 1e-12:
            return f"the policy runs at its training period ({policy_period * 1e3:g} ms) only"
        return ""
    if tuned[contender].gains is None:
        return tuned[contender].note
    return ""


def _force(sp: StudyPlant, t_end: float, load: float) -> np.ndarray:
    """The hand's force over each output step, N (N m): the whole weight of the load (times ``load``) while
    caught."""
    left = np.arange(int(round(t_end / DT))) * DT
    return np.where((left >= LOAD_CATCH[0]) & (left < LOAD_CATCH[1]), sp.catch * load, 0.0)


class _Run(NamedTuple):
    """One run of a task's batch: who, under which condition, on which plant, with what."""

    contender: str
    condition: str
    plant: object
    controller: object
    sensor: object
    load: float


def _runs(sp, task, contenders, conditions, tuned, policy, policy_period, seed):
    runs, skipped = [], []
    for c in contenders:
        for cond in conditions:
            why = _not_applicable(sp, task, c, cond, tuned, policy_period)
            if why:
                skipped.append(_empty_row(sp, c, task, cond, why))
                continue
            setup = condition_setup(sp, cond, seed)
            gains = None if c == "policy" else tuned[c].gains
            ctl = make_contender(c, gains, sp, period=setup.period, policy=policy)
            runs.append(_Run(contender=c, condition=cond, plant=sp.plant(setup.load, setup.friction),
                             controller=ctl, sensor=setup.sensor, load=setup.load))
    return runs, skipped


def evaluate_task(sp: StudyPlant, task: str, tuned: dict, contenders, conditions, *, policy=None,
                  policy_period: float = math.nan, seed: int = 0) -> tuple[list[dict], dict]:
    """The rows of ``task`` on ``sp`` for every contender and condition (one batch call), and the
    nominal runs' overlays."""
    from ..sim.sensing import Sensor

    runs, rows = _runs(sp, task, contenders, conditions, tuned, policy, policy_period, seed)
    if not runs:
        return rows, {}
    ref, t_end, x0 = task_setup(sp, task)
    force = np.stack([_force(sp, t_end, r.load) for r in runs]) if task == "load" else None
    sensors = [r.sensor if r.sensor is not None else Sensor() for r in runs]
    res = _batch([r.plant for r in runs], [r.controller for r in runs], ref, t_end, x0, sensors=sensors, force=force,
                 traces=("x",) + _air_columns(sp))
    x_ref = ref.value(res.t)
    overlays = {}
    for i, run in enumerate(runs):
        rows.append(_run_row(sp, run, task, res, i, x_ref))
        if task == "steps" and run.condition == "nominal":
            overlays[run.contender] = (res.t[::10].copy(), res.traces["x"][i][::10].copy(), x_ref[::10].copy())
    return rows, overlays


def _names(arg: str, given, allowed: tuple[str, ...], default: tuple[str, ...]) -> tuple[str, ...]:
    if given is None:
        return default
    names = tuple(given.split(",")) if isinstance(given, str) else tuple(given)
    for n in names:
        validate_choice(arg, n, allowed)
    if not names or len(set(names)) != len(names):
        raise ParameterError(f"`{arg}` must name each of {', '.join(allowed)} at most once; got {list(names)}")
    return names


def _columns(rows: list[dict], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    out = {}
    for name in names:
        vals = [r[name] for r in rows]
        if name in _STR_COLUMNS:
            out[name] = np.array(vals, dtype=object)
        elif name in _BOOL_COLUMNS:
            out[name] = np.array(vals, dtype=bool)
        elif name in _INT_COLUMNS:
            out[name] = np.array(vals, dtype=np.int64)
        else:
            out[name] = np.array(vals, dtype=float)
    return out


def _policy_period(policy) -> float:
    if policy is None:
        return math.nan
    from ..control.registry import controller_class

    return float(controller_class("policy")(policy=str(policy)).period)


def _settings(plants, contenders, tasks, conditions, budget, policy, quick):
    q = QUICK if quick else {}
    plants = _names("plants", plants, tuple(PLANTS), q.get("plants", DEFAULT_PLANTS))
    default = TUNED + (("policy",) if policy is not None else ())
    contenders = _names("contenders", contenders, CONTENDERS, default)
    if "policy" in contenders and policy is None:
        raise ParameterError("`contenders` names 'policy' but no `policy` file is given (a .npz of save_policy)")
    tasks = _names("tasks", tasks, TASKS, q.get("tasks", TASKS))
    conditions = _names("conditions", conditions, CONDITIONS, q.get("conditions", CONDITIONS))
    if budget is None:
        budget = q.get("budget", 96)
    return plants, contenders, tasks, conditions, _check_budget(budget)


def run_study(*, plants=None, contenders=None, tasks=None, conditions=None, budget=None, seed: int = 0,
              policy=None, quick: bool = False, progress=None) -> CompareStudy:
    """Tune every contender on every nominal plant, then run the test matrix (see the module docstring).

    Parameters
    ----------
    plants, contenders, tasks, conditions : sequence of str or comma-separated str, optional
        Subsets of :data:`PLANTS`, :data:`CONTENDERS`, :data:`TASKS`, :data:`CONDITIONS` (default: all,
        or those of :data:`QUICK` with ``quick``; ``policy`` is a contender only with a ``policy`` file).
        A plant runs the tasks it has (0.5 and 1 Hz sinusoids: the joint).
    budget : int, optional
        Simulations per tuned contender and plant (even, >= 8; default 96, 16 with ``quick``).
    seed : int
        Seed of the optimiser and of the sensor noise.
    policy : path, optional
        A learned policy (``.npz`` of :func:`mckibben.control.policy.save_policy`), run as it is.
    progress : callable (done, total, label), optional
        Called after each tuning and each batch of the test matrix.

    Returns
    -------
    CompareStudy

    References
    ----------
    Tondu 2014, Eq. (7), Section 3.2.
    """
    plants, contenders, tasks, conditions, budget = _settings(plants, contenders, tasks, conditions, budget,
                                                             policy, quick)
    seed = _check_seed(seed)
    policy = policy if "policy" in contenders else None
    pp = _policy_period(policy) if policy is not None else math.nan
    specs = [study_plant(n) for n in plants]
    if not any(task in sp.tasks for sp in specs for task in tasks):
        raise ParameterError(f"`tasks` {list(tasks)} must include one that `plants` {list(plants)} run; the 0.5 and "
                             "1 Hz sinusoids are the joint's only")
    tuned_names = [c for c in contenders if c != "policy"]
    total = len(specs) * (len(tuned_names) + len(tasks))
    done, t0 = 0, time.perf_counter()
    tuned_all, gain_rows = {}, []
    for sp in specs:
        tuned_all[sp.name] = {}
        for c in tuned_names:
            tr = tune(sp, c, budget=budget, seed=seed)
            tuned_all[sp.name][c] = tr
            gain_rows.append(dict(plant=sp.name, contender=c, gains=_gain_text(tr.gains, sp.unit),
                                  gains_si=json.dumps(tr.gains) if tr.gains is not None else "",
                                  objective=tr.objective, simulations=tr.simulations, admissible=tr.admissible,
                                  budget=budget, note=tr.note))
            done += 1
            _tick(progress, done, total, f"tune {c} on {sp.name}")
        if "policy" in contenders:
            why = _not_applicable(sp, "steps", "policy", "nominal", {}, pp)
            gain_rows.append(dict(plant=sp.name, contender="policy", gains=f"trained weights ({Path(policy).name})",
                                  gains_si="",
                                  objective=math.nan, simulations=0, admissible=0, budget=0,
                                  note=f"not run: {why}" if why else "trained elsewhere (see its file); not tuned here"))
    t1 = time.perf_counter()
    rows, overlays = [], {}
    for sp in specs:
        for task in tasks:
            if task not in sp.tasks:
                done += 1
                continue
            r, ov = evaluate_task(sp, task, tuned_all[sp.name], contenders, conditions, policy=policy,
                                  policy_period=pp, seed=seed)
            rows += r
            if ov:
                overlays[sp.name] = ov
            done += 1
            _tick(progress, done, total, f"{task} on {sp.name}")
    t2 = time.perf_counter()
    n_eval = sum(1 for r in rows if r["applicable"])
    n_tune = sum(g["simulations"] for g in gain_rows)
    meta = dict(budget=budget, seed=seed, objective=OBJECTIVE, margin=MARGIN, plants=plants,
                contenders=contenders, tasks=tasks, conditions=conditions,
                policy=None if policy is None else str(policy), quick=bool(quick), simulations=n_tune + n_eval,
                tuning_simulations=n_tune, evaluation_simulations=n_eval, tuning_s=t1 - t0, evaluation_s=t2 - t1,
                elapsed_s=t2 - t0, dt=DT)
    return CompareStudy(_columns(rows, RESULT_COLUMNS), _columns(gain_rows, GAIN_COLUMNS), overlays, meta)


def _tick(progress, done: int, total: int, label: str) -> None:
    if progress is not None:
        progress(done, total, label)
