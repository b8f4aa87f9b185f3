"""The antagonistic joint's experiments on its twin (the joint's Figs. 6-10). Data only.

The paper (Tondu 2014, Section 4) only announces the antagonistic joint:
it gives no joint experiment and no joint number, so everything here is a
prediction of the model, not a reproduction. Scenarios, each on the twin
(:func:`joint_twin`: two pneumatic chains, textile sleeve friction per
muscle, an encoder, stops) under the sampled integral action (10 ms):

* steps of +-0.2 and +-0.5 rad, up and back down, under several loads at
  the link, measured per segment (:func:`step_experiment`);
* sinusoid tracking at 0.1, 0.5 and 1 Hz: error, gain and phase lag
  (:func:`sine_experiment`);
* a torque on the link caught and released (a hand holding it): deviation,
  recovery, stability (:func:`perturbation_experiment`);
* stiffness against ``P0`` from a slow external torque ramp, open loop
  (constant pressures ``P0``, ``P0``: against the closed form
  ``2 K2 P0 + G``) and closed loop (integral action: infinite in theory; the
  apparent stiffness is measured) (:func:`stiffness_experiment`).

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
import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from .._validate import validate_interval, validate_nonnegative, validate_positive
from ..analysis.metrics import RunSegments, segment_metrics
from ..control.base import Controller, check_holding
from ..control.integral import IntegralController
from ..control.reference import CallableReference, StepSequence
from ..errors import ParameterError
from ..layout import Layout
from ..models.friction import from_ratios
from ..models.joint import AntagonisticJoint
from ..models.joint_plant import JointPlant
from ..models.mckibben import BAR, TonduLopezMuscle
from ..models.pneumatics import PneumaticChain
from ..sim.engine import SimulationResult, SimulationWarning, simulate

__all__ = [
    "TWIN_SOURCE",
    "JOINT_LOADS",
    "STEPS_RAD",
    "SINE_FREQUENCIES",
    "P0_LEVELS_BAR",
    "CONTROL_PERIOD_S",
    "ENCODER_COUNTS",
    "RECOVERY_BAND_RAD",
    "joint_twin",
    "joint_controller",
    "HoldCommand",
    "run_joint",
    "GainTuning",
    "tune_joint_gain",
    "JointStepRun",
    "step_experiment",
    "JointSineRun",
    "harmonic",
    "sine_experiment",
    "JointPerturbation",
    "perturbation_experiment",
    "StiffnessRow",
    "friction_torque",
    "stiffness_row",
    "stiffness_experiment",
]

TWIN_SOURCE = (
    "muscles l0 = 0.185 m, r0 = 0.0085 m, alpha0 = 20 deg, k = 1.25; eps0 = 0.15, R = 0.015 m, "
    "I = 0.0036 kg m^2 (the LAAS-CNRS elbow, gkharish/pneumaticarm7R); assumed: link 0.5 kg at 0.12 m, "
    "viscous 0.05 N m s/rad, stops -0.03 and 1.5 rad, textile sleeve friction F_s/F_ref = 0.01, "
    "F_k/F_ref = 0.02, v_k = 0.01 m/s, the single-muscle twin's pneumatic chain per muscle, "
    "a 4096-count encoder"
)
"""Where the twin's numbers come from, and which are our assumptions (the report prints it)."""
JOINT_LOADS = (0.0, 0.5, 1.0)
"""Point loads at the link's centre of mass for the steps, kg."""
STEPS_RAD = ((0.3, 0.5), (0.2, 0.7))
"""``(low, high)`` of the +-0.2 and +-0.5 rad steps (up, then back down), rad."""
SINE_FREQUENCIES = (0.1, 0.5, 1.0)
"""Tracking frequencies, Hz."""
P0_LEVELS_BAR = (1.0, 2.0, 3.0, 4.0)
"""Co-contraction pressures of the stiffness experiment, bar (gauge)."""
CONTROL_PERIOD_S = 0.01
"""The integral action's sampling period on the twin, s."""
ENCODER_COUNTS = 4096
"""Counts per joint revolution of the twin's encoder (our assumption: 1.53 mrad)."""
RECOVERY_BAND_RAD = 0.005
"""Deviation under which the perturbed joint counts as recovered, rad (about 3 encoder counts)."""
OVERSHOOT_LIMIT_PCT = 2.0
"""Largest overshoot of an acceptable step when the gain is tuned, % (the single-muscle twin's rule)."""
GAIN_MARGIN = 1.5
"""The tuned gain, multiplied by this, must still give acceptable steps (the single-muscle twin's rule)."""


def joint_twin(p0_bar: float = 2.0, load_kg: float = 0.0, *, friction: bool = True,
               encoder_counts: int = ENCODER_COUNTS) -> JointPlant:
    """The joint twin of these experiments (see :data:`TWIN_SOURCE`), at ``P0`` (bar) with a load (kg).

    ``friction=False`` leaves the sleeve friction out (the viscous joint
    friction stays). Until a preset ``laas-elbow`` is loaded from a file,
    this function is the one place the twin is built.

    References
    ----------
    Tondu 2014, Section 4; Section 3.2 (the pneumatic chain), Eq. (6) (friction scaled by the pressure).
    """
    p0 = validate_nonnegative("p0_bar", p0_bar, "bar")
    muscle = TonduLopezMuscle(0.185, 0.0085, 20.0, 1.25)
    joint = AntagonisticJoint(muscle, 0.015, 0.15, 0.0036, link_mass=0.5, link_com=0.12, viscous=0.05,
                              load_mass=validate_nonnegative("load_kg", load_kg, "kg"), stops=(-0.03, 1.5))
    plant = JointPlant(joint, p0 * BAR, pneumatics=PneumaticChain(), encoder_counts=encoder_counts,
                       period=CONTROL_PERIOD_S, name="joint twin")
    if not friction:
        return plant
    law = from_ratios("textile", plant.f_ref, fs_ratio=0.01, fk_ratio=0.02, vk=0.01)
    return dataclasses.replace(plant, friction=law)


def joint_controller(plant: JointPlant, k_bar: float) -> IntegralController:
    """The sampled integral action ``dP = k_I int (theta_d - theta) dt`` with ``k_I`` in bar/(rad s).

    No lag of its own (the twin's pneumatics are the lag), period
    :data:`CONTROL_PERIOD_S`.

    References
    ----------
    Tondu 2014, Eq. (7), on the pressure difference of the joint.
    """
    k = validate_positive("k_bar", k_bar, "bar/(rad s)")
    return IntegralController(k_i=plant.controller_gain(k * BAR), lag=0.0, period=CONTROL_PERIOD_S)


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

    Warnings are not raised: callers read divergence and event storms from the result.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return simulate(plant, controller, reference, t_end=t_end, dt=dt, external_force=torque)


# -- gain -------------------------------------------------------------------------------
@dataclass(frozen=True)
class GainTuning:
    """The gain picked by :func:`tune_joint_gain`: ``k_bar`` in bar/(rad s), its step's t95 (s) and overshoot (%),
    every trial as ``(k_bar, t95_s or None, worst overshoot %)``."""

    k_bar: float
    t95_s: float | None
    overshoot_pct: float
    trials: tuple[tuple[float, float | None, float], ...]


def _trial(plant, k_bar, step, t_seg):
    lo, hi = step
    ref = StepSequence((0.0, 1.0, 1.0 + t_seg), (lo, hi, lo))
    segs = segment_metrics(run_joint(plant, joint_controller(plant, k_bar), ref, 1.0 + 2.0 * t_seg), reference=ref)
    moves = [s for s in segs if not s.zero_size]
    ok = all(s.settled for s in moves)
    t95 = max(s.t95_s for s in moves) if ok else None
    return t95, max(s.overshoot_pct for s in moves)


def tune_joint_gain(plant: JointPlant | None = None, *, step=STEPS_RAD[0], t_seg: float = 5.0,
                    margin: float = GAIN_MARGIN, k_grid=None) -> GainTuning:
    """The joint's ``k_I`` (bar/(rad s)) by the single-muscle twin's rule, on the +-0.2 rad step.

    The fastest 95 % response (the slower of up and down) among the gains
    whose steps settle within ``t_seg`` s with at most 2 % overshoot, and
    stay so at ``margin`` times the gain. Grid: 0.3 to 10 bar/(rad s),
    ratio 1.15, unless ``k_grid`` is given.

    References
    ----------
    Tondu 2014, Section 3.2 ("quasi-absence of overshooting").
    """
    plant = joint_twin() if plant is None else plant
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


# -- steps --------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointStepRun:
    """One load and one step size: low, up to high at ``times[0]``, back down at ``times[1]`` (s).

    ``load_kg`` in kg, ``step`` ``(low, high)`` in rad, ``k_bar`` in bar/(rad s); ``segments`` are the
    run's step segments (:func:`~mckibben.analysis.metrics.segment_metrics`; angles in rad where
    the fields say m): 0 the hold at the low level (zero-size: the run starts there at rest), 1 the
    rise, 2 the fall.
    """

    load_kg: float
    step: tuple[float, float]
    k_bar: float
    times: tuple[float, float]
    result: SimulationResult
    segments: RunSegments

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


def step_experiment(*, k_bar: float, loads=JOINT_LOADS, steps=STEPS_RAD, p0_bar: float = 2.0,
                    t_seg: float = 8.0) -> tuple[JointStepRun, ...]:
    """Every step of ``steps`` (rad) at every load (kg): ``t_seg`` s high, then ``t_seg`` s low again.

    Each run starts at rest at the low level (the equilibrium start) and
    steps up after 1 s. ``k_bar`` in bar/(rad s), ``p0_bar`` in bar.

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 6-8 for the single muscle).
    """
    t_up, t_down = 1.0, 1.0 + t_seg
    runs = []
    for lo, hi in steps:
        ref = StepSequence((0.0, t_up, t_down), (lo, hi, lo))
        for load in loads:
            plant = joint_twin(p0_bar, load)
            res = run_joint(plant, joint_controller(plant, k_bar), ref, t_down + t_seg)
            runs.append(JointStepRun(float(load), (lo, hi), float(k_bar), (t_up, t_down), res,
                                     segment_metrics(res, reference=ref)))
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
        How far ``theta`` lags ``theta_d`` at ``f``, degrees, in [-90, 270) (positive: behind).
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


def sine_experiment(*, k_bar: float, frequencies=SINE_FREQUENCIES, loads=(0.0,), offset: float = 0.5,
                    amplitude: float = 0.3, periods: int = 3, t_hold: float = 1.0,
                    p0_bar: float = 2.0) -> tuple[JointSineRun, ...]:
    """Track ``periods`` periods at each frequency (Hz) and load (kg); analyse all but the first period.

    ``offset``, ``amplitude`` in rad, ``t_hold`` s, ``k_bar`` bar/(rad s), ``p0_bar`` bar.

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 9a, 10 for the single muscle).
    """
    if isinstance(periods, bool) or not isinstance(periods, (int, np.integer)) or periods < 2:
        raise ParameterError(f"`periods` must be a whole number >= 2 (the first period is not analysed); "
                             f"got {periods!r}")
    runs = []
    for f in frequencies:
        f = validate_positive("frequencies[i]", f, "Hz")
        T = 1.0 / f
        ref = _sine_reference(offset, amplitude, f, t_hold)
        for load in loads:
            plant = joint_twin(p0_bar, load)
            res = run_joint(plant, joint_controller(plant, k_bar), ref, t_hold + periods * T)
            sel = res.t >= t_hold + T
            t, e = res.t[sel], (res.x_ref - res.x)[sel]
            amp, ph = harmonic(t - t_hold, res.x[sel], f)
            runs.append(JointSineRun(float(f), float(load), float(k_bar), float(offset), float(amplitude),
                                     float(t_hold), res, t, e, float(np.max(np.abs(e))),
                                     float(np.sqrt(np.mean(e * e))), amp / amplitude,
                                     (90.0 - math.degrees(ph)) % 360.0 - 90.0))
    return tuple(runs)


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


def _recovery(t, d, t0, t1, band) -> float | None:
    """Time after ``t0`` (s) from which ``|d|`` stays below ``band`` until ``t1``; None if it is out at ``t1``."""
    sel = (t >= t0) & (t <= t1)
    tt, out = t[sel], np.abs(d[sel]) > band
    if out[-1]:
        return None
    idx = np.nonzero(out)[0]
    return 0.0 if idx.size == 0 else float(tt[idx[-1] + 1] - t0)


def perturbation_experiment(*, k_bar: float, theta: float = 0.5, torque: float = -0.5,
                            hold: tuple[float, float] = (3.0, 6.0), t_end: float = 12.0, load_kg: float = 0.0,
                            p0_bar: float = 2.0, band: float = RECOVERY_BAND_RAD) -> JointPerturbation:
    """Hold ``theta`` (rad); a hand applies ``torque`` (N m) over ``hold`` (s) and lets go; run to ``t_end`` s.

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 9b, 10d: the load caught and released, single muscle).
    """
    t0, t1 = (validate_nonnegative("hold[0]", hold[0], "s"), validate_positive("hold[1]", hold[1], "s"))
    if not t0 < t1 < t_end:
        raise ParameterError(f"`hold` must satisfy hold[0] < hold[1] < t_end = {t_end:g} s; got {hold!r}")
    plant = joint_twin(p0_bar, load_kg)

    def hand(t):
        return np.where((t >= t0) & (t < t1), torque, 0.0)

    res = run_joint(plant, joint_controller(plant, k_bar), float(theta), t_end, torque=hand)
    d = res.x - theta
    _, u = plant.equilibrium_start(theta)
    stiff = float(plant.joint.stiffness(theta, *plant.pressures(u)))
    held, after = (res.t >= t0) & (res.t < t1), res.t >= t1
    rec_release = _recovery(res.t, d, t1, res.t[-1], band)
    return JointPerturbation(float(theta), float(torque), float(load_kg), float(k_bar), float(p0_bar), (t0, t1),
                             res, d, torque / stiff, float(np.max(np.abs(d[held]))),
                             float(np.max(np.abs(d[after]))), _recovery(res.t, d, t0, t1 - res.dt, band),
                             rec_release, bool(not res.diverged and rec_release is not None))


# -- stiffness --------------------------------------------------------------------------------
@dataclass(frozen=True)
class StiffnessRow:
    """The joint's stiffness at one ``P0``, measured by a slow torque ramp, open and closed loop.

    Attributes
    ----------
    p0_bar : float
        bar.
    torque_max_Nm, ramp_s : float
        The ramp: 0 to ``torque_max_Nm`` (N m) over ``ramp_s`` (s), then held.
    friction_torque_Nm : float
        The sleeves' static friction torque at ``P1 = P2 = P0``, N m: the
        open-loop joint does not move below it (the ramp goes this far
        beyond it by ``torque_span``).
    closed_form_Nm_per_rad : float
        ``S = 2 K2 P0 + G`` at ``theta = 0`` (:meth:`AntagonisticJoint.stiffness`), N m/rad.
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
    """

    p0_bar: float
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


def _ramp(t0: float, ramp: float, tau_max: float):
    def torque(t):
        return tau_max * np.clip((np.asarray(t, float) - t0) / ramp, 0.0, 1.0)

    return torque


def _open_loop_slope(res: SimulationResult, tau: np.ndarray, lo: float, hi: float) -> float:
    """``d theta / d tau`` (rad/(N m)) fitted where ``lo <= tau <= hi`` (N m) on the rising ramp."""
    rising = np.concatenate(([False], np.diff(tau) > 0.0))
    sel = rising & (tau >= lo) & (tau <= hi)
    return float(np.polyfit(tau[sel], res.x[sel], 1)[0])


def stiffness_row(p0_bar: float, *, k_bar: float, torque_span: float = 0.3, ramp_s: float = 5.0,
                  hold_s: float = 10.0, friction: bool = True) -> StiffnessRow:
    """One ``P0`` (bar) of :func:`stiffness_experiment` (``torque_span`` N m, ``ramp_s``, ``hold_s`` s)."""
    plant = joint_twin(p0_bar, 0.0, friction=friction)
    p0 = p0_bar * BAR
    tau_f = friction_torque(plant, p0, p0)
    tau_max = tau_f + validate_positive("torque_span", torque_span, "N m")
    t0 = 1.0
    t_end = t0 + ramp_s + hold_s
    fn = _ramp(t0, validate_positive("ramp_s", ramp_s, "s"), tau_max)
    opened = run_joint(plant, HoldCommand(0.5), 0.0, t_end, torque=fn)
    closed = run_joint(plant, joint_controller(plant, k_bar), 0.0, t_end, torque=fn)
    tau = fn(opened.t)
    slope = _open_loop_slope(opened, tau, tau_f + 0.25 * torque_span, tau_max)
    s_form = float(plant.joint.stiffness(0.0, p0, p0))
    s_open = 1.0 / slope
    end = int(np.argmin(np.abs(closed.t - (t0 + ramp_s))))
    dev = abs(float(closed.x[end]))
    steady = float(np.max(np.abs(closed.x[closed.t >= closed.t[-1] - 1.0])))
    return StiffnessRow(float(p0_bar), tau_max, float(ramp_s), tau_f, s_form, s_open, s_open / s_form - 1.0,
                        opened, closed, tau, dev, tau_max / dev if dev > 0.0 else math.inf, steady)


def stiffness_experiment(*, k_bar: float, p0_levels=P0_LEVELS_BAR, torque_span: float = 0.3,
                         ramp_s: float = 5.0, hold_s: float = 10.0, friction: bool = True) -> tuple[StiffnessRow, ...]:
    """The joint's stiffness against ``P0`` (bar): a slow torque ramp at ``theta_d = 0``, open and closed loop.

    The ramp rises from 0 at 1 s to the sleeves' static friction torque
    plus ``torque_span`` (N m) over ``ramp_s`` (s), then holds for
    ``hold_s`` (s). Open loop (both muscles held at ``P0``) the slope of
    ``theta`` against the torque while the link slides gives ``1 / S``
    (a friction that stays constant while it slides only shifts the line);
    closed loop (``k_bar``, bar/(rad s)) the integral action brings the angle
    back, so only an apparent stiffness during the ramp is measured.

    References
    ----------
    Tondu 2014, Section 4 (the stiffness set by the co-contraction); Eq. (7).
    """
    return tuple(stiffness_row(p, k_bar=k_bar, torque_span=torque_span, ramp_s=ramp_s, hold_s=hold_s,
                               friction=friction) for p in p0_levels)
