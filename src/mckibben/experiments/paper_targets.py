"""The twin fitted to the figures the paper reports, instead of a log (issue 15, section 3).

:data:`PAPER_TARGETS` holds, per prototype, what Section 3.2 reports: the 95 %
response times of Fig. 6 (rayon, long and short steps, "from about 1 s for a
weak load to about 2 s for a high load") and Figs. 7-8 (plastic, metal, "about
1 s"), the largest tracking error of Fig. 9a (rayon at 0.1 Hz, "a little less
than 1 cm", independent of the load), the error ranges of Fig. 10c (plastic and
metal at 0.2 Hz) and the "quasi-absence of overshooting"; and Table 1's force at
5 bar and maximum contraction, which hold the geometry where a fit frees it. Each is measured on
the twin with the scenarios of ``mckibben reproduce``
(:mod:`mckibben.experiments.section3`: the same references, horizons and loads,
the same metric functions). The step gain is the preset's ``k_i``, tuned once at
the light load (:func:`mckibben.experiments.twin.tune_gain`) and held fixed
while the parameters move, as the paper holds its one gain; the tracking gain
is the paper's ratio to it where it prints one (rayon: 0.015 / 0.0075 = 2),
else the factor reproduce's rule picks on the start model
(:data:`~mckibben.experiments.section3.SINE_GAIN_FACTORS`), then held fixed.

:func:`fit_targets` is weighted least squares on the residuals
``(model - paper) / tolerance``, in the scaled coordinates, bounds, starts and
pinning rules of :mod:`mckibben.analysis.calibration.fit`. The tolerance plays
the part of a measurement's noise: a parameter's 95 % interval is how far it
may move before the targets move by about their tolerances (``(J^T J)^-1``,
no rescaling by the residual: the paper's numbers are what they are), and a
parameter the targets do not pin is named. Every scenario of all the parameter
sets of one step of the search (one set, or the finite-difference sets of a
Jacobian) runs in one :func:`~mckibben.sim.batch.simulate_batch` call: a call
shares one reference, so an evaluation makes one call per scenario.

Left out: the steady-state accuracy (Fig. 6b, 6d: about 0.5 mm; Fig. 8b:
0.1 mm). With the twin's clean encoder and pressure the integral ends a
settled step within micrometres (Fig. 6, 1 to 5 kg: 2 to 10 um); what the
heavy loads' long step still holds in its last second (32 to 239 um at 7.5 to
15 kg) is its unfinished rise, which the t95 targets measure. The paper's
fraction of a millimetre is a matter of the rig's sensor and leaks, which no
parameter of :data:`~mckibben.analysis.calibration.PARAMETERS` models.

References
----------
Tondu 2014, Section 3.2, Figs. 6-10; Eq. (1)-(6) (the model fitted); scipy.optimize.least_squares.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .._validate import validate_choice
from ..errors import ParameterError, SimulationWarning
from .twin import OVERSHOOT_LIMIT_PCT

__all__ = ["Scenario", "Target", "SCENARIOS", "PAPER_TARGETS", "DEFAULT_FREE", "ABOUT", "PAPER_TRACKING_FACTOR",
           "CHANGED_FACTOR", "FD_SCALE", "TargetFit", "target_values", "fit_targets"]

ABOUT = 0.3
"""Relative tolerance of the paper's "about X" (30 %, as the report's verdicts read it)."""
ERROR_TOLERANCE_M = 1e-3
"""Tolerance of an error read off Figs. 9a and 10c, m (0.1 cm, as the report's verdicts read it)."""
TABLE1_TOLERANCE = 0.1
"""Relative tolerance of Table 1's force at 5 bar and maximum contraction (our reading: the presets' geometry
computes them within 7 %)."""
TABLE1_PRESSURE_PA = 5e5
"""The pressure of Table 1's maximum force, Pa (5 bar)."""
STEP_PHASES_S = (8.0, 12.0, 10.0)
"""Low, high and low-again phases of a step run, s (:func:`~mckibben.experiments.section3.step_experiment`)."""
SINE_HOLD_S = 8.0
"""Hold at the bottom before tracking, s (:func:`~mckibben.experiments.section3.sine_experiment`)."""
SINE_PERIODS, SINE_ANALYSED = 3, 2
"""Periods tracked, and the last ones analysed (:func:`~mckibben.experiments.section3.sine_experiment`)."""
DT = 1e-3
"""Output step of every run, s (:func:`~mckibben.experiments.twin.run_twin`)."""
PAPER_TRACKING_FACTOR = {"rayon": 0.015 / 0.0075}
"""Tracking gain over step gain where the paper prints both (Section 3.2: rayon 0.015 and 0.0075)."""
DEFAULT_FREE = ("converter_lag", "orifice_conductance", "bladder_stiffness", "friction_fs", "friction_fk_ratio")
"""What :func:`fit_targets` frees without ``free``: the presets' assumptions ([A], [F] in their files) that
set how fast the muscle fills and how the sleeve holds it back; the geometry of Table 1 stays."""
CHANGED_FACTOR = 1.05
"""A parameter that moved by more than this factor (either way) is a changed assumption."""
FD_SCALE = 5.0
"""Finite-difference steps are this many times the log fit's (:data:`~mckibben.analysis.calibration.fit.LOG_STEP`,
:data:`~mckibben.analysis.calibration.fit.LINEAR_STEP`): a t95 is read on the 1 ms grid, and a 1 % step of a
parameter moves it by about a sample."""
DIVERGED_RESIDUAL = 1e3
"""The residual of a target the model cannot measure (its run diverged)."""
_Z95 = 1.959963984540054
"""The normal distribution's 97.5 % quantile."""


@dataclass(frozen=True)
class Scenario:
    """One experiment of Section 3.2 as reproduce runs it.

    Attributes
    ----------
    name : str
    figure : str
    kind : {"step", "sine", "static"}
        Low, high, low again (:data:`STEP_PHASES_S`), or a hold then a sinusoid between the levels; or
        no run: Table 1's numbers from the muscle's geometry.
    levels : (float, float)
        Low and high levels, m (empty for "static").
    loads : tuple of float
        The loads the targets are measured at, kg.
    frequency : float
        Of a sinusoid, Hz.
    """

    name: str
    figure: str
    kind: str
    levels: tuple
    loads: tuple
    frequency: float = 0.0

    @property
    def t_end(self) -> float:
        """The run's horizon, s (0 for "static")."""
        if self.kind == "static":
            return 0.0
        return sum(STEP_PHASES_S) if self.kind == "step" else SINE_HOLD_S + SINE_PERIODS / self.frequency

    def reference(self):
        """The reference of reproduce's run (m)."""
        from ..control.reference import StepSequence
        from .section3 import _sine_reference

        lo, hi = self.levels
        if self.kind == "step":
            t_up = STEP_PHASES_S[0]
            return StepSequence((0.0, t_up, t_up + STEP_PHASES_S[1]), (lo, hi, lo))
        return _sine_reference(lo, hi, self.frequency, SINE_HOLD_S)


@dataclass(frozen=True)
class Target:
    """One figure the paper reports, and how the twin measures it.

    Attributes
    ----------
    name : str
    value, tolerance : float
        The paper's value and how far from it the model is within it, in ``unit``.
    unit : str
        s, % (of the step) or m.
    figure : str
    how : str
        How it is measured.
    scenario : str
        A key of :data:`SCENARIOS` of the prototype.
    measure : {"t95", "overshoot", "max_abs_error", "error_min", "error_max", "f_max", "max_contraction"}
        Of the rise (t95 from the step, s; overshoot, % of the step), or over the analysed periods of a
        sinusoid (``x_d - x``, m), or of the geometry (force at 5 bar and rest length, N; maximum
        contraction ratio, Eq. (1)).
    loads : tuple of float
        The loads it is read at, kg: the largest value over them (the smallest for ``error_min``); empty
        for the geometry's.
    """

    name: str
    value: float
    tolerance: float
    unit: str
    figure: str
    how: str
    scenario: str
    measure: str
    loads: tuple

    def within(self, model: float) -> bool:
        """The model's value lies within the tolerance of the paper's."""
        return bool(math.isfinite(model) and abs(model - self.value) <= self.tolerance)


_RAYON_TRACK_LOADS = (1.0, 2.5, 5.0, 7.5, 10.0, 12.5)
"""Fig. 9a's loads, kg (:func:`~mckibben.experiments.section3.fig9a`)."""
_SMALL_TRACK_LOADS = (0.5, 1.0, 2.0)
"""Fig. 10's loads, kg (:func:`~mckibben.experiments.section3.fig10`)."""


def _scenarios() -> dict:
    long_ = Scenario("long", "Fig. 6a", "step", (0.02, 0.09), (1.0, 15.0))
    short = Scenario("short", "Fig. 6c", "step", (0.04, 0.07), (1.0, 15.0))
    track = Scenario("track", "Fig. 9a", "sine", (0.02, 0.09), _RAYON_TRACK_LOADS, 0.1)
    table1 = Scenario("table1", "Table 1", "static", (), ())
    out = {"rayon": {s.name: s for s in (long_, short, track, table1)}}
    for name, fig in (("plastic", "Fig. 7"), ("metal", "Fig. 8")):
        step = Scenario("step", fig, "step", (0.01, 0.05), (0.2, 2.0))
        out[name] = {"step": step, "track": Scenario("track", "Fig. 10c", "sine", (0.01, 0.05), _SMALL_TRACK_LOADS,
                                                     0.2), "table1": table1}
    return out


SCENARIOS = _scenarios()
"""Per prototype, the scenarios its targets are measured in (levels and loads as reproduce's figures)."""


def _cm(levels) -> str:
    return f"{levels[0] * 100:g} -> {levels[1] * 100:g} cm"


def _t95(scn: Scenario, load: float, value: float) -> Target:
    return Target(f"t95_{scn.name}_{load:g}kg", value, ABOUT * value, "s", scn.figure,
                  f"95 % response time of the rise {_cm(scn.levels)} at {load:g} kg, from the step",
                  scn.name, "t95", (load,))


def _overshoot(scn: Scenario) -> Target:
    return Target(f"overshoot_{scn.name}", 0.0, OVERSHOOT_LIMIT_PCT, "%", scn.figure,
                  f"largest overshoot of the rise {_cm(scn.levels)} over {', '.join(f'{x:g}' for x in scn.loads)} kg, "
                  "% of the step (\"quasi-absence of overshooting\")", scn.name, "overshoot", scn.loads)


def _table1(name: str) -> list[Target]:
    """Table 1's force at 5 bar and maximum contraction: they hold the geometry where a fit frees it."""
    from .twin import TABLE1

    row = TABLE1[name]
    return [Target("table1_f_max", row["f_max_daN"] * 10.0, TABLE1_TOLERANCE * row["f_max_daN"] * 10.0, "N",
                   "Table 1", "force at 5 bar and rest length from the geometry, Eq. (1)", "table1", "f_max", ()),
            Target("table1_max_contraction", row["max_contraction"], TABLE1_TOLERANCE * row["max_contraction"], "",
                   "Table 1", "contraction ratio at zero force from the geometry, Eq. (1)", "table1",
                   "max_contraction", ())]


def _rayon_targets() -> tuple[Target, ...]:
    scn = SCENARIOS["rayon"]
    out = [_t95(scn[s], load, 1.0 if load == 1.0 else 2.0) for s in ("long", "short") for load in (1.0, 15.0)]
    out += [_overshoot(scn["long"]), _overshoot(scn["short"])]
    out += [Target(f"track_error_{load:g}kg", 0.009, ERROR_TOLERANCE_M, "m", "Fig. 9a",
                   f"largest |x_d - x| over the last {SINE_ANALYSED} periods at 0.1 Hz, 2 <-> 9 cm, {load:g} kg "
                   "(\"a little less than 1 cm\", independent of the load)", "track", "max_abs_error", (load,))
            for load in scn["track"].loads]
    return tuple(out + _table1("rayon"))


def _small_targets(name: str, error_range: tuple[float, float]) -> tuple[Target, ...]:
    scn = SCENARIOS[name]
    out = [_t95(scn["step"], load, 1.0) for load in scn["step"].loads] + [_overshoot(scn["step"])]
    loads = scn["track"].loads
    for measure, value, word in (("error_min", error_range[0], "smallest"), ("error_max", error_range[1], "largest")):
        out.append(Target(f"track_{measure}", value, ERROR_TOLERANCE_M, "m", "Fig. 10c",
                          f"{word} x_d - x over the last {SINE_ANALYSED} periods at 0.2 Hz, 1 <-> 5 cm, over "
                          f"{', '.join(f'{x:g}' for x in loads)} kg", "track", measure, loads))
    return tuple(out + _table1(name))


PAPER_TARGETS = {"rayon": _rayon_targets(), "plastic": _small_targets("plastic", (-0.007, 0.004)),
                 "metal": _small_targets("metal", (-0.004, 0.003))}
"""Per prototype, the paper's targets (Tondu 2014, Section 3.2, Figs. 6-10)."""


# ------------------------------------------------------------------ the targets measured on the twin
@dataclass(frozen=True)
class _Run:
    """The arrays of one batch run under the names :func:`~mckibben.analysis.metrics.step_metrics` reads
    (a SimulationResult's); the flags it also copies are not used here."""

    t: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    diverged: bool
    saturated: bool = False
    limit_contact: bool = False
    stick_slip_transitions: int = 0


def _reference_samples(ref, t: np.ndarray) -> np.ndarray:
    """The reference as :func:`~mckibben.sim.engine.simulate` records it, m: at each output interval's left
    end, and just before the horizon for the last sample."""
    return np.asarray(ref.value(np.append(t[:-1], np.nextafter(t[-1], -np.inf))), dtype=float)


def _measures(scn: Scenario, run: _Run) -> dict:
    """The measures of one run: the rise's t95 (s, NaN if not settled) and overshoot (% of the step) as
    :func:`~mckibben.experiments.section3.step_run` takes them; the error range and largest ``|x_d - x|`` (m)
    over the analysed periods as :func:`~mckibben.experiments.section3.sine_experiment` does."""
    from ..analysis.metrics import step_metrics

    lo, hi = scn.levels
    if scn.kind == "step":
        t_up, t_down = STEP_PHASES_S[0], STEP_PHASES_S[0] + STEP_PHASES_S[1]
        sel = run.t <= t_down + 1e-12
        m = step_metrics(_Run(run.t[sel], run.x[sel], run.x_ref[sel], run.diverged), x_target=hi, x_start=lo,
                         t_step=t_up)
        return {"t95": math.nan if m.t95_s is None else m.t95_s, "overshoot": m.overshoot_pct}
    e = (run.x_ref - run.x)[run.t >= scn.t_end - SINE_ANALYSED / scn.frequency]
    if not np.all(np.isfinite(e)):
        return {"error_min": math.nan, "error_max": math.nan, "max_abs_error": math.nan}
    return {"error_min": float(e.min()), "error_max": float(e.max()), "max_abs_error": float(np.max(np.abs(e)))}


def _reduce(tg: Target, values: list[float]) -> float:
    if not all(math.isfinite(v) for v in values):
        return math.nan
    return min(values) if tg.measure == "error_min" else max(values)


class _Evaluator:
    """The targets of one prototype on many parameter sets: one batch call per scenario for all of them."""

    def __init__(self, preset: str, start, targets: tuple, tracking_factor: float | None = None) -> None:
        self.preset, self.start, self.targets = preset, start, targets
        self.simulations, self.calls = 0, 0
        self.scenarios = self._needed()
        self.factor = None
        if any(s.kind == "sine" for s in self.scenarios.values()):
            self.factor = self._tracking_factor() if tracking_factor is None else float(tracking_factor)

    def _needed(self) -> dict:
        """The scenarios the targets need, each with only the loads they read."""
        loads: dict[str, set] = {}
        for tg in self.targets:
            loads.setdefault(tg.scenario, set()).update(tg.loads)
        return {name: dataclasses.replace(scn, loads=tuple(x for x in scn.loads if x in loads[name]))
                for name, scn in SCENARIOS[self.preset].items() if name in loads}

    def batch(self, scn: Scenario, presets, gains) -> list[list[_Run]]:
        """One batch call: every preset (RigPreset) at every load of ``scn`` with its gain (None: its own)."""
        from ..control.pressure import PressureController
        from ..sim.batch import simulate_batch

        plants = [pre.plant(load) for pre in presets for load in scn.loads]
        ctls = [PressureController.from_preset(pre, k) for pre, k in zip(presets, gains) for _ in scn.loads]
        ref = scn.reference()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SimulationWarning)
            res = simulate_batch(plants, ctls, reference=ref, t_end=scn.t_end, dt=DT, traces=("x",))
        self.simulations += len(plants)
        self.calls += 1
        xr, div, n = _reference_samples(ref, res.t), res.table["diverged"], len(scn.loads)
        runs = [_Run(res.t, res.traces["x"][i], xr, bool(div[i] > 0)) for i in range(len(plants))]
        return [runs[j * n:(j + 1) * n] for j in range(len(presets))]

    def _tracking_factor(self) -> float:
        """:data:`PAPER_TRACKING_FACTOR`, else reproduce's rule on the start model: the largest of
        :data:`~mckibben.experiments.section3.SINE_GAIN_FACTORS` whose runs hold the bottom at every load."""
        if self.preset in PAPER_TRACKING_FACTOR:
            return PAPER_TRACKING_FACTOR[self.preset]
        from .section3 import SINE_GAIN_FACTORS, _holds_still

        scn, pre = SCENARIOS[self.preset]["track"], self.start.preset()
        rows = self.batch(scn, [pre] * len(SINE_GAIN_FACTORS), [f * pre.k_i for f in SINE_GAIN_FACTORS])
        for f, runs in zip(SINE_GAIN_FACTORS, rows):
            if all(_holds_still(r, *scn.levels, SINE_HOLD_S) for r in runs):
                return f
        return SINE_GAIN_FACTORS[-1]

    def values(self, specs) -> list[dict]:
        """``name -> model value`` (the target's unit; NaN: not measured) of every target, per ModelSpec."""
        presets = [s.preset() for s in specs]
        per = [{} for _ in specs]
        for name, scn in self.scenarios.items():
            if scn.kind == "static":
                for j, pre in enumerate(presets):
                    per[j][(name, None)] = {"f_max": pre.muscle.f_max(TABLE1_PRESSURE_PA),
                                            "max_contraction": pre.muscle.eps_max}
                continue
            gains = [None if scn.kind == "step" else self.factor * pre.k_i for pre in presets]
            for j, runs in enumerate(self.batch(scn, presets, gains)):
                for load, run in zip(scn.loads, runs):
                    per[j][(name, load)] = _measures(scn, run)
        return [{tg.name: _reduce(tg, [m[(tg.scenario, x)][tg.measure] for x in (tg.loads or (None,))])
                 for tg in self.targets} for m in per]

    def residuals(self, values: dict) -> np.ndarray:
        """``(model - paper) / tolerance`` per target; a t95 not settled counts as the high phase's length, a
        value not measured (diverged) as :data:`DIVERGED_RESIDUAL`."""
        r = []
        for tg in self.targets:
            v = values[tg.name]
            if tg.measure == "t95" and not math.isfinite(v):
                v = STEP_PHASES_S[1]
            r.append((v - tg.value) / tg.tolerance if math.isfinite(v) else DIVERGED_RESIDUAL)
        return np.array(r)


def _select(preset: str, targets) -> tuple[Target, ...]:
    """The prototype's targets: all, or those named, or Target objects given (checked against its scenarios)."""
    known = {t.name: t for t in PAPER_TARGETS[preset]}
    if targets is None:
        return tuple(known.values())
    if isinstance(targets, (str, Target)):
        targets = [targets]
    out = []
    for t in targets:
        if isinstance(t, str):
            if t not in known:
                raise ParameterError(f"`targets` names an unknown {preset} target {t!r}; allowed: {', '.join(known)}")
            t = known[t]
        elif not isinstance(t, Target):
            raise ParameterError(f"`targets` must hold target names or Target objects; got {type(t).__name__}")
        scn = SCENARIOS[preset].get(t.scenario)
        if (scn is None or not set(t.loads) <= set(scn.loads) or bool(t.loads) == (scn.kind == "static")
                or not t.tolerance > 0):
            raise ParameterError(f"`targets` entry {t.name!r} must read one of the {preset} scenarios "
                                 f"({', '.join(SCENARIOS[preset])}) at loads among the scenario's, with a positive "
                                 f"tolerance; got {t.scenario!r} at {t.loads} kg, tolerance {t.tolerance!r}")
        out.append(t)
    if not out or len({t.name for t in out}) != len(out):
        raise ParameterError(f"`targets` must name at least one target, each once; got {[t.name for t in out]}")
    return tuple(out)


def _start_spec(preset: str, spec):
    from ..analysis.calibration import ModelSpec

    if spec is None:
        return ModelSpec.from_preset(preset, "muscle")
    if not isinstance(spec, ModelSpec) or spec.kind != "muscle":
        raise ParameterError(f"`spec` must be a muscle ModelSpec (the paper has no targets for a joint); got "
                             f"{getattr(spec, 'kind', type(spec).__name__)!r}")
    name = spec.preset().name
    if name != preset:
        raise ParameterError(f"`spec` must be a model of the {preset} muscle (its [muscle] name); got {name!r} "
                             f"({spec.source})")
    return spec


def target_values(preset: str, specs=None, *, targets=None, tracking_factor: float | None = None) -> list[dict]:
    """The paper's targets measured on models of one prototype.

    Parameters
    ----------
    preset : {"rayon", "plastic", "metal"}
    specs : ModelSpec or sequence of ModelSpec, optional
        Muscle models (default the preset); one batch call per scenario for all of them.
    targets : sequence of str or Target, optional
        Default all of :data:`PAPER_TARGETS` of the prototype.
    tracking_factor : float, optional
        Tracking gain over step gain (default :data:`PAPER_TRACKING_FACTOR`, else reproduce's rule on the
        first model).

    Returns
    -------
    list (per model) of dict
        ``name -> value`` in each target's unit (s, %, m); NaN where not measured (a t95 not settled).

    References
    ----------
    Tondu 2014, Section 3.2, Figs. 6-10.
    """
    from ..analysis.calibration import ModelSpec

    preset = validate_choice("preset", preset, tuple(PAPER_TARGETS))
    specs = [_start_spec(preset, None)] if specs is None else ([specs] if isinstance(specs, ModelSpec) else list(specs))
    specs = [_start_spec(preset, s) for s in specs]
    ev = _Evaluator(preset, specs[0], _select(preset, targets), tracking_factor)
    return ev.values(specs)


# ------------------------------------------------------------------ the fit
@dataclass(frozen=True)
class TargetFit:
    """The twin fitted to the paper's targets, and how far it meets them.

    Attributes
    ----------
    preset : str
    spec, start : ModelSpec
        The fitted model file (the start's text with the fitted values and a ``[calibration]`` record whose
        ``targets = "paper"``), and the model it started from.
    free : tuple of str
    targets : tuple of Target
    start_model, fitted_model : dict
        ``name -> value`` of each target on the start and on the fitted model (the target's unit, NaN: not
        measured).
    values, start_values : dict
        Fitted and starting value of each free parameter, in its key's unit
        (:data:`~mckibben.analysis.calibration.PARAMETERS`).
    intervals : dict
        ``name -> (low, high)``: how far each may move with the targets about within their tolerances
        (95 %, the tolerance read as a standard deviation), same units.
    pinned : dict
        ``name -> bool``.
    correlation : ndarray, shape (k, k)
    notes : list of str
        Parameters the targets do not pin, strong correlations, targets still outside their tolerance.
    cost, start_cost : float
        Half the sum of squared residuals at the fit and at the start.
    tracking_factor : float or None
        Tracking gain over step gain held through the fit (None: no tracking target).
    simulations, batch_calls, starts : int
    time_s : float
        Wall time, s.
    """

    preset: str
    spec: object
    start: object
    free: tuple
    targets: tuple
    start_model: dict
    fitted_model: dict
    values: dict
    start_values: dict
    intervals: dict
    pinned: dict
    correlation: np.ndarray
    notes: list
    cost: float
    start_cost: float
    tracking_factor: float | None
    simulations: int
    batch_calls: int
    starts: int
    time_s: float

    def within(self, fitted: bool = True) -> dict:
        """``name -> bool``: the fitted (else the start) model meets the target within its tolerance."""
        model = self.fitted_model if fitted else self.start_model
        return {t.name: t.within(model[t.name]) for t in self.targets}

    @property
    def consistent(self) -> bool:
        """Every target lies within its tolerance on the fitted model."""
        return all(self.within().values())

    @property
    def ratios(self) -> dict:
        """``name -> fitted / start`` of each free parameter (NaN where the start is 0)."""
        return {n: (self.values[n] / self.start_values[n] if self.start_values[n] != 0 else math.nan)
                for n in self.free}

    @property
    def changed(self) -> list[dict]:
        """The parameters that moved by more than :data:`CHANGED_FACTOR`, the most moved first: ``name``,
        ``start``, ``fitted``, ``factor`` (fitted / start), ``unit``, ``doc``."""
        from ..analysis.calibration import PARAMETERS

        rows = []
        for n, r in self.ratios.items():
            moved = math.inf if not (math.isfinite(r) and r > 0) else max(r, 1.0 / r)
            if moved > CHANGED_FACTOR:
                p = PARAMETERS["muscle"][n]
                rows.append({"name": n, "start": self.start_values[n], "fitted": self.values[n], "factor": r,
                             "moved": moved, "unit": p.unit, "doc": p.doc})
        return sorted(rows, key=lambda d: -d["moved"])

    def sentence(self) -> str:
        """Whether a consistent parameter set exists, and what changes, in one or two sentences."""
        n, outside = len(self.targets), [k for k, ok in self.within().items() if not ok]
        met0 = sum(self.within(False).values())
        moves = ", ".join(f"{c['name']} x{c['factor']:.3g}" for c in self.changed) or (
            f"no parameter moved beyond {(CHANGED_FACTOR - 1.0) * 100:g} %")
        if not outside:
            return (f"A consistent parameter set exists: with {moves}, all {n} targets lie within their tolerances "
                    f"(the {self.start.source} model meets {met0} of {n}).")
        return (f"No consistent parameter set was found with {', '.join(self.free)} free (within the search's "
                f"bounds): at the best fit ({moves}) {len(outside)} of {n} targets stay outside their tolerances "
                f"({', '.join(outside)}; the {self.start.source} model meets {met0} of {n}).")

    def summary(self) -> dict:
        """A JSON-ready summary: targets (paper, tolerance, start and fitted model, within), parameters,
        changed assumptions, consistent, the sentence, simulations, time."""
        win0, win = self.within(False), self.within()
        return {
            "preset": self.preset, "source": self.start.source, "free": list(self.free),
            "targets": {t.name: {"paper": t.value, "tolerance": t.tolerance, "unit": t.unit, "figure": t.figure,
                                 "how": t.how, "start_model": self.start_model[t.name],
                                 "fitted_model": self.fitted_model[t.name], "start_within": win0[t.name],
                                 "within": win[t.name]} for t in self.targets},
            "parameters": {n: {"start": self.start_values[n], "fitted": self.values[n], "ratio": self.ratios[n],
                               "ci95": list(self.intervals[n]), "pinned": self.pinned[n]} for n in self.free},
            "changed": self.changed, "consistent": self.consistent, "sentence": self.sentence(),
            "cost": self.cost, "start_cost": self.start_cost, "tracking_factor": self.tracking_factor,
            "simulations": self.simulations, "batch_calls": self.batch_calls, "starts": self.starts,
            "time_s": self.time_s, "notes": list(self.notes),
        }


class _Search:
    """The free parameters, their bounds in scaled coordinates, and residuals of points of the search."""

    def __init__(self, ev: _Evaluator, free: tuple) -> None:
        from ..analysis.calibration import PARAMETERS
        from ..analysis.calibration.fit import to_z

        self.ev, self.free = ev, free
        self.params = [PARAMETERS["muscle"][n] for n in free]
        self.lo = np.array([to_z(p, p.lo) for p in self.params])
        self.hi = np.array([to_z(p, p.hi) for p in self.params])

    def spec_at(self, z):
        from ..analysis.calibration.fit import from_z

        return self.ev.start.with_values({p.name: from_z(p, zi) for p, zi in zip(self.params, z)})

    def residuals(self, zs) -> list[np.ndarray]:
        return [self.ev.residuals(v) for v in self.ev.values([self.spec_at(z) for z in zs])]

    def run(self, z0: np.ndarray, max_evaluations: int, progress):
        """Bounded trust-region least squares from ``z0``; each Jacobian's sets in one evaluation."""
        from scipy.optimize import least_squares

        from ..analysis.calibration.fit import fd_steps

        cache: dict = {}

        def fun(z):
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.residuals([z])[0]
            if progress is not None:
                progress(self.ev.simulations, 0.5 * float(cache[key] @ cache[key]))
            return cache[key]

        def jac(z):
            h = FD_SCALE * fd_steps(self.params, z, np.full(z.size, np.inf))
            h = np.where(z + h > self.hi, -h, h)
            r0 = fun(z)
            cols = self.residuals([z + np.eye(z.size)[i] * h[i] for i in range(z.size)])
            return np.column_stack([(c - r0) / hi for c, hi in zip(cols, h)])

        return least_squares(fun, np.clip(z0, self.lo, self.hi), jac=jac, bounds=(self.lo, self.hi), method="trf",
                             x_scale=1.0, max_nfev=max_evaluations)

    def intervals(self, res) -> tuple[dict, dict, np.ndarray]:
        """``(values, intervals, correlation)`` at the solution, the tolerances read as standard deviations."""
        from ..analysis.calibration.fit import from_z

        jac, k = res.jac, res.x.size
        try:
            cov = np.linalg.inv(jac.T @ jac)
        except np.linalg.LinAlgError:
            cov = np.full((k, k), np.inf)
        se = np.sqrt(np.abs(np.diag(cov)))
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            corr = cov / np.outer(se, se)
            values, intervals = {}, {}
            for p, z, s in zip(self.params, res.x, se):
                v, w = float(from_z(p, z)), _Z95 * s
                values[p.name] = float(v)
                intervals[p.name] = ((float(v * np.exp(-w)), float(v * np.exp(w))) if p.log
                                     else (v - w * (p.hi - p.lo), v + w * (p.hi - p.lo)))
        return values, intervals, corr


def fit_targets(preset: str, *, free=None, targets=None, spec=None, starts: int = 3, seed: int = 0,
                max_evaluations: int = 20, tracking_factor: float | None = None, progress=None) -> TargetFit:
    """Fit the ``free`` parameters of a prototype's twin to the paper's reported figures.

    Parameters
    ----------
    preset : {"rayon", "plastic", "metal"}
        The prototype (its :data:`PAPER_TARGETS`).
    free : sequence of str or str, optional
        Names of :data:`~mckibben.analysis.calibration.PARAMETERS` ``["muscle"]`` (default :data:`DEFAULT_FREE`).
    targets : sequence of str or Target, optional
        A subset of the prototype's targets by name, or targets of its scenarios (default all).
    spec : ModelSpec, optional
        The muscle model to start from (default the preset); what is not freed keeps its value, the gains too.
    starts : int
        Starts of the search (the model's own values, then random points about them).
    seed : int
        Seed of the random starts.
    max_evaluations : int
        Residual evaluations per start (each Jacobian costs one evaluation of ``len(free)`` sets).
    tracking_factor : float, optional
        Tracking gain over step gain (default :data:`PAPER_TRACKING_FACTOR`, else reproduce's rule on ``spec``).
    progress : callable, optional
        ``progress(simulations, cost)`` after each residual evaluation.

    Returns
    -------
    TargetFit

    References
    ----------
    Tondu 2014, Section 3.2, Figs. 6-10; Eq. (1)-(6); scipy.optimize.least_squares.
    """
    from ..analysis.calibration import check_free
    from ..analysis.calibration.fit import start_points

    from ..analysis.calibration.fit import check_search

    t0 = time.perf_counter()
    preset = validate_choice("preset", preset, tuple(PAPER_TARGETS))
    start = _start_spec(preset, spec)
    free = check_free("muscle", DEFAULT_FREE if free is None else free)
    starts, seed, max_evaluations = check_search(starts, seed, max_evaluations)
    ev = _Evaluator(preset, start, _select(preset, targets), tracking_factor)
    search = _Search(ev, free)
    start_model = ev.values([start])[0]
    best = None
    for z0 in start_points(search.params, list(start.values(free).values()), search.lo, search.hi, starts, seed):
        res = search.run(z0, max_evaluations, progress)
        if best is None or res.cost < best.cost:
            best = res
    return _result(search, best, start_model, starts, t0)


def _result(search: _Search, best, start_model: dict, starts: int, t0: float) -> TargetFit:
    from ..analysis.calibration.fit import pinning

    ev = search.ev
    values, intervals, corr = search.intervals(best)
    pinned, notes = pinning(search.params, best.x, search.lo, search.hi, values, intervals, corr)
    notes = [n.replace("the data", "the targets") for n in notes]
    comments = {n: f"[PAPER] fitted to the paper's figures: 95 % {intervals[n][0]:.4g} to {intervals[n][1]:.4g}"
                   + ("" if pinned[n] else " (not pinned)") for n in search.free}
    fitted = ev.start.with_values(values, comments)
    fitted_model = ev.values([fitted])[0]
    for t in ev.targets:
        if not t.within(fitted_model[t.name]):
            notes.append(f"target `{t.name}` stays outside its tolerance: fitted model {fitted_model[t.name]:.4g} "
                         f"vs paper {t.value:g} +- {t.tolerance:g} {t.unit}")
    r0, r = ev.residuals(start_model), ev.residuals(fitted_model)
    fit = TargetFit(
        preset=ev.preset, spec=fitted, start=ev.start, free=search.free, targets=ev.targets, start_model=start_model,
        fitted_model=fitted_model, values=values, start_values=ev.start.values(search.free), intervals=intervals,
        pinned=pinned, correlation=corr, notes=notes, cost=0.5 * float(r @ r), start_cost=0.5 * float(r0 @ r0),
        tracking_factor=ev.factor, simulations=ev.simulations,
        batch_calls=ev.calls, starts=starts, time_s=0.0)
    fit = dataclasses.replace(fit, spec=_record(fit))
    return dataclasses.replace(fit, time_s=time.perf_counter() - t0)


def _record(fit: TargetFit):
    """The fitted file with the fit's record in its ``[calibration]`` table."""
    from ..analysis.calibration import ModelSpec
    from ..analysis.calibration.parameters import CALIBRATION_TABLE, set_key

    record = {"kind": "muscle", "targets": "paper", "preset": fit.preset, "started_from": fit.start.source,
              "free": list(fit.free), "consistent": fit.consistent,
              "targets_outside": [k for k, ok in fit.within().items() if not ok],
              **({} if fit.tracking_factor is None else {"tracking_gain_factor": fit.tracking_factor}),
              **{f"ci95_{n}": list(fit.intervals[n]) for n in fit.free}}
    text = fit.spec.text
    for key, value in record.items():
        text = set_key(text, CALIBRATION_TABLE, key, value)
    return ModelSpec(fit.spec.kind, text, fit.spec.source)
