"""The antagonistic joint's experiments on the shipped joint presets (the joint's Figs. 6-10). Data only.

The paper (Tondu 2014, Section 4) only announces the antagonistic joint:
it gives no joint experiment and no joint number, so everything here is a
prediction of the model, not a reproduction. Scenarios, each on a shipped
preset (:func:`joint_twin`: by default ``laas-elbow`` with its own pressure
model, sleeve friction, encoder and stops; see
:mod:`mckibben.models.joint_presets`) under the sampled integral action (the
preset's period):

* steps of 0.2 and 0.5 rad, up and back down, under several loads at
  the link, measured per segment (:func:`step_experiment`);
* sinusoid tracking at 0.1, 0.5 and 1 Hz: error, gain and phase lag
  (:func:`sine_experiment`);
* a torque on the link caught and released (a hand holding it): deviation,
  recovery, stability (:func:`perturbation_experiment`);
* stiffness against ``P0`` from a slow external torque ramp, open loop
  (both pressures ``P0``: against the closed form
  :meth:`~mckibben.models.joint.AntagonisticJoint.stiffness`) and closed
  loop (integral action: infinite in theory; the apparent stiffness is
  measured) (:func:`stiffness_experiment`).

Where the scenarios go is read off each preset (:func:`scenario`): the
angles around its rest that the preset holds at its ``P0`` under every load,
with both muscles pulling above their threshold, unclipped, and stiff
enough (gravity past the horizontal softens the joint), so that a refitted
preset keeps sensible scenarios.

Angles in rad, torques in N m, pressures in bar where a name says so (Pa in
the models), integral gains ``k_I`` in bar/(rad s) (the joint's gain on the
pressure difference; the controller's own gain is ``k_I / (2 span)``).

References
----------
Tondu 2014, Section 4 (the antagonistic actuator announced), Section 3.2
(the single-muscle experiments these mirror, Figs. 6-10), Eq. (7).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from .._validate import validate_interval, validate_nonnegative, validate_positive
from ..analysis.joint_stability import JointStabilityMap, ki_max_closed_form, ki_max_linear, stability_map
from ..analysis.metrics import RunSegments, segment_metrics
from ..control.base import Controller, check_holding
from ..control.integral import IntegralController
from ..control.reference import CallableReference, Step, StepSequence
from ..errors import ParameterError
from ..layout import Layout
from ..models.joint_plant import JointPlant
from ..models.joint_presets import JointPreset, load_joint_preset
from ..models.mckibben import BAR
from ..sim.engine import SimulationResult, SimulationWarning, simulate

__all__ = [
    "DEFAULT_PRESET",
    "STEP_PRESETS",
    "JOINT_LOADS",
    "STEP_SIZES_RAD",
    "SINE_FREQUENCIES",
    "P0_FRACTIONS",
    "CONTROL_PERIOD_S",
    "RECOVERY_BAND_RAD",
    "joint_preset",
    "twin_source",
    "joint_twin",
    "joint_controller",
    "JointScenario",
    "holdable_range",
    "scenario",
    "p0_levels",
    "stiffness_level_fits",
    "HoldCommand",
    "run_joint",
    "GainTuning",
    "tune_joint_gain",
    "preset_gain",
    "JointStepRun",
    "step_experiment",
    "JointSineRun",
    "harmonic",
    "sine_experiment",
    "unwrap_lags",
    "JointPerturbation",
    "perturbation_experiment",
    "StiffnessRow",
    "friction_torque",
    "stiffness_row",
    "stiffness_experiment",
    "MAP_P0_FRACTIONS",
    "MAP_LOADS_KG",
    "JointStabilityRun",
    "stability_experiment",
]

DEFAULT_PRESET = "laas-elbow"
"""The joint every scenario runs on unless told otherwise (one of
:data:`~mckibben.models.joint_presets.JOINT_PRESET_NAMES`)."""
STEP_PRESETS = ("laas-elbow", "rayon-joint")
"""The presets the report steps (each with its own gain)."""
JOINT_LOADS = (0.0, 0.5, 1.0)
"""Point loads at the link for the steps, kg."""
STEP_SIZES_RAD = (0.2, 0.5)
"""Sizes of the steps (up, then back down), rad; narrowed where a preset cannot hold them (:func:`scenario`)."""
SINE_FREQUENCIES = (0.1, 0.5, 1.0)
"""Tracking frequencies, Hz."""
SINE_AMPLITUDE_RAD = 0.3
"""The sinusoid's amplitude, rad, at most :data:`SINE_SHARE` of the holdable half-range."""
P0_FRACTIONS = (0.2, 0.4, 0.6, 0.8)
"""Co-contraction pressures of the stiffness experiment, as fractions of the preset's full scale ``max_bar``."""
CONTROL_PERIOD_S = 0.01
"""The integral action's sampling period where the preset names none, s."""
RECOVERY_BAND_RAD = 0.005
"""Deviation under which the perturbed joint counts as recovered, rad."""
OVERSHOOT_LIMIT_PCT = 2.0
"""Largest overshoot of an acceptable step when the gain is tuned, % (the single-muscle twin's rule)."""
GAIN_MARGIN = 1.5
"""The tuned gain, multiplied by this, must still give acceptable steps (the single-muscle twin's rule)."""
HOLD_SHARE = 0.9
"""Share of the pressure room (``min(P0 - P_th, P_max - P0)``: both muscles pulling, unclipped) that bounds the
holdable angles."""
HOLD_STIFFNESS_SHARE = 0.5
"""The holdable angles keep at least this share of the stiffness at the rest (at the pressures that hold them)."""
STOP_MARGIN_RAD = 0.05
"""Distance kept from either end of the range of motion, rad."""
STEP_SHARE = 0.8
"""A step spans at most this share of the holdable range."""
SINE_SHARE = 0.6
"""The sinusoid's amplitude is at most this share of the holdable half-range."""
PERTURBATION_DEFLECTION_RAD = 0.1
"""The hand's torque is the one that would deflect the uncontrolled joint by this much (``S`` times it), rad."""
STIFFNESS_DEFLECTION_RAD = 0.05
"""The torque ramp goes beyond the friction torque by ``S`` times this, rad."""
MAP_P0_FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
"""``P0`` of the stability map, as fractions of the preset's ``max_bar``."""
MAP_LOADS_KG = (0.0, 0.5, 1.0, 1.5, 2.0)
"""Loads of the stability map, kg."""


@functools.lru_cache(maxsize=8)
def _shipped(name: str) -> JointPreset:
    return load_joint_preset(name)


def joint_preset(preset=DEFAULT_PRESET) -> JointPreset:
    """A shipped preset by name (read once), or a :class:`JointPreset` passed through."""
    if isinstance(preset, JointPreset):
        return preset
    return _shipped(preset) if isinstance(preset, str) else load_joint_preset(preset)


def twin_source(preset=DEFAULT_PRESET) -> str:
    """One line on where the preset's numbers come from, with its main numbers (for the report)."""
    spec = joint_preset(preset)
    j, m = spec.joint, spec.joint.muscle
    lo, hi = j.theta_range
    pressure = ("ideal lag T = %g s" % spec.lag if spec.pressure_model == "lag" else
                "the twin's pneumatic chain per muscle (I/P converter %g s, orifice, varying volume)"
                % spec.pneumatics.converter.time_constant)
    fric = "no sleeve friction" if spec.friction_law is None else f"sleeve friction {spec.friction_law!r} per muscle"
    return (f"{spec.name} ({spec.source}; every number tagged with its source in the preset file): muscles "
            f"l0 = {m.length:g} m, r0 = {m.radius:g} m, alpha0 = {m.braid_angle_deg:g} deg, k = {m.k:g}; "
            f"eps0 = {j.pre_contraction:g}, R = {j.pulley_radius:g} m, I = {j.inertia:g} kg m^2, link "
            f"{j.link_mass:g} kg at {j.link_com:g} m, viscous {j.viscous:g} N m s/rad, range {lo:g} to {hi:g} rad; "
            f"{pressure}; {fric}; P0 = {spec.p0 / BAR:g} bar of {spec.p_max_bar:g} bar")


def joint_twin(p0_bar: float | None = None, load_kg: float = 0.0, *, preset=DEFAULT_PRESET, friction: bool = True,
               pressure: str | None = None) -> JointPlant:
    """The joint of these experiments: ``preset`` (name or :class:`JointPreset`) at ``P0`` (bar) with a load (kg).

    ``p0_bar`` None: the preset's. ``pressure``: ``"lag"`` (the ideal
    joint) or ``"twin"``; None: the preset's own model. ``friction=False``
    leaves the sleeve friction out (the viscous joint friction stays). The
    controller period is the preset's (else :data:`CONTROL_PERIOD_S`).

    References
    ----------
    Tondu 2014, Section 4; Section 3.2 (the pneumatic chain), Eq. (6) (friction scaled by the pressure).
    """
    spec = joint_preset(preset)
    plant = spec.plant(p0_bar, validate_nonnegative("load_kg", load_kg, "kg"), pressure)
    if plant.period is None:
        plant = dataclasses.replace(plant, period=CONTROL_PERIOD_S)
    return plant if friction else dataclasses.replace(plant, friction=None)


def joint_controller(plant: JointPlant, k_bar: float) -> IntegralController:
    """The sampled integral action ``dP = k_I int (theta_d - theta) dt`` with ``k_I`` in bar/(rad s).

    No lag of its own (the pneumatics are the lag); the plant's period (else :data:`CONTROL_PERIOD_S`), s.

    References
    ----------
    Tondu 2014, Eq. (7), on the pressure difference of the joint.
    """
    k = validate_positive("k_bar", k_bar, "bar/(rad s)")
    period = plant.period if plant.period is not None else CONTROL_PERIOD_S
    return IntegralController(k_i=plant.controller_gain(k * BAR), lag=0.0, period=period)


# -- where the scenarios go ----------------------------------------------------------------
@dataclass(frozen=True)
class JointScenario:
    """Where a preset's scenarios go, read off its holdable range (all angles in rad).

    Attributes
    ----------
    holdable : (float, float)
        The angles every load holds at ``P0`` (:func:`holdable_range`): both muscles pulling within
        ``HOLD_SHARE`` of their room, at least ``HOLD_STIFFNESS_SHARE`` of the rest's stiffness,
        within the range of motion less ``STOP_MARGIN_RAD``.
    centre : float
        Its middle: the sinusoid's offset, the perturbed angle.
    steps : tuple of (float, float)
        ``(low, high)`` of each step of :data:`STEP_SIZES_RAD`, centred on ``centre``.
    sine_amplitude : float
    """

    holdable: tuple[float, float]
    centre: float
    steps: tuple[tuple[float, float], ...]
    sine_amplitude: float


def _room(plant: JointPlant, p0: float) -> float:
    """``HOLD_SHARE min(P0 - P_th, P_max - P0, span)``, Pa: the ``|dP|`` that keeps both muscles pulling, unclipped."""
    room = HOLD_SHARE * min(p0 - plant.joint.pressure_threshold, plant.p_max - p0, plant.dp_span)
    if room <= 0.0:
        raise ParameterError(f"`plant` holds nothing at P0 = {p0 / BAR:g} bar: P0 must lie strictly inside "
                             f"({plant.joint.pressure_threshold / BAR:g}, {plant.p_max / BAR:g}) bar (above the "
                             f"muscles' threshold, below full scale)")
    return room


def _holding_dp(joint, theta: np.ndarray, p0: float, room: float) -> np.ndarray:
    """The ``dP`` (Pa) with ``tau(theta, P0 + dP, P0 - dP) = 0`` at each angle (rad); nan where ``|dP| > room``.

    Bisection on the whole grid at once (the torque grows with ``dP``).
    """
    lo, hi = np.full(theta.shape, -room), np.full(theta.shape, room)
    inside = (joint.torque(theta, p0 - room, p0 + room) <= 0.0) & (joint.torque(theta, p0 + room, p0 - room) >= 0.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        up = joint.torque(theta, p0 + mid, p0 - mid) < 0.0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return np.where(inside, 0.5 * (lo + hi), np.nan)


def _holding_stiffness_at(joint, theta, p0: float, room: float):
    """``S`` (N m/rad) at ``theta`` (rad) under the pressures that hold it (nan where ``|dP| > room``)."""
    th = np.atleast_1d(np.asarray(theta, float))
    dp = _holding_dp(joint, th, p0, room)
    return joint.stiffness(th, p0 + dp, p0 - dp)


def holdable_range(plant: JointPlant) -> tuple[float, float]:
    """The angles (rad) ``plant`` holds at its ``P0``: the interval around its rest ``theta_eq(P0, P0)`` where

    * the holding difference stays within the room: ``|dP| <= HOLD_SHARE min(P0 - P_th, P_max - P0)`` (both
      muscles above their threshold ``P_th``, neither clipped);
    * the stiffness at the holding pressures stays at least :data:`HOLD_STIFFNESS_SHARE` of the rest's (past
      it gravity, which turns destabilising beyond the horizontal, takes over: the integral loop's bound on
      ``k_I`` is proportional to ``S`` and vanishes with it);
    * the range of motion less :data:`STOP_MARGIN_RAD` at each end.

    References
    ----------
    Tondu 2014, Section 4 (co-contraction: ``P1 = P0 + dP``, ``P2 = P0 - dP``); Section 2.3 (the bound, Eq. (17)).
    """
    p0 = float(plant.p0_at(0.0))
    room, j = _room(plant, p0), plant.joint
    r_lo, r_hi = j.theta_range
    grid = np.linspace(r_lo + STOP_MARGIN_RAD, r_hi - STOP_MARGIN_RAD, 401)
    rest = j.equilibrium(p0, p0)
    floor = HOLD_STIFFNESS_SHARE * float(j.stiffness(rest, p0, p0))
    ok = _holding_stiffness_at(j, grid, p0, room) >= floor  # nan (out of room) compares False
    i = int(np.argmin(np.abs(grid - rest)))
    if not (ok[i] and grid[0] <= rest <= grid[-1] and floor > 0.0):
        raise ParameterError(f"`plant` holds no angle at P0 = {p0 / BAR:g} bar: its rest {rest:.4g} rad lies "
                             f"outside the range of motion ({r_lo:g}, {r_hi:g}) rad less {STOP_MARGIN_RAD:g} rad, "
                             f"or is not stable there")
    a, b = i, i
    while a > 0 and ok[a - 1]:
        a -= 1
    while b < grid.size - 1 and ok[b + 1]:
        b += 1
    lo = grid[a] if a == 0 else _range_end(j, p0, room, floor, grid[a - 1], grid[a])
    hi = grid[b] if b == grid.size - 1 else _range_end(j, p0, room, floor, grid[b + 1], grid[b])
    return float(lo), float(hi)


def _range_end(joint, p0: float, room: float, floor: float, out: float, inside: float) -> float:
    """Where the holdable interval ends between ``out`` (not holdable) and ``inside`` (holdable), rad."""
    from scipy.optimize import brentq

    if np.isfinite(_holding_dp(joint, np.array([out]), p0, room)[0]):  # the stiffness runs out
        return brentq(lambda th: float(_holding_stiffness_at(joint, th, p0, room)[0]) - floor, out, inside,
                      xtol=1e-12)
    dp = room if out > inside else -room  # the room runs out: the equilibrium at the extreme difference
    return brentq(lambda th: float(joint.torque(th, p0 + dp, p0 - dp)), out, inside, xtol=1e-12)


def scenario(preset=DEFAULT_PRESET, loads=JOINT_LOADS) -> JointScenario:
    """The scenario levels of ``preset`` (name or :class:`JointPreset`) at its ``P0``, for every load of ``loads`` (kg).

    The holdable range is the angles every load holds (the intersection of
    their :func:`holdable_range`); each step of :data:`STEP_SIZES_RAD` is
    centred on its middle, narrowed to :data:`STEP_SHARE` of that range where
    it is wider; the sinusoid's amplitude is :data:`SINE_AMPLITUDE_RAD`, at
    most :data:`SINE_SHARE` of the half-range.
    """
    masses = [validate_nonnegative("loads[i]", m, "kg") for m in loads] or [0.0]
    ranges = [holdable_range(joint_twin(None, m, preset=preset)) for m in masses]
    lo, hi = max(r[0] for r in ranges), min(r[1] for r in ranges)
    if not lo < hi:
        raise ParameterError(f"`loads` = {tuple(loads)!r} kg share no holdable angle on this preset: their ranges "
                             f"are {ranges!r} rad")
    c, width = 0.5 * (lo + hi), hi - lo
    steps = tuple((c - 0.5 * d, c + 0.5 * d) for d in (min(s, STEP_SHARE * width) for s in STEP_SIZES_RAD))
    return JointScenario((lo, hi), c, steps, min(SINE_AMPLITUDE_RAD, SINE_SHARE * 0.5 * width))


def p0_levels(preset=DEFAULT_PRESET, fractions=P0_FRACTIONS) -> tuple[float, ...]:
    """The stiffness experiment's ``P0`` levels, bar: the ``fractions`` of the preset's ``max_bar`` that fit it.

    A level fits (:func:`stiffness_level_fits`) where the rest at equal
    pressures is held, the open-loop ramp keeps the link inside the range of
    motion and the closed loop holds the ramp's torque with unclipped
    pressures.
    """
    spec = joint_preset(preset)
    return tuple(f * spec.p_max_bar for f in fractions if stiffness_level_fits(f * spec.p_max_bar, preset=spec))


def stiffness_level_fits(p0_bar: float, *, preset=DEFAULT_PRESET) -> bool:
    """Whether the stiffness ramp at ``P0`` (bar) stays sensible on ``preset`` (no load).

    The rest ``theta_eq(P0, P0)`` lies in its own :func:`holdable_range`
    (``P0`` above the threshold, stable, inside the range of motion less
    :data:`STOP_MARGIN_RAD`); the open-loop deflection under the ramp's top
    torque, at most ``tau_max / S`` (rad), keeps it there; the closed loop
    holds the rest against ``tau_max`` (N m) with ``|dP| = tau_max / B``
    within the room (``B = d tau / d(dP)``, N m/Pa).

    References
    ----------
    Tondu 2014, Section 4; Eq. (6) (the friction torque scaled by the pressures).
    """
    plant = joint_twin(p0_bar, 0.0, preset=preset)
    p0, j = float(plant.p0_at(0.0)), plant.joint
    try:
        holdable_range(plant)
    except ParameterError:
        return False
    theta, s_form, _, tau_max = _ramp_plan(plant, None)
    x1, x2 = j.contractions(theta)
    b = j.pulley_radius * float(j.pressure_gain(x1, p0) + j.pressure_gain(x2, p0))
    top = j.theta_range[1] - STOP_MARGIN_RAD
    return bool(theta + tau_max / s_form <= top and b > 0.0 and tau_max / b <= _room(plant, p0))


_p0_levels = p0_levels
"""The same, for a scope where the name ``p0_levels`` is an argument."""


_HOLD_PARAMS = Layout("u", units=("",))
_HOLD_STATE = Layout("u_held", units=("",))
_U = _HOLD_PARAMS.index("u")
_U_HELD = _HOLD_STATE.index("u_held")


@njit(cache=True, error_model="numpy")
def hold_law(cp, cs, x_ref, x, dt):
    """Open loop: the constant command ``cp[u]`` whatever the angle; 0 if ``x_ref`` or ``x`` is not finite."""
    if not (math.isfinite(x_ref) and math.isfinite(x)):
        return 0.0
    cs[_U_HELD] = cp[_U]
    return cp[_U]


@dataclass(frozen=True)
class HoldCommand(Controller):
    """Open loop: a constant command ``u`` (dimensionless, [0, 1]; on the joint 0.5 holds ``P1 = P2 = P0``).

    ``period`` in s.
    """

    u: float = 0.5
    period: float | None = CONTROL_PERIOD_S

    name: ClassVar[str] = "hold"
    PARAMS: ClassVar[Layout] = _HOLD_PARAMS
    STATE: ClassVar[Layout] = _HOLD_STATE
    LAW: ClassVar[str] = "mckibben.experiments.joint:hold_law"
    GAIN: ClassVar[str] = "u"

    def __post_init__(self) -> None:
        object.__setattr__(self, "u", validate_interval("u", self.u, 0.0, 1.0))
        object.__setattr__(self, "period", validate_positive("period", self.period, "s"))

    def pack(self) -> np.ndarray:
        """``[u]``."""
        return _HOLD_PARAMS.pack(u=self.u)

    def initial_state(self, x0: float = 0.0) -> np.ndarray:
        """The held command."""
        return _HOLD_STATE.pack(u_held=self.u)

    def equilibrium_state(self, x_d: float, u_d: float) -> np.ndarray:
        """The held command (the law has no state that moves)."""
        check_holding(u_d)
        return _HOLD_STATE.pack(u_held=self.u)


def run_joint(plant: JointPlant, controller, reference, t_end: float, *, torque=None,
              dt: float = 1e-3) -> SimulationResult:
    """One run of the joint (``t_end``, ``dt`` in s; ``torque``: t -> N m on the link, or None).

    A number as ``reference`` is an angle (rad) held from the start: the run starts at rest there (the
    engine would read a bare number as a step from 0 rad at t = 0 and start at 0). Warnings are not
    raised: callers read divergence and event storms from the result.
    """
    if isinstance(reference, (int, float, np.floating, np.integer)) and not isinstance(reference, bool):
        reference = Step(float(reference), 0.0, float(reference))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return simulate(plant, controller, reference, t_end=t_end, dt=dt, external_force=torque)


# -- gain -------------------------------------------------------------------------------
@dataclass(frozen=True)
class GainTuning:
    """The gain picked by :func:`tune_joint_gain`: ``k_bar`` in bar/(rad s), its step's t95 (s) and overshoot (%),
    every trial as ``(k_bar, t95_s or None, worst overshoot %)``; ``source``: ``"tuned"`` or ``"file"``
    (the preset's ``[control] k_i_bar_per_rad_s``, its step measured but not tuned)."""

    k_bar: float
    t95_s: float | None
    overshoot_pct: float
    trials: tuple[tuple[float, float | None, float], ...]
    source: str = "tuned"


def _trial(plant, k_bar, step, t_seg):
    lo, hi = step
    ref = StepSequence((0.0, 1.0, 1.0 + t_seg), (lo, hi, lo))
    segs = segment_metrics(run_joint(plant, joint_controller(plant, k_bar), ref, 1.0 + 2.0 * t_seg), reference=ref)
    moves = [s for s in segs if not s.zero_size]
    ok = all(s.settled for s in moves)
    t95 = max(s.t95_s for s in moves) if ok else None
    return t95, max(s.overshoot_pct for s in moves)


def tune_joint_gain(plant: JointPlant | None = None, *, step=None, t_seg: float = 5.0,
                    margin: float = GAIN_MARGIN, k_grid=None) -> GainTuning:
    """The joint's ``k_I`` (bar/(rad s)) by the single-muscle twin's rule, on a 0.2 rad step.

    The fastest 95 % response (the slower of up and down) among the gains
    whose steps settle within ``t_seg`` s with at most 2 % overshoot, and
    stay so at ``margin`` times the gain. Grid: 0.3 to 10 bar/(rad s),
    ratio 1.15, unless ``k_grid`` is given. ``plant`` None: the default
    preset's; ``step`` ``(low, high)`` in rad, None: the first step of the
    default preset's :func:`scenario` (give one for another plant).

    References
    ----------
    Tondu 2014, Section 3.2 ("quasi-absence of overshooting").
    """
    plant = joint_twin() if plant is None else plant
    step = scenario().steps[0] if step is None else step
    cache: dict[float, tuple] = {}

    def trial(k):
        if k not in cache:
            cache[k] = _trial(plant, k, step, t_seg)
        return cache[k]

    def ok(k):
        t95, os_ = trial(k)
        return t95 is not None and os_ <= OVERSHOOT_LIMIT_PCT

    grid = np.geomspace(0.3, 10.0, 26) if k_grid is None else np.asarray(k_grid, float)
    good = [float(k) for k in grid if ok(float(k)) and ok(float(k) * margin)]
    if not good:
        return GainTuning(math.nan, None, math.nan, tuple((k, *v) for k, v in sorted(cache.items())))
    best = min(good, key=lambda k: trial(k)[0])
    t95, os_ = trial(best)
    return GainTuning(best, t95, os_, tuple((k, *v) for k, v in sorted(cache.items())))


def preset_gain(preset=DEFAULT_PRESET, *, t_seg: float = 5.0) -> GainTuning:
    """The gain of ``preset``: its file's ``[control] k_i_bar_per_rad_s`` if it has one, else tuned.

    Either way on the preset's twin, on the first step of its :func:`scenario`.

    References
    ----------
    Tondu 2014, Section 3.2.
    """
    spec = joint_preset(preset)
    plant, step = joint_twin(preset=spec), scenario(spec).steps[0]
    if spec.k_i is None:
        return tune_joint_gain(plant, step=step, t_seg=t_seg)
    t95, os_ = _trial(plant, spec.k_i, step, t_seg)
    return GainTuning(float(spec.k_i), t95, os_, ((float(spec.k_i), t95, os_),), "file")


# -- steps --------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointStepRun:
    """One load and one step size: low, up to high at ``times[0]``, back down at ``times[1]`` (s).

    ``load_kg`` in kg, ``step`` ``(low, high)`` in rad, ``k_bar`` in bar/(rad s), ``preset`` the joint's
    name; ``segments`` are the run's step segments
    (:func:`~mckibben.analysis.metrics.segment_metrics`; angles in rad where
    the fields say m): 0 the hold at the low level (zero-size: the run starts there at rest), 1 the
    rise, 2 the fall.
    """

    load_kg: float
    step: tuple[float, float]
    k_bar: float
    times: tuple[float, float]
    result: SimulationResult
    segments: RunSegments
    preset: str = ""

    @property
    def rise(self):
        """Segment 1: up from low to high."""
        return self.segments[1]

    @property
    def fall(self):
        """Segment 2: back down from high to low."""
        return self.segments[2]

    @property
    def resolution_rad(self) -> float:
        """The encoder's angle quantum, rad."""
        return self.result.plant.resolution


def step_experiment(*, k_bar: float, preset=DEFAULT_PRESET, loads=JOINT_LOADS, steps=None,
                    p0_bar: float | None = None, t_seg: float = 8.0) -> tuple[JointStepRun, ...]:
    """Every step of ``steps`` (rad) at every load (kg) on ``preset``: ``t_seg`` s high, then ``t_seg`` s low.

    Each run starts at rest at the low level (the equilibrium start) and
    steps up after 1 s. ``steps`` None: the preset's :func:`scenario`
    (for these loads); ``k_bar`` in bar/(rad s), ``p0_bar`` in bar (None: the preset's).

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 6-8 for the single muscle).
    """
    spec = joint_preset(preset)
    steps = scenario(spec, loads).steps if steps is None else steps
    t_up, t_down = 1.0, 1.0 + t_seg
    runs = []
    for lo, hi in steps:
        ref = StepSequence((0.0, t_up, t_down), (lo, hi, lo))
        for load in loads:
            plant = joint_twin(p0_bar, load, preset=spec)
            res = run_joint(plant, joint_controller(plant, k_bar), ref, t_down + t_seg)
            runs.append(JointStepRun(float(load), (float(lo), float(hi)), float(k_bar), (t_up, t_down), res,
                                     segment_metrics(res, reference=ref), spec.name))
    return tuple(runs)


# -- sinusoids -----------------------------------------------------------------------------
@dataclass(frozen=True)
class JointSineRun:
    """Tracking ``offset + amplitude sin(2 pi f (t - t_hold))`` (rad, Hz, s) after a hold at the offset.

    Attributes
    ----------
    frequency_hz, load_kg, k_bar : float
        Hz, kg, bar/(rad s).
    offset_rad, amplitude_rad, t_hold_s : float
    result : SimulationResult
    t, error : ndarray
        The analysed samples (every period after the first), s, and ``theta_d - theta`` there, rad.
    max_abs_error_rad, rms_error_rad : float
    gain : float
        Amplitude of ``theta`` over that of ``theta_d`` at ``f`` (least squares over the analysed periods).
    phase_lag_deg : float
        How far ``theta`` lags ``theta_d`` at ``f``, degrees (positive: behind), unwrapped along the
        frequencies as on a Bode plot (:func:`unwrap_lags`): the lowest in [-90, 270), each next one on
        the branch nearest the lag below it (the loop's lag grows past 270 deg near the link's resonance).
    preset : str
    """

    frequency_hz: float
    load_kg: float
    k_bar: float
    offset_rad: float
    amplitude_rad: float
    t_hold_s: float
    result: SimulationResult
    t: np.ndarray
    error: np.ndarray
    max_abs_error_rad: float
    rms_error_rad: float
    gain: float
    phase_lag_deg: float
    preset: str = ""


def harmonic(t, y, frequency: float) -> tuple[float, float]:
    """``(amplitude, phase)`` of ``y`` (any unit) at ``frequency`` (Hz) over times ``t`` (s), least squares
    with an offset: ``y ~ c + A sin(2 pi f t + phi)``; phase in rad."""
    w = 2.0 * np.pi * frequency * np.asarray(t, float)
    basis = np.column_stack((np.sin(w), np.cos(w), np.ones_like(w)))
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(y, float), rcond=None)
    return float(math.hypot(a, b)), float(math.atan2(b, a))


def _sine_reference(offset: float, amplitude: float, frequency: float, t_hold: float) -> CallableReference:
    def sine(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < t_hold, offset, offset + amplitude * np.sin(2.0 * np.pi * frequency * (t - t_hold)))

    return CallableReference(sine)


def sine_experiment(*, k_bar: float, preset=DEFAULT_PRESET, frequencies=SINE_FREQUENCIES, loads=(0.0,),
                    offset: float | None = None, amplitude: float | None = None, periods: int = 3,
                    t_hold: float = 1.0, p0_bar: float | None = None) -> tuple[JointSineRun, ...]:
    """Track ``periods`` periods at each frequency (Hz) and load (kg); analyse all but the first period.

    ``offset``, ``amplitude`` in rad (None: the preset's :func:`scenario`),
    ``t_hold`` s, ``k_bar`` bar/(rad s), ``p0_bar`` bar (None: the preset's).

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 9a, 10 for the single muscle).
    """
    if isinstance(periods, bool) or not isinstance(periods, (int, np.integer)) or periods < 2:
        raise ParameterError(f"`periods` must be a whole number >= 2 (the first period is not analysed); "
                             f"got {periods!r}")
    spec = joint_preset(preset)
    if offset is None or amplitude is None:
        sc = scenario(spec, loads)
        offset = sc.centre if offset is None else offset
        amplitude = sc.sine_amplitude if amplitude is None else amplitude
    runs = []
    for f in frequencies:
        f = validate_positive("frequencies[i]", f, "Hz")
        T = 1.0 / f
        ref = _sine_reference(offset, amplitude, f, t_hold)
        for load in loads:
            plant = joint_twin(p0_bar, load, preset=spec)
            res = run_joint(plant, joint_controller(plant, k_bar), ref, t_hold + periods * T)
            runs.append(_sine_run(res, f, load, k_bar, offset, amplitude, t_hold, spec.name))
    return unwrap_lags(runs)


def unwrap_lags(runs) -> tuple[JointSineRun, ...]:
    """``runs`` with each load's phase lags (deg) unwrapped along its frequencies (Hz), in the runs' order.

    A least-squares phase is known modulo 360 deg: per load, in ascending
    frequency, each lag is moved by whole turns to the branch nearest the
    lag at the next lower frequency (the lowest stays in [-90, 270)).
    """
    out = list(runs)
    for load in dict.fromkeys(r.load_kg for r in out):
        prev = None
        for i in sorted((i for i, r in enumerate(out) if r.load_kg == load), key=lambda i: out[i].frequency_hz):
            lag = out[i].phase_lag_deg
            if prev is not None:
                lag = prev + (lag - prev + 180.0) % 360.0 - 180.0
            out[i] = dataclasses.replace(out[i], phase_lag_deg=float(lag))
            prev = lag
    return tuple(out)


def _sine_run(res, f, load, k_bar, offset, amplitude, t_hold, name) -> JointSineRun:
    """The analysed run: every sample after the first period."""
    sel = res.t >= t_hold + 1.0 / f
    t, e = res.t[sel], (res.x_ref - res.x)[sel]
    amp, ph = harmonic(t - t_hold, res.x[sel], f)
    return JointSineRun(float(f), float(load), float(k_bar), float(offset), float(amplitude), float(t_hold), res,
                        t, e, float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e))), amp / amplitude,
                        (90.0 - math.degrees(ph)) % 360.0 - 90.0, name)


# -- perturbation ---------------------------------------------------------------------------
@dataclass(frozen=True)
class JointPerturbation:
    """Holding an angle while a hand loads the link with a torque, then lets go.

    Attributes
    ----------
    theta_rad, torque_Nm, load_kg, k_bar, p0_bar : float
        The held angle (rad), the hand's torque (N m, positive raising the
        angle), the load (kg), the gain (bar/(rad s)), ``P0`` (bar).
    hold : (float, float)
        When the hand holds the link, s.
    result : SimulationResult
    deviation : ndarray
        ``theta - theta_d``, rad (the undisturbed run holds ``theta_d`` to the encoder's resolution).
    open_loop_deflection_rad : float
        What the torque would deflect the joint at the holding pressures
        without control: ``torque / S`` (closed-form stiffness), rad.
    peak_held_rad, peak_after_release_rad : float
        Largest ``|deviation|`` while held and after the release, rad.
    recovery_held_s, recovery_release_s : float or None
        Time from the catch (from the release) until ``|deviation|`` stays
        below :data:`RECOVERY_BAND_RAD` until the release (the end), s; None if it never does.
    stable : bool
        Not diverged, and back within the band after the release until the end.
    preset : str
    """

    theta_rad: float
    torque_Nm: float
    load_kg: float
    k_bar: float
    p0_bar: float
    hold: tuple[float, float]
    result: SimulationResult
    deviation: np.ndarray
    open_loop_deflection_rad: float
    peak_held_rad: float
    peak_after_release_rad: float
    recovery_held_s: float | None
    recovery_release_s: float | None
    stable: bool
    preset: str = ""


def _recovery(t, d, t0, t1, band) -> float | None:
    """Time after ``t0`` (s) from which ``|d|`` stays below ``band`` until ``t1``; None if it is out at ``t1``."""
    sel = (t >= t0) & (t <= t1)
    tt, out = t[sel], np.abs(d[sel]) > band
    if out[-1]:
        return None
    idx = np.nonzero(out)[0]
    return 0.0 if idx.size == 0 else float(tt[idx[-1] + 1] - t0)


def _holding_stiffness(plant: JointPlant, theta: float) -> float:
    """The closed-form stiffness (N m/rad) at ``theta`` (rad) under the pressures that hold it."""
    _, u = plant.equilibrium_start(theta)
    return float(plant.joint.stiffness(theta, *plant.pressures(u)))


def perturbation_experiment(*, k_bar: float, preset=DEFAULT_PRESET, theta: float | None = None,
                            torque: float | None = None, hold: tuple[float, float] = (3.0, 6.0),
                            t_end: float = 12.0, load_kg: float = 0.0, p0_bar: float | None = None,
                            band: float = RECOVERY_BAND_RAD) -> JointPerturbation:
    """Hold ``theta`` (rad); a hand applies ``torque`` (N m) over ``hold`` (s) and lets go; run to ``t_end`` s.

    ``theta`` None: the middle of the preset's :func:`scenario`; ``torque``
    None: the one that would push the uncontrolled joint down by
    :data:`PERTURBATION_DEFLECTION_RAD` (``-S`` times it, ``S`` the
    closed-form stiffness at the holding pressures).

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 9b, 10d: the load caught and released, single muscle).
    """
    t0, t1 = (validate_nonnegative("hold[0]", hold[0], "s"), validate_positive("hold[1]", hold[1], "s"))
    if not t0 < t1 < t_end:
        raise ParameterError(f"`hold` must satisfy hold[0] < hold[1] < t_end = {t_end:g} s; got {hold!r}")
    spec = joint_preset(preset)
    plant = joint_twin(p0_bar, load_kg, preset=spec)
    theta = scenario(spec, (load_kg,)).centre if theta is None else float(theta)
    stiff = _holding_stiffness(plant, theta)
    torque = -PERTURBATION_DEFLECTION_RAD * stiff if torque is None else float(torque)

    def hand(t):
        return np.where((t >= t0) & (t < t1), torque, 0.0)

    res = run_joint(plant, joint_controller(plant, k_bar), theta, t_end, torque=hand)
    d = res.x - theta
    held, after = (res.t >= t0) & (res.t < t1), res.t >= t1
    rec_release = _recovery(res.t, d, t1, res.t[-1], band)
    return JointPerturbation(theta, torque, float(load_kg), float(k_bar), float(plant.p0_at(0.0)) / BAR, (t0, t1),
                             res, d, torque / stiff, float(np.max(np.abs(d[held]))),
                             float(np.max(np.abs(d[after]))), _recovery(res.t, d, t0, t1 - res.dt, band),
                             rec_release, bool(not res.diverged and rec_release is not None), spec.name)


# -- stiffness --------------------------------------------------------------------------------
@dataclass(frozen=True)
class StiffnessRow:
    """The joint's stiffness at one ``P0``, measured by a slow torque ramp, open and closed loop.

    Attributes
    ----------
    p0_bar : float
        bar.
    theta_rad : float
        Where the ramp starts: the open-loop rest at ``P1 = P2 = P0``
        (:meth:`AntagonisticJoint.equilibrium`), rad; the closed loop holds it.
    torque_max_Nm, ramp_s : float
        The ramp: 0 to ``torque_max_Nm`` (N m) over ``ramp_s`` (s), then held.
    friction_torque_Nm : float
        The sleeves' static friction torque at ``P1 = P2 = P0``, N m: the
        open-loop joint does not move below it (the ramp goes this far
        beyond it by ``torque_span``).
    closed_form_Nm_per_rad : float
        ``S`` at ``theta_rad``, ``P1 = P2 = P0`` (:meth:`AntagonisticJoint.stiffness`;
        ``2 K2 (P0 - P_th) + G cos(theta_s - theta_g)`` where that angle is the symmetric one), N m/rad.
    open_loop_Nm_per_rad : float
        ``1 / (d theta / d tau)`` fitted on the open-loop run (constant
        pressures ``P0``) while the link slides, N m/rad.
    open_loop_error : float
        ``open_loop / closed_form - 1``.
    open_loop, closed_loop : SimulationResult
    torque : ndarray
        The ramp at the output samples, N m.
    closed_loop_deviation_rad : float
        ``|theta - theta_d|`` at the end of the ramp under integral control, rad.
    closed_loop_apparent_Nm_per_rad : float
        ``torque_max / closed_loop_deviation``, N m/rad (inf if no deviation is measured): finite only
        because the integral needs time to answer a ramp; its steady stiffness is infinite in theory.
    closed_loop_steady_rad : float
        Largest ``|theta - theta_d|`` over the last second, the torque held ``hold_s`` s, rad:
        the integral's answer once it has had time (stiction makes it slow: the link only moves
        back once the pressures have turned the static torque through twice the friction torque).
    preset : str
    """

    p0_bar: float
    theta_rad: float
    torque_max_Nm: float
    ramp_s: float
    friction_torque_Nm: float
    closed_form_Nm_per_rad: float
    open_loop_Nm_per_rad: float
    open_loop_error: float
    open_loop: SimulationResult
    closed_loop: SimulationResult
    torque: np.ndarray
    closed_loop_deviation_rad: float
    closed_loop_apparent_Nm_per_rad: float
    closed_loop_steady_rad: float
    preset: str = ""


def friction_torque(plant: JointPlant, p1: float, p2: float) -> float:
    """The sleeves' static friction torque, N m, at pressures ``p1``, ``p2`` (Pa): ``R F_ref r_s (u1 + u2)``.

    References
    ----------
    Tondu 2014, Eq. (6) (the friction scaled by the pressure).
    """
    law = plant.friction
    if law is None or not hasattr(law, "static_limit"):
        return 0.0
    u1, u2 = max(p1, 0.0) / plant.p_max, max(p2, 0.0) / plant.p_max
    return plant.joint.pulley_radius * float(law.static_limit(u1) + law.static_limit(u2))


def _ramp_plan(plant: JointPlant, torque_span: float | None) -> tuple[float, float, float, float]:
    """``(theta, S, tau_f, tau_max)`` of the ramp at the plant's ``P0``: the rest at equal pressures (rad),
    the closed-form stiffness there (N m/rad), the friction torque and the ramp's top (N m)."""
    p0 = float(plant.p0_at(0.0))
    theta = plant.joint.equilibrium(p0, p0)
    s_form = float(plant.joint.stiffness(theta, p0, p0))
    tau_f = friction_torque(plant, p0, p0)
    span = STIFFNESS_DEFLECTION_RAD * s_form if torque_span is None else validate_positive(
        "torque_span", torque_span, "N m")
    return float(theta), s_form, tau_f, tau_f + span


def _ramp(t0: float, ramp: float, tau_max: float):
    def torque(t):
        return tau_max * np.clip((np.asarray(t, float) - t0) / ramp, 0.0, 1.0)

    return torque


def _open_loop_slope(res: SimulationResult, tau: np.ndarray, lo: float, hi: float) -> float:
    """``d theta / d tau`` (rad/(N m)) fitted where ``lo <= tau <= hi`` (N m) on the rising ramp."""
    rising = np.concatenate(([False], np.diff(tau) > 0.0))
    sel = rising & (tau >= lo) & (tau <= hi)
    return float(np.polyfit(tau[sel], res.x[sel], 1)[0])


def stiffness_row(p0_bar: float, *, k_bar: float, preset=DEFAULT_PRESET, torque_span: float | None = None,
                  ramp_s: float = 5.0, hold_s: float = 10.0, friction: bool = True) -> StiffnessRow:
    """One ``P0`` (bar) of :func:`stiffness_experiment` (``torque_span`` N m, ``ramp_s``, ``hold_s`` s)."""
    spec = joint_preset(preset)
    plant = joint_twin(p0_bar, 0.0, preset=spec, friction=friction)
    theta, s_form, tau_f, tau_max = _ramp_plan(plant, torque_span)
    span = tau_max - tau_f
    t0 = 1.0
    t_end = t0 + ramp_s + hold_s
    fn = _ramp(t0, validate_positive("ramp_s", ramp_s, "s"), tau_max)
    opened = run_joint(plant, HoldCommand(0.5, period=joint_controller(plant, k_bar).period), theta, t_end,
                       torque=fn)
    closed = run_joint(plant, joint_controller(plant, k_bar), theta, t_end, torque=fn)
    tau = fn(opened.t)
    s_open = 1.0 / _open_loop_slope(opened, tau, tau_f + 0.25 * span, tau_max)
    end = int(np.argmin(np.abs(closed.t - (t0 + ramp_s))))
    dev = abs(float(closed.x[end]) - theta)
    steady = float(np.max(np.abs(closed.x[closed.t >= closed.t[-1] - 1.0] - theta)))
    return StiffnessRow(float(p0_bar), float(theta), tau_max, float(ramp_s), tau_f, s_form, s_open,
                        s_open / s_form - 1.0, opened, closed, tau, dev, tau_max / dev if dev > 0.0 else math.inf,
                        steady, spec.name)


def stiffness_experiment(*, k_bar: float, preset=DEFAULT_PRESET, p0_levels=None, torque_span: float | None = None,
                         ramp_s: float = 5.0, hold_s: float = 10.0, friction: bool = True) -> tuple[StiffnessRow, ...]:
    """The joint's stiffness against ``P0`` (bar): a slow torque ramp from the rest at equal pressures.

    At each ``P0`` (None: :func:`p0_levels` of the preset) the link rests
    at ``theta_eq(P0, P0)``; the ramp rises from 0 at 1 s to the sleeves'
    static friction torque plus ``torque_span`` (N m; None: ``S`` times
    :data:`STIFFNESS_DEFLECTION_RAD`) over ``ramp_s`` (s), then holds for
    ``hold_s`` (s). Open loop (both muscles held at ``P0``) the slope of
    ``theta`` against the torque while the link slides gives ``1 / S``
    (a friction that stays constant while it slides only shifts the line);
    closed loop (``k_bar``, bar/(rad s)) the integral action brings the angle
    back, so only an apparent stiffness during the ramp is measured.

    References
    ----------
    Tondu 2014, Section 4 (the stiffness set by the co-contraction); Eq. (7).
    """
    spec = joint_preset(preset)
    levels = _p0_levels(spec) if p0_levels is None else p0_levels
    return tuple(stiffness_row(p, k_bar=k_bar, preset=spec, torque_span=torque_span, ramp_s=ramp_s, hold_s=hold_s,
                               friction=friction) for p in levels)


# -- stability ------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointStabilityRun:
    """The largest stable ``k_I`` over ``P0`` and the load, and the gain's margin at the nominal point.

    Attributes
    ----------
    preset : str
    k_bar : float
        The gain in use, bar/(rad s).
    theta_rad : float
        The angle of the map and of the nominal point (the scenario's middle at no load), rad.
    p0_bar : float
        The nominal ``P0`` (the preset's), bar; the nominal load is 0 kg.
    map : JointStabilityMap
        :func:`~mckibben.analysis.joint_stability.stability_map` (Pa/(rad s)), the linear bound
        sampled at the controller's period.
    closed_form_bar, linear_bar : float
        The two bounds at the nominal point, bar/(rad s).
    pulling : ndarray of bool or None
        Per cell of the map (``P0`` by load): True where both holding pressures lie above the
        muscles' threshold (a double-effect joint there); False where one muscle is slack or the
        angle cannot be held.
    """

    preset: str
    k_bar: float
    theta_rad: float
    p0_bar: float
    map: JointStabilityMap
    closed_form_bar: float
    linear_bar: float
    pulling: np.ndarray | None = None

    @property
    def margin_linear(self) -> float:
        """``linear_bar / k_bar``: how many times the gain may grow before the sampled loop goes unstable."""
        return self.linear_bar / self.k_bar

    @property
    def margin_closed_form(self) -> float:
        """``closed_form_bar / k_bar`` (the ideal joint's Routh-Hurwitz bound)."""
        return self.closed_form_bar / self.k_bar


def stability_experiment(*, k_bar: float, preset=DEFAULT_PRESET, p0_values_bar=None, loads=MAP_LOADS_KG,
                         theta: float | None = None) -> JointStabilityRun:
    """The stability map of ``preset`` over ``P0`` (bar; None: :data:`MAP_P0_FRACTIONS` of ``max_bar``) and
    loads (kg) at ``theta`` (rad; None: the scenario's middle at no load), and the margin of ``k_bar``
    (bar/(rad s)) at the preset's ``P0`` without load.

    References
    ----------
    Tondu 2014, Section 2.3 (the muscle's bound, Eq. (17)), Section 4.
    """
    spec = joint_preset(preset)
    plant = joint_twin(preset=spec)
    theta = scenario(spec, (0.0,)).centre if theta is None else float(theta)
    ctl = joint_controller(plant, k_bar)
    p0s = [f * spec.p_max_bar for f in MAP_P0_FRACTIONS] if p0_values_bar is None else list(p0_values_bar)
    m = stability_map(plant, np.asarray(p0s, float) * BAR, loads, theta, controller=ctl)
    closed = ki_max_closed_form(plant, theta) / BAR
    linear = ki_max_linear(plant, theta, controller=ctl) / BAR
    pulling = np.array([[_both_pull(joint_twin(p, load, preset=spec), theta) for load in loads] for p in p0s])
    return JointStabilityRun(spec.name, float(k_bar), theta, spec.p0 / BAR, m, closed, linear, pulling)


def _both_pull(plant: JointPlant, theta: float) -> bool:
    """Whether both pressures that hold ``theta`` (rad) lie above the threshold and below full scale."""
    try:
        _, u = plant.equilibrium_start(theta)
    except ParameterError:
        return False
    p_th = plant.joint.pressure_threshold
    return all(p_th < p < plant.p_max for p in plant.pressures(u))
