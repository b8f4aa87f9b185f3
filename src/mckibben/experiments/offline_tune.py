"""Tune a controller offline on a (calibrated) twin before it touches the rig: ``mckibben tune``.

Issue 15, section 4. The plant is a preset file (the twin of one muscle on its rig, or an antagonistic
joint), possibly one that ``mckibben calibrate`` fitted; the controller is the integral law (Eq. (7)), a
PI or a PID. The gains are chosen by the optimiser of the controller comparison
(:func:`mckibben.experiments.compare.search_box`: a Latin hypercube in the same log-gain box, then two
boxes shrunk about the best) on the batch engine, for one of two objectives:

* ``iae``: ``J = sum over the step segments of IAE_seg / |step_seg|`` (s; a first-order response of time
  constant tau scores tau per step);
* ``t95``: ``J =`` the slowest segment's 95 % response time (s);

under the constraints ``overshoot <= max_overshoot`` (a fraction of the step) and a 95 % response time
(:func:`mckibben.analysis.metrics.segment_metrics`' ``t95_s``) on every step segment: gains that leave a
segment short of its band are refused whatever the objective. The
segments are those of :func:`mckibben.analysis.metrics.segment_metrics` (segment 0 is the approach from
rest to the first level).

Margin of the stability bound (a candidate must pass every test that applies):

* simulated, every controller and plant: the run with the loop gains times ``margin`` (default
  :data:`~mckibben.experiments.compare.MARGIN` = 1.5: ``k_i``, and ``k_p``, ``k_d`` where present) on the
  same reference neither diverges nor hunts (:func:`mckibben.analysis.hunting.detect_hunting`), as in the
  comparison; each candidate costs two simulations;
* exact linear, on the joint: the loop linearised at every level of the reference
  (:func:`mckibben.analysis.joint_stability.linearise_joint`, sampled at the controller's period) with the
  loop gains times ``margin`` is stable. For the integral law this is ``margin * k_i <=`` the exact linear
  bound (:func:`mckibben.analysis.joint_stability.ki_max_linear`, the smallest over the levels), which is
  reported; for the PI and the PID the reported bound is that of ``k_i`` with the other gains as tuned.
  The rig twin of one muscle has no linearisation in the library (:mod:`mckibben.analysis.stability`
  linearises the Section 2 model only), so there the margin is the simulated one alone.

Reference (default): the preset's tuning step ``[control] tuning_step_m`` (from, to), else 15 % and 65 %
of the muscle's maximum contraction, else (joint) :data:`JOINT_LEVELS_RAD`, as up and down steps: from
rest to ``from`` (:data:`HOLD_S`), up to ``to``, back down to ``from`` (:data:`STEP_S` each). Any step
reference can replace it.

A file that ``mckibben calibrate`` wrote carries a ``[calibration]`` table (:func:`load_spec` reads it into a
:class:`FileCalibration`), and the tuning runs on the plant it describes:

* ``command_gain`` ``g`` (delivered over commanded pressure) is folded into the plant, so that a command
  delivers what the calibrated model says it does. The rig twin: its converter's full scale ``p_max`` times
  ``g`` (the twin's set pressure is ``u p_max``, and its sleeve friction keeps its own reference pressure: the
  same plant as the calibration's replay of ``g`` times the commanded pressure, exactly). The joint: its two
  pressure commands ``P0 +- dP`` times ``g`` (``P0`` and the span times ``g``); exact while no command
  saturates: the model still clips the delivered pressures at ``max_bar`` (the rig would clip the commanded
  ones there), so a saturated command delivers ``max_bar`` rather than ``g max_bar``;
* ``load_kg`` (a muscle's) is the default load where none is given;
* ``offset_m`` is the encoder's zero (measured minus model position): a sensor offset, not a part of the
  loop's dynamics; the tuning runs in the model's frame and ignores it.

What was used is said in :attr:`OfflineTuning.calibration` (and in the gains file).

References
----------
Tondu 2014, Eq. (7), Section 2.3, Section 3.2.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .._validate import validate_choice, validate_finite, validate_interval, validate_positive
from ..errors import ParameterError, PresetError, SimulationWarning
from . import compare as _cmp

__all__ = [
    "CONTROLLERS",
    "OBJECTIVES",
    "DEFAULT_BUDGET",
    "HOLD_S",
    "STEP_S",
    "MAX_T_END_S",
    "JOINT_LEVELS_RAD",
    "MUSCLE_LEVELS",
    "JOINT_STROKE_RAD",
    "TunePlant",
    "FileCalibration",
    "OfflineTuning",
    "GainsFile",
    "load_spec",
    "tune_plant",
    "default_reference",
    "tune_offline",
    "tuned_controller",
    "evaluate_gains",
    "unit_of",
    "gains_toml",
    "write_gains",
    "read_gains",
]

CONTROLLERS = ("integral", "pi", "pid")
"""The laws tuned here (their gain boxes: :func:`mckibben.experiments.compare.search_space`)."""
OBJECTIVES = ("iae", "t95")
"""``iae``: the sum of ``IAE / |step|`` over the step segments, s; ``t95``: the slowest segment's t95, s."""
DEFAULT_BUDGET = 48
"""Simulations of a tuning by default (two per candidate: its run and its margin run)."""
HOLD_S = 4.0
"""Duration of the default reference's first level (the approach from rest), s."""
STEP_S = 8.0
"""Duration of each later level of the default reference (and of the last level of a given one), s."""
MAX_T_END_S = 600.0
"""Longest horizon of a tuning, s: every candidate is simulated over it on the 1 ms grid."""
MAX_RUN_SAMPLES = 200_000_000
"""Most (run x output sample) of one batch call of a tuning (half its budget of runs at once; 1.6 GB of
positions): a larger budget times horizon is refused before any simulation."""
JOINT_LEVELS_RAD = (0.5, 1.0)
"""Levels of the joint's default up and down steps, rad (inside the LAAS elbow's range of the logs)."""
MUSCLE_LEVELS = (0.15, 0.65)
"""Levels of a muscle's default steps where its file has no tuning step, as fractions of ``x_max``."""
JOINT_STROKE_RAD = 1.2
"""Stroke that scales the joint's gain box, rad (the comparison's)."""
_UNITS = {"k_p": "1/{u}", "k_i": "1/({u} s)", "k_d": "s/{u}", "t_f": "s", "lag": "s"}
_FIXED = ("lag", "t_f")
"""Numeric fields the tuning holds (written to a gains file beside the tuned gains)."""


# ------------------------------------------------------------------ the plant
@dataclass(frozen=True)
class TunePlant:
    """The plant a tuning runs on.

    Attributes
    ----------
    source : str
        ``preset:NAME`` or the file's path.
    kind : str
        ``"muscle"`` (a rig twin, positions in m) or ``"joint"`` (angles in rad).
    unit : str
        ``"m"`` or ``"rad"``.
    load_kg : float or None
        Muscle: the load on the chain, kg; joint: a mass at the load arm, kg (None: the file's).
    plant : TwinPlant or JointPlant
    study : StudyPlant
        The same plant as the comparison sees it (gain box stroke, period, the controllers' lag of 0).
    levels : (float, float)
        Levels of the default up and down steps, m or rad.
    start : float
        Position at rest at t = 0, m (0) or rad (the joint's rest angle).
    calibration : str
        What of the file's ``[calibration]`` the plant takes (the command gain folded in, the load), in words;
        '' if nothing.
    """

    source: str
    kind: str
    unit: str
    load_kg: float | None
    plant: object = field(repr=False)
    study: object = field(repr=False)
    levels: tuple[float, float]
    start: float
    calibration: str = ""


@dataclass(frozen=True)
class FileCalibration:
    """The ``[calibration]`` keys of a model file that the tuning's plant takes (see the module docstring).

    Attributes
    ----------
    command_gain : float
        Delivered over commanded pressure (> 0).
    load_kg : float or None
        A muscle's load during the fit logs, kg (None: the file has none).
    offset_m : float
        Measured minus model position, m (ignored by the tuning: a sensor zero).
    """

    command_gain: float = 1.0
    load_kg: float | None = None
    offset_m: float = 0.0


_CALIBRATED: dict = {}
"""The preset classes with a ``calibration`` field (a :class:`FileCalibration`), by base class (made on first use:
this module does not import the models at import time)."""


def _with_calibration(preset, cal: FileCalibration):
    """``preset`` (a RigPreset or JointPreset, still an instance of its class) carrying ``cal``."""
    base = type(preset)
    cls = _CALIBRATED.get(base)
    if cls is None:
        cls = dataclasses.make_dataclass(f"Calibrated{base.__name__}",
                                         [("calibration", FileCalibration, field(default=FileCalibration()))],
                                         bases=(base,), frozen=True, namespace={"__module__": __name__})
        cls.__doc__ = f"A {base.__name__} read from a file with a [calibration] table (its ``calibration``)."
        _CALIBRATED[base] = cls
    return cls(**{f.name: getattr(preset, f.name) for f in dataclasses.fields(preset)}, calibration=cal)


def _file_calibration(doc: dict, source: str) -> FileCalibration | None:
    """The checked ``[calibration]`` of a file's TOML ``doc`` (None without the table)."""
    from ..analysis.calibration import check_calibration

    if "calibration" not in doc:
        return None
    table = doc["calibration"]
    cal = check_calibration(table, source)
    return FileCalibration(cal["command_gain"], cal["load_kg"] if "load_kg" in table else None, cal["offset_m"])


def load_spec(*, preset: str | None = None, file=None):
    """A muscle (:class:`~mckibben.models.presets.RigPreset`) or joint
    (:class:`~mckibben.models.joint_presets.JointPreset`) from a preset name or a TOML file.

    A file is a joint file if it has a ``[joint]`` table, else a muscle or rig file. A file with a
    ``[calibration]`` table (checked: see :func:`~mckibben.analysis.calibration.parameters.check_calibration`)
    gives the preset with a ``calibration`` field (a :class:`FileCalibration`; still an instance of its class),
    which :func:`tune_plant` folds in.
    """
    from ..models.joint_presets import JOINT_PRESET_NAMES, file_kind, load_joint_file, load_joint_preset
    from ..models.presets import PRESET_NAMES, load_file, load_preset, read_toml_text

    if (preset is None) == (file is None):
        raise ParameterError("give exactly one of `preset` and `file`; got " + ("both" if file else "neither"))
    if preset is not None:
        validate_choice("preset", preset, PRESET_NAMES + JOINT_PRESET_NAMES)
        return load_joint_preset(preset) if preset in JOINT_PRESET_NAMES else load_preset(preset)
    text, source = read_toml_text(file, "preset file")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{source}: not valid TOML ({exc})") from None
    preset = load_joint_file(file) if file_kind(doc, source) == "joint" else load_file(file)
    return _calibrated(preset, doc, source)


def _calibrated(preset, doc: dict, source: str):
    """``preset`` with the ``calibration`` of its file's parsed ``doc`` folded in (unchanged without one)."""
    cal = _file_calibration(doc, source)
    return preset if cal is None else _with_calibration(preset, cal)


def tune_plant(spec, load_kg: float | None = None) -> TunePlant:
    """The :class:`TunePlant` of a loaded preset (``spec``: from :func:`load_spec`) at ``load_kg``.

    Muscle: ``load_kg`` on the chain (None: the file's ``[calibration] load_kg``, else its tuning load, else
    1 kg); joint: a mass at the link's load arm (None: the file's). A file's ``[calibration] command_gain`` is
    folded into the plant (see the module docstring).
    """
    from ..analysis.calibration import ModelSpec
    from ..models.joint_presets import JointPreset
    from ..models.presets import RigPreset

    if isinstance(spec, ModelSpec):  # what calibrate hands back (its .spec), as load_spec reads its file
        spec = _calibrated(spec.preset(), spec.document(), spec.source)
    cal = getattr(spec, "calibration", None) or FileCalibration()
    said = [f"[calibration] offset_m {cal.offset_m:g} m ignored (a sensor zero)"] if cal.offset_m else []
    if isinstance(spec, JointPreset):
        plant, folded = _fold_joint(spec, spec.plant(load_kg=load_kg), cal.command_gain)
        study = _study(spec.name, "joint", "rad", JOINT_STROKE_RAD, plant)
        return TunePlant(spec.source, "joint", "rad", load_kg, plant, study, JOINT_LEVELS_RAD,
                         float(plant.rest_position), "; ".join([*folded, *said]))
    if not isinstance(spec, RigPreset):
        raise ParameterError(f"`spec` must be a RigPreset, a JointPreset (see load_spec) or a ModelSpec; got "
                             f"{type(spec).__name__}")
    if load_kg is None and cal.load_kg is not None:
        load_kg = cal.load_kg
        said.insert(0, f"load {load_kg:g} kg: the file's [calibration] load_kg (no load_kg given)")
    load = (spec.tuning_load_kg if spec.tuning_load_kg is not None else 1.0) if load_kg is None else load_kg
    plant = spec.plant(validate_interval("load_kg", load, 0.0, math.inf, unit="kg", open_hi=True))
    plant, folded = _fold_twin(plant, cal.command_gain)
    levels = spec.tuning_step or tuple(f * plant.x_max for f in MUSCLE_LEVELS)
    study = _study(spec.name, "twin", "m", plant.x_max, plant)
    return TunePlant(spec.source, "muscle", "m", float(load), plant, study, tuple(levels), 0.0,
                     "; ".join([*folded, *said]))


def _fold_twin(plant, gain: float):
    """``(plant, said)``: the rig twin whose converter delivers ``gain`` times the commanded pressure (its full
    scale times ``gain``; the sleeve friction keeps its reference pressure)."""
    if gain == 1.0:
        return plant, []
    conv = plant.pneumatics.converter
    new = dataclasses.replace(conv, p_max_bar=gain * conv.p_max_bar)
    plant = dataclasses.replace(plant, pneumatics=dataclasses.replace(plant.pneumatics, converter=new))
    return plant, [f"[calibration] command_gain {gain:g} folded in: the converter's full scale "
                   f"{conv.p_max_bar:g} -> {new.p_max_bar:.4g} bar delivered"]


def _fold_joint(spec, plant, gain: float):
    """``(plant, said)``: the joint whose two pressure commands are ``gain`` times the file's (``P0`` and the span
    scaled; the delivered pressures still clip at ``max_bar``)."""
    if gain == 1.0:
        return plant, []
    p0, span = gain * plant.p0, gain * plant.dp_span
    if p0 > plant.p_max:
        raise PresetError(f"{spec.source}: `[calibration] command_gain` {gain:g} delivers P0 = "
                          f"{p0 / _bar():.4g} bar, beyond max_bar {plant.p_max / _bar():g} bar: the joint cannot "
                          "be tuned at this gain")
    plant = dataclasses.replace(plant, p0=p0, span=span)
    return plant, [f"[calibration] command_gain {gain:g} folded in: P0 {p0 / gain / _bar():g} -> {p0 / _bar():.4g} "
                   f"bar and the span {span / gain / _bar():g} -> {span / _bar():.4g} bar delivered (still clipped "
                   f"at max_bar {plant.p_max / _bar():g} bar)"]


def _bar() -> float:
    from ..models.mckibben import BAR

    return BAR


def _study(name: str, kind: str, unit: str, stroke: float, plant):
    """The comparison's view of ``plant`` (no lag on the command: the twins model their pneumatics)."""
    return _cmp.StudyPlant(name, kind, unit, float(stroke), 0.0, (), (0.0, 0.0), 0.0, plant.default_period, 0.0,
                           ("steps",), 0.0, lambda fl, ff: plant)


def default_reference(tp: TunePlant):
    """``(reference, t_end s)``: up and down steps between ``tp.levels`` (see the module docstring)."""
    from ..control.reference import StepSequence

    lo, hi = tp.levels
    if tp.kind == "joint":
        a, b = tp.plant.joint.theta_range
        if not (a < lo < b and a < hi < b):
            raise ParameterError(f"the joint's range [{a:g}, {b:g}] rad does not hold the default levels "
                                 f"{tp.levels} rad; give a `reference`")
    return StepSequence((0.0, HOLD_S, HOLD_S + STEP_S), (lo, hi, lo)), HOLD_S + 2.0 * STEP_S


def _reference(tp: TunePlant, reference, t_end):
    """The reference (object or ``simulate``-style text) and horizon of a tuning; a step reference only."""
    from ..control.reference import Step, StepSequence, check_horizon, parse_reference

    if reference is None:
        ref, default_end = default_reference(tp)
    else:
        ref = parse_reference(reference) if isinstance(reference, str) else reference
        if not isinstance(ref, (Step, StepSequence)):
            raise ParameterError(f"`reference` must be a step or a sequence of steps (tuning measures step "
                                 f"segments); got {getattr(ref, 'spec', ref)!r}")
        last = ref.times[-1] if isinstance(ref, StepSequence) else ref.t0
        default_end = last + STEP_S
    given = t_end is not None
    t_end = validate_positive("t_end", t_end, "s") if given else default_end
    if not t_end <= MAX_T_END_S:
        why = "" if given else f" (the reference's last change plus {STEP_S:g} s)"
        raise ParameterError(f"`t_end` must be <= {MAX_T_END_S:g} s (every candidate is simulated over it at "
                             f"{_cmp.DT * 1e3:g} ms); got {t_end:g} s{why}")
    check_horizon(ref, t_end=t_end)
    return ref, float(t_end)


def _check_size(budget: int, t_end: float) -> None:
    """Refuse a budget whose first stage (half its runs, one batch call) would hold too many samples."""
    runs, samples = budget // 2, int(round(t_end / _cmp.DT)) + 1
    if runs * samples > MAX_RUN_SAMPLES:
        raise ParameterError(f"`budget` {budget} over {t_end:g} s would hold {runs} runs x {samples} samples at "
                             f"once (> {MAX_RUN_SAMPLES:.0e}): lower `budget` or `t_end`")


def _check_steps(tp: TunePlant, ref, t_end: float) -> None:
    """Refuse a reference without a step segment (from the start ``tp.start`` for the first)."""
    from ..analysis.metrics import LEVEL_TOLERANCE_M, segment_bounds

    r = ref.value(np.arange(0.0, t_end + 0.5 * _cmp.DT, _cmp.DT))
    before = [tp.start] + [float(r[k0 - 1]) for k0, _, _ in segment_bounds(r)[0]][1:]
    if not any(abs(float(r[k0]) - b) > LEVEL_TOLERANCE_M for (k0, _, _), b in zip(segment_bounds(r)[0], before)):
        raise ParameterError(f"`reference` {ref.spec!r} has no step from the start ({tp.start:g} {tp.unit}) or "
                             "between its levels: nothing to tune for")


# ------------------------------------------------------------------ one candidate
def tuned_controller(tp: TunePlant, controller: str, gains: dict, margin: float = 1.0):
    """The controller a tuning runs: ``gains`` (SI; loop gains times ``margin``), conditional integration,
    no lag of its own, the plant's period, the PID's fixed derivative filter
    (:func:`mckibben.experiments.compare.make_contender`)."""
    return _cmp.make_contender(controller, _cmp.margin_gains(controller, gains, margin), tp.study)


def _batch(tp: TunePlant, controllers, ref, t_end: float):
    from ..sim.batch import simulate_batch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return simulate_batch([tp.plant] * len(controllers), controllers, reference=ref, t_end=t_end, dt=_cmp.DT,
                              x0=tp.start, traces=("x",))


def _segments(t: np.ndarray, x: np.ndarray, x_ref: np.ndarray) -> list[dict]:
    """Per step segment: from/to (m or rad), overshoot %, t95 s, steady error, IAE (m s or rad s)."""
    from ..analysis.metrics import segment_metrics
    from ..analysis.performance import segment_iae

    segs = segment_metrics(SimpleNamespace(t=t, x=x, x_ref=x_ref))
    iaes = segment_iae(t, x, x_ref)
    return [dict(segment=s.index, t_start_s=s.t_start_s, t_end_s=s.t_end_s, x_from=s.x_from_m, x_to=s.x_to_m,
                 overshoot_pct=s.overshoot_pct, t95_s=s.t95_s, steady_error=s.steady_state_error_m,
                 iae=float(iaes[s.index]), settled=s.settled)
            for s in segs.segments if not s.zero_size]


def _objectives(segs: list[dict]) -> tuple[float, float, float]:
    """``(iae J s, t95 J s, worst overshoot %)`` of a run's step segments (inf where not defined)."""
    j_iae = sum(s["iae"] / abs(s["x_to"] - s["x_from"]) for s in segs)
    t95 = [s["t95_s"] for s in segs]
    j_t95 = math.inf if any(v is None for v in t95) else max(t95)
    return float(j_iae) if math.isfinite(j_iae) else math.inf, float(j_t95), max(s["overshoot_pct"] for s in segs)


def _run_ok(res, i: int, x_ref: np.ndarray) -> str:
    """'' if run ``i`` of a batch neither diverged nor hunts, else why."""
    from ..analysis.hunting import detect_hunting

    x = res.traces["x"][i]
    if bool(res.table["diverged"][i]) or not np.all(np.isfinite(x)):
        return "diverged"
    return "hunts" if detect_hunting(res.t, x, x_ref).hunting else ""


def _levels(ref, t: np.ndarray) -> tuple[float, ...]:
    from ..analysis.metrics import segment_bounds

    r = ref.value(t)
    return tuple(sorted({float(r[k0]) for k0, _, _ in segment_bounds(r)[0]}))


def _linear_ok(tp: TunePlant, ctl, levels) -> str:
    """'' if the joint's exact linearisation with ``ctl`` is stable at every level that can be linearised
    (always '' on the rig twin: no linearisation there), else where it is not."""
    if tp.kind != "joint":
        return ""
    from ..analysis.joint_stability import linearise_joint

    for theta in levels:
        try:
            lin = linearise_joint(tp.plant, theta, k_i=tp.plant.joint_gain(ctl.k_i), controller=ctl)
        except ParameterError:
            continue
        if not lin.stable:
            return f"margin gains linearly unstable at {theta:g} rad"
    return ""


def evaluate_gains(tp: TunePlant, controller: str, gains_list, ref, t_end: float, *, margin: float = _cmp.MARGIN,
                   max_overshoot: float = 0.01) -> list[dict]:
    """Every candidate's run and margin run (one batch call), measured: a dict per candidate.

    Keys: ``gains``; ``segments`` (see :func:`tune_offline`; empty if the run diverged); ``iae_s`` and
    ``t95_s``, the two objectives, s (inf where undefined); ``overshoot_pct``, the worst, %; ``refused``:
    '' if the candidate is admissible (its run and its margin run neither diverge nor hunt, the overshoot
    is within ``max_overshoot`` and the response reaches its 95 % band (a t95) on every segment, and on
    the joint its margin gains are linearly stable), else why not.
    """
    ctls = [tuned_controller(tp, controller, g) for g in gains_list]
    ctls += [tuned_controller(tp, controller, g, margin) for g in gains_list]
    res = _batch(tp, ctls, ref, t_end)
    x_ref = ref.value(res.t)
    levels = _levels(ref, res.t)
    m, out = len(gains_list), []
    for i, g in enumerate(gains_list):
        row = dict(gains=dict(g), segments=[], iae_s=math.inf, t95_s=math.inf, overshoot_pct=math.nan)
        nominal = _run_ok(res, i, x_ref)
        if nominal != "diverged":
            row["segments"] = _segments(res.t, res.traces["x"][i], x_ref)
            row["iae_s"], row["t95_s"], row["overshoot_pct"] = _objectives(row["segments"])
        row["refused"] = _refusal(row, nominal, _run_ok(res, m + i, x_ref), max_overshoot,
                                  lambda: _linear_ok(tp, ctls[m + i], levels))
        out.append(row)
    return out


def _refusal(row: dict, nominal: str, at_margin: str, max_overshoot: float, linear) -> str:
    """Why a measured candidate is refused ('' if it is not); ``linear()`` runs the linear test last."""
    if nominal:
        return f"its run {nominal}"
    if at_margin:
        return f"its margin run {at_margin}"
    if row["overshoot_pct"] > 100.0 * max_overshoot:
        return f"overshoot {row['overshoot_pct']:.3g} % > {100.0 * max_overshoot:g} %"
    late = [s["segment"] for s in row["segments"] if s["t95_s"] is None]
    if late:
        return f"segment {late[0]} never stays within its 95 % band"
    return linear()


# ------------------------------------------------------------------ the tuning
@dataclass(frozen=True)
class OfflineTuning:
    """Gains chosen on a twin, and the run they predict.

    Attributes
    ----------
    controller : str
        ``"integral"``, ``"pi"`` or ``"pid"``.
    gains : dict or None
        The tuned gains by field name, SI with positions in the plant's unit (``k_i`` 1/(m s) or 1/(rad s),
        ``k_p`` 1/m, ``k_d`` s/m); None if no candidate was admissible within the budget.
    fixed : dict
        The other fields the gains were tuned with: ``lag`` (s), ``t_f`` (s, the PID's), ``anti_windup``,
        ``period`` (s).
    objective : str
        ``"iae"`` or ``"t95"``.
    objective_value : float
        ``J`` of the predicted run, s (inf if no gains).
    segments : tuple of dict
        The predicted run's step segments: ``segment``, ``t_start_s``, ``t_end_s``, ``x_from``, ``x_to``
        (m or rad), ``overshoot_pct`` (%), ``t95_s`` (s or None), ``steady_error`` (m or rad), ``iae``
        (m s or rad s), ``settled``.
    simulations, admissible, candidates : int
        Batch runs used, candidates that passed every test, candidates tried.
    margin : float
        The gain margin: the loop gains times it passed the tests of the module docstring.
    bound : dict or None
        The exact linear bound where the library has one (the joint): ``gain``, ``value``, ``unit``,
        ``per_level`` ([level, bound] pairs), ``ratio`` (tuned / bound), ``method``; None on the rig twin.
    bound_note : str
        Which bound and margin were used, in words.
    source, kind, unit, load_kg, reference, t_end, max_overshoot, budget, seed, note
        The settings (``reference``: its one-line spec; ``t_end`` s; ``max_overshoot`` a fraction).
    calibration : str
        What of the file's ``[calibration]`` the plant took (:attr:`TunePlant.calibration`); '' if nothing.
    """

    controller: str
    gains: dict | None
    fixed: dict
    objective: str
    objective_value: float
    segments: tuple
    simulations: int
    admissible: int
    candidates: int
    margin: float
    bound: dict | None
    bound_note: str
    source: str
    kind: str
    unit: str
    load_kg: float | None
    reference: str
    t_end: float
    max_overshoot: float
    budget: int
    seed: int
    note: str = ""
    calibration: str = ""
    tried: tuple = field(default=(), repr=False, compare=False)

    def as_dict(self) -> dict:
        """Plain-Python dictionary (JSON-ready but for infinities), without the candidates tried."""
        d = dataclasses.asdict(self)
        d.pop("tried")
        d["segments"] = [dict(s) for s in self.segments]
        return d


def _objective_of(row: dict, objective: str) -> float:
    return row["iae_s"] if objective == "iae" else row["t95_s"]


def _check_settings(controller, objective, max_overshoot, budget, seed, margin):
    validate_choice("controller", controller, CONTROLLERS)
    validate_choice("objective", objective, OBJECTIVES)
    max_overshoot = validate_interval("max_overshoot", max_overshoot, 0.0, 1.0, unit="(a fraction of the step)")
    margin = validate_finite("margin", margin)
    if margin < 1.0:
        raise ParameterError(f"`margin` must be >= 1 (the factor on the loop gains of the margin run); got {margin:g}")
    return max_overshoot, _cmp.check_budget(budget), _cmp.check_seed(seed), margin


def tune_offline(spec, *, controller: str = "integral", objective: str = "iae", max_overshoot: float = 0.01,
                 load_kg: float | None = None, reference=None, t_end: float | None = None,
                 budget: int = DEFAULT_BUDGET, seed: int = 0, margin: float = _cmp.MARGIN) -> OfflineTuning:
    """Choose the gains of ``controller`` on a twin (see the module docstring for the rules).

    Parameters
    ----------
    spec : RigPreset, JointPreset, ModelSpec or TunePlant
        The plant (:func:`load_spec` reads a preset or a file; a :class:`TunePlant` carries its load).
    controller : {"integral", "pi", "pid"}
    objective : {"iae", "t95"}
    max_overshoot : float
        Largest overshoot on any step segment, a fraction of the step (0.01: 1 %).
    load_kg : float, optional
        Muscle: load on the chain, kg (the file's ``[calibration] load_kg``, else its tuning load, else 1);
        joint: a mass at the load arm, kg.
    reference : reference object or str, optional
        A step or steps (``simulate``'s ``--reference`` syntax, m or rad); default: :func:`default_reference`.
    t_end : float, optional
        Horizon, s (default: the last change plus :data:`STEP_S`).
    budget : int
        Simulations (even, >= 8; two per candidate).
    seed : int
        Seed of the optimiser (with the plant's name and the controller).
    margin : float
        Factor (>= 1) on the loop gains of the margin run and the linear test.

    Returns
    -------
    OfflineTuning

    References
    ----------
    Tondu 2014, Eq. (7), Section 2.3.
    """
    max_overshoot, budget, seed, margin = _check_settings(controller, objective, max_overshoot, budget, seed, margin)
    tp = spec if isinstance(spec, TunePlant) else tune_plant(spec, load_kg)
    ref, t_end = _reference(tp, reference, t_end)
    _check_size(budget, t_end)
    _check_steps(tp, ref, t_end)
    names, lo, hi, log = _cmp.search_space(controller, tp.study)
    rng = np.random.default_rng([seed, zlib.crc32(tp.study.name.encode()), CONTROLLERS.index(controller)])
    rows: list[dict] = []

    def score(gains):
        new = evaluate_gains(tp, controller, gains, ref, t_end, margin=margin, max_overshoot=max_overshoot)
        rows.extend(new)
        J = np.array([_objective_of(r, objective) for r in new])
        return J, np.array([not r["refused"] for r in new]) & np.isfinite(J)

    found = _cmp.search_box(names, lo, hi, log, score, budget=budget, rng=rng)
    best = next((r for r in rows if r["gains"] == found.gains), None)
    bound, bound_note = _bound(tp, controller, found.gains, ref, t_end, margin)
    ctl = tuned_controller(tp, controller, found.gains or {n: float(v) for n, v in zip(names, lo)})
    return OfflineTuning(
        controller=controller, gains=found.gains, fixed=_fixed(ctl), objective=objective,
        objective_value=found.objective, segments=tuple(best["segments"]) if best else (),
        simulations=found.simulations, admissible=found.admissible, candidates=len(rows), margin=margin,
        bound=bound, bound_note=bound_note, source=tp.source, kind=tp.kind, unit=tp.unit, load_kg=tp.load_kg,
        reference=ref.spec, t_end=t_end, max_overshoot=max_overshoot, budget=budget, seed=seed,
        note="" if best else "no admissible gains within the budget", calibration=tp.calibration,
        tried=tuple(rows))


def _fixed(ctl) -> dict:
    """The fields of ``ctl`` the tuning holds: lag (s), t_f (s, PID), anti_windup, period (s)."""
    out = {k: float(getattr(ctl, k)) for k in _FIXED if hasattr(ctl, k)}
    return {**out, "anti_windup": bool(ctl.anti_windup), "period": float(ctl.period)}


def _bound(tp: TunePlant, controller: str, gains: dict | None, ref, t_end: float, margin: float):
    """``(bound dict or None, note)``: the joint's exact linear bound of ``k_i`` at the tuned gains."""
    simulated = f"the run with the loop gains x {margin:g} neither diverges nor hunts (simulated)"
    if tp.kind != "joint":
        return None, ("no exact linear bound: the library linearises the Section 2 model (MusclePlant), not the "
                      f"rig twin; margin: {simulated}")
    what = "k_i" if controller == "integral" else "k_i with the other gains as tuned"
    note = (f"exact linear bound of {what} (analysis.joint_stability.ki_max_linear, sampled at "
            f"{tp.plant.default_period:g} s), the smallest over the reference's levels; margin: every loop gain "
            f"x {margin:g} is linearly stable at every level, and {simulated}")
    if gains is None:
        return None, note
    from ..analysis.joint_stability import ki_max_linear

    ctl = tuned_controller(tp, controller, gains)
    per = []
    for theta in _levels(ref, np.arange(0.0, t_end + 0.5 * _cmp.DT, _cmp.DT)):
        try:
            per.append([theta, tp.plant.controller_gain(ki_max_linear(tp.plant, theta, controller=ctl))])
        except ParameterError:
            continue
    if not per:
        return None, note + " (no level could be linearised)"
    value = min(v for _, v in per)
    return dict(gain="k_i", value=value, unit="1/(rad s)", per_level=per, ratio=gains["k_i"] / value,
                method="exact linearisation, sampled"), note


# ------------------------------------------------------------------ the gains file
_CONTROLLER_KEYS = {"name": str, "plant": str, "anti_windup": bool, "period_s": float}
"""Keys of a gains file's ``[controller]`` table and their TOML types."""
_NOT_GAINS = ("period", "anti_windup", "lag_on", "policy")
"""Controller fields a gains file's ``[gains]`` may not set (``period_s`` and ``anti_windup`` are in
``[controller]``; ``lag_on`` is not numeric; a policy is a weights file)."""


def unit_of(name: str, unit: str) -> str:
    """The unit of the controller field ``name`` with positions in ``unit`` (m or rad); '' if none."""
    return _UNITS.get(name, "").format(u=unit)


def _version() -> str:
    """The installed package's version, or ``"(not installed)"``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mckibben")
    except PackageNotFoundError:
        return "(not installed)"


def _comment_lines(t: OfflineTuning, date: str) -> list[str]:
    load = "" if t.load_kg is None else f", load {t.load_kg:g} kg"
    what = "sum over the step segments of IAE / |step|" if t.objective == "iae" else "the slowest segment's t95"
    lines = [f"# Gains of the {t.controller} law tuned offline by `mckibben tune` (mckibben {_version()})",
             f"# on {t.source}{load}, {date}.",
             f"# Objective: {t.objective} = {t.objective_value:.6g} s ({what}); overshoot <= "
             f"{100 * t.max_overshoot:g} % on every step segment.",
             f"# Bound and margin: {t.bound_note}."]
    if t.calibration:
        lines.append(f"# The file's calibration: {t.calibration}.")
    if t.bound is not None:
        lines.append(f"# Linear bound of k_i: {t.bound['value']:.6g} {t.bound['unit']} (tuned k_i = "
                     f"{t.bound['ratio']:.3g} of it).")
    lines += [f"# Reference: {t.reference}, horizon {t.t_end:g} s; {t.simulations} simulations, "
              f"{t.admissible} of {t.candidates} candidates admissible.",
              f"# Predicted step segments ({t.unit}, s; IAE in {t.unit} s):"]
    for s in t.segments:
        t95 = "never" if s["t95_s"] is None else f"{s['t95_s']:.3g} s"
        lines.append(f"#   {s['segment']}: {s['x_from']:.4g} -> {s['x_to']:.4g} {t.unit}, overshoot "
                     f"{s['overshoot_pct']:.3g} %, t95 {t95}, steady error {s['steady_error']:.3g} {t.unit}, "
                     f"IAE {s['iae']:.4g} {t.unit} s")
    return lines


def gains_toml(t: OfflineTuning, *, date: str | None = None) -> str:
    """The gains file of a tuning (TOML): ``[controller]`` name, plant, anti_windup, period_s; ``[gains]``
    the tuned gains and the fixed lag (and the PID's t_f), SI, each with its unit in a comment; the
    objective, the bound, the predicted metrics, the source and the date (UTC) in comments."""
    import datetime

    if t.gains is None:
        raise ParameterError(f"the tuning has no gains to write ({t.note}); widen the budget or the constraint")
    date = date or datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    lines = _comment_lines(t, date) + [
        "", "[controller]", f'name = "{t.controller}"',
        f'plant = "{t.kind}"              # positions in {t.unit}',
        f"anti_windup = {'true' if t.fixed['anti_windup'] else 'false'}          # conditional integration",
        f"period_s = {t.fixed['period']!r}            # the controller period the gains were tuned at, s",
        "", "[gains]"]
    values = {**t.gains, **{k: t.fixed[k] for k in _FIXED if k in t.fixed}}
    for name, value in values.items():
        lines.append(f"{name} = {float(value)!r}    # {unit_of(name, t.unit) or 'no unit'}")
    return "\n".join(lines) + "\n"


def write_gains(t: OfflineTuning, path, *, date: str | None = None, name: str = "path") -> Path:
    """Write :func:`gains_toml` to ``path`` (its folders created); returns the path.

    Raises
    ------
    OutputError
        ``path`` (called ``name`` in the message) is a folder or cannot be written.
    """
    from .._io import output_file
    from ..errors import OutputError

    path = output_file(path, name=name)
    try:
        path.write_text(gains_toml(t, date=date), encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"`{name}` cannot be written: {str(path)!r} ({exc.strerror or exc})") from None
    return path


@dataclass(frozen=True)
class GainsFile:
    """A gains file, read and checked (:func:`read_gains`).

    ``name``: the controller; ``plant``: ``"muscle"``, ``"joint"`` or None (not said); ``period``: the
    period the gains were tuned at, s (None: not said); ``params``: the controller's fields, SI
    (``anti_windup`` included where the file says it), for ``make_controller(name, **params, period=...)``.
    """

    name: str
    plant: str | None
    period: float | None
    params: dict
    source: str

    def controller(self, period: float):
        """The controller at ``period`` (s)."""
        from ..control.registry import make_controller

        return make_controller(self.name, **self.params, period=period)


def _gains_doc(path) -> tuple[dict, str]:
    from ..models.presets import read_toml_text

    text, source = read_toml_text(path, "gains file")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: `--gains` file is not valid TOML ({exc})") from None
    unknown = sorted(set(doc) - {"controller", "gains"})
    if unknown or not isinstance(doc.get("controller"), dict) or not isinstance(doc.get("gains"), dict):
        raise ParameterError(f"{source}: a gains file must hold exactly the tables [controller] and [gains]; got "
                             f"{', '.join(sorted(doc)) or 'none'}")
    return doc, source


def _controller_table(table: dict, source: str) -> dict:
    from ..control.registry import controller_names

    for key, value in table.items():
        kind = _CONTROLLER_KEYS.get(key)
        if kind is None:
            raise ParameterError(f"{source}: `[controller] {key}` is not a key of a gains file "
                                 f"(allowed: {', '.join(_CONTROLLER_KEYS)})")
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number if kind is float else isinstance(value, kind)):
            raise ParameterError(f"{source}: `[controller] {key}` must be a {kind.__name__}; got {value!r}")
    names = tuple(n for n in controller_names() if n != "policy")
    if table.get("name") not in names:
        raise ParameterError(f"{source}: `[controller] name` must be one of {', '.join(names)}; "
                             f"got {table.get('name')!r}")
    if "plant" in table:
        validate_choice(f"{source}: [controller] plant", table["plant"], ("muscle", "joint"))
    if "period_s" in table:
        validate_positive(f"{source}: [controller] period_s", table["period_s"], "s")
    return table


def read_gains(path) -> GainsFile:
    """Read a gains file (:func:`gains_toml`'s layout) and check it against its controller's fields.

    Raises
    ------
    ParameterError
        One line naming the file: not TOML, a table or key that is not the layout's, a controller that
        is not in the registry (or the policy), a field the controller does not have, a tuned gain missing
        (:func:`~mckibben.experiments.compare.gain_names`), a value that is not a finite number, or one its
        class refuses.
    """
    from ..control.registry import controller_class, make_controller

    doc, source = _gains_doc(path)
    head = _controller_table(doc["controller"], source)
    cls = controller_class(head["name"])
    allowed = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in _NOT_GAINS]
    params = {}
    for key, value in doc["gains"].items():
        if key not in allowed:
            raise ParameterError(f"{source}: `[gains] {key}` is not a field of the {head['name']} controller "
                                 f"(its gains: {', '.join(allowed)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{source}: `[gains] {key}` must be a finite number; got {value!r}")
        params[key] = float(value)
    missing = [n for n in _cmp.gain_names(head["name"]) if n not in params]
    if missing:
        raise ParameterError(f"{source}: `[gains]` must set every gain of the {head['name']} controller "
                             f"({', '.join(_cmp.gain_names(head['name']))}); missing {', '.join(missing)}")
    if "anti_windup" in head:
        params["anti_windup"] = head["anti_windup"]
    period = head.get("period_s")
    try:
        make_controller(head["name"], **params, period=1.0 if period is None else float(period))
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    return GainsFile(head["name"], head.get("plant"), None if period is None else float(period), params, source)
