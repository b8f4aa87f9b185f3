"""The experiments of Section 3 (Figs. 6-10), run on the rig twin. Data only.

* Steps (Figs. 6-8): hold the lower level, step up, then step back down.
  The descent is single effect: the command clips at 0, the muscle
  deflates open-loop and the loop takes over again below the lower level.
* Sinusoids (Figs. 9a, 10a-c): tracking error over whole periods.
* Perturbation (Figs. 9b, 10d): during tracking an operator catches the
  load (an upward force equal to its weight) and lets it go; compared with
  the same run undisturbed.

Amplitudes and offsets of the sinusoids are not printed in the paper; we
use the step ranges (2-9 cm for rayon, 1-5 cm for the others). The paper
retunes the gain for tracking (0.015 instead of 0.0075 for rayon, twice
the step gain); we retune too: the largest factor of
:data:`SINE_GAIN_FACTORS` whose runs hold the bottom level without hunting.

References
----------
Tondu 2014, Section 3.2, Figs. 6-10.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.metrics import RunSegments, SegmentMetrics, StepMetrics, segment_metrics, step_metrics
from ..control.reference import CallableReference, StepSequence
from ..errors import ParameterError
from ..models.presets import RigPreset, load_preset
from ..sim.engine import SimulationResult
from .twin import run_twin

__all__ = [
    "RAYON_LOADS",
    "SMALL_LOADS",
    "SINE_GAIN_FACTORS",
    "StepRun",
    "StepExperiment",
    "step_run",
    "step_experiment",
    "fig6",
    "fig7",
    "fig8",
    "SineRun",
    "SineExperiment",
    "sine_experiment",
    "fig9a",
    "fig10",
    "PerturbationRun",
    "perturbation_experiment",
    "window",
]

RAYON_LOADS = (1.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0)
"""Fig. 6 loads, kg."""
SMALL_LOADS = (0.2, 0.5, 1.0, 2.0)
"""Figs. 7-8 loads, kg."""
SINE_GAIN_FACTORS = (2.0, 1.75, 1.5, 1.25, 1.0)
"""Candidate tracking-gain factors over the step gain, tried in order. The paper retunes
rayon's gain from 0.0075 to 0.015 (x2) and does not give the others'; we take the largest
factor for which the loop holds the bottom of the range without hunting at every load."""


def window(res: SimulationResult, t0: float, t1: float) -> SimulationResult:
    """The part of a result with ``t0 <= t <= t1`` (s; same type, arrays sliced)."""
    sel = (res.t >= t0 - 1e-12) & (res.t <= t1 + 1e-12)
    return dataclasses.replace(
        res,
        t=res.t[sel],
        x=res.x[sel],
        v=res.v[sel],
        u=res.u[sel],
        z=res.z[sel],
        x_ref=res.x_ref[sel],
        mode=res.mode[sel],
        extras={k: v[sel] for k, v in res.extras.items()},
    )


@dataclass(frozen=True)
class StepRun:
    """One load of a step experiment.

    Attributes
    ----------
    load_kg : float
    result : SimulationResult
        The whole run (low, high, low).
    rise : StepMetrics
        Of the rising step, from its instant, over the high phase.
    accuracy_m : float
        Mean ``|x - x_hi|`` over the last second of the high phase, m.
    open_loop_s : float
        Time the command stays clipped at 0 after the falling edge, s.
    undershoot_m : float
        How far below the lower level the open-loop descent goes, m
        (the falling segment's overshoot).
    recapture_s : float or None
        The falling segment's t95: time after the falling edge until ``x``
        stays within 5 % of the step around the lower level, s.
    segments : RunSegments
        The three step segments: approach from rest to the lower level,
        rise, fall and recapture (Tondu 2014, Section 3.2).
    """

    load_kg: float
    result: SimulationResult
    rise: StepMetrics
    accuracy_m: float
    open_loop_s: float
    undershoot_m: float
    recapture_s: float | None
    segments: RunSegments

    @property
    def approach(self) -> SegmentMetrics:
        """Segment 0: from rest up to the lower level."""
        return self.segments[0]

    @property
    def fall(self) -> SegmentMetrics:
        """Segment 2: the single-effect descent and the recapture of the lower level."""
        return self.segments[2]


@dataclass(frozen=True)
class StepExperiment:
    """A step experiment over several loads at one gain: ``step`` levels in m, ``k_i`` in bar/(m s), ``times`` in s."""

    name: str
    preset: str
    step: tuple[float, float]
    k_i: float
    times: tuple[float, float, float]
    runs: tuple[StepRun, ...]

    @property
    def all_settled(self) -> bool:
        """Every load settled on the rising step."""
        return all(r.rise.settled and not r.rise.diverged for r in self.runs)


def step_run(res: SimulationResult, *, load_kg: float, step: tuple[float, float],
             times: tuple[float, float]) -> StepRun:
    """Measure one low-high-low run: its three segments, the rise, accuracy and descent.

    Parameters
    ----------
    res : SimulationResult
        A run of the reference ``lo`` from 0 s, ``hi`` from ``times[0]``,
        ``lo`` from ``times[1]`` (m, s).
    load_kg : float
    step : (lo, hi)
        Levels, m.
    times : (t_up, t_down)
        Rising and falling edges, s.

    References
    ----------
    Tondu 2014, Section 3.2 (Figs. 6-8).
    """
    lo, hi = step
    t_up, t_down = times
    ref = StepSequence((0.0, t_up, t_down), (lo, hi, lo))
    segs = segment_metrics(res, reference=ref)
    if len(segs) != 3:
        raise ParameterError(f"`res` must hold three step segments (low, high, low); got {len(segs)}")
    rise = step_metrics(window(res, 0.0, t_down), x_target=hi, x_start=lo, t_step=t_up)
    last = (res.t > t_down - 1.0) & (res.t <= t_down)
    acc = float(np.mean(np.abs(res.x[last] - hi)))
    open_loop = float(np.sum((res.t > t_down) & (res.u <= 0.0)) * res.dt)
    fall = segs[2]
    return StepRun(float(load_kg), res, rise, acc, open_loop, fall.overshoot_m, fall.t95_s, segs)


def step_experiment(
    preset: str | RigPreset,
    *,
    step: tuple[float, float],
    loads,
    k_i: float | None = None,
    t_low: float = 8.0,
    t_high: float = 12.0,
    t_fall: float = 10.0,
    name: str = "",
) -> StepExperiment:
    """Low for ``t_low`` s, high for ``t_high`` s, low again for ``t_fall`` s, at each load."""
    pre = load_preset(preset) if isinstance(preset, str) else preset
    lo, hi = step
    t_up, t_down = t_low, t_low + t_high
    t_end = t_down + t_fall
    ref = StepSequence((0.0, t_up, t_down), (lo, hi, lo))
    k = pre.k_i if k_i is None else k_i
    runs = [step_run(run_twin(pre, load, k, ref, t_end), load_kg=load, step=(lo, hi), times=(t_up, t_down))
            for load in loads]
    return StepExperiment(name or pre.name, pre.name, (lo, hi), k, (t_up, t_down, t_end), tuple(runs))


def fig6(*, loads=RAYON_LOADS) -> tuple[StepExperiment, StepExperiment]:
    """Fig. 6: rayon, "long" 2 -> 9 cm and "short" 4 -> 7 cm steps, one gain for all loads (kg)."""
    return (
        step_experiment("rayon", step=(0.02, 0.09), loads=loads, name="Fig. 6a: rayon, long step 2 -> 9 cm"),
        step_experiment("rayon", step=(0.04, 0.07), loads=loads, name="Fig. 6c: rayon, short step 4 -> 7 cm"),
    )


def fig7(*, loads=SMALL_LOADS) -> StepExperiment:
    """Fig. 7: plastic wires, 1 -> 5 cm."""
    return step_experiment("plastic", step=(0.01, 0.05), loads=loads, name="Fig. 7: plastic, 1 -> 5 cm")


def fig8(*, loads=SMALL_LOADS) -> StepExperiment:
    """Fig. 8: metal wires, 1 -> 5 cm."""
    return step_experiment("metal", step=(0.01, 0.05), loads=loads, name="Fig. 8: metal, 1 -> 5 cm")


def _sine_reference(lo: float, hi: float, freq: float, t_hold: float) -> CallableReference:
    off, amp = 0.5 * (lo + hi), 0.5 * (hi - lo)

    def ref(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < t_hold, lo, off - amp * np.cos(2.0 * np.pi * freq * (t - t_hold)))

    return CallableReference(ref)


@dataclass(frozen=True)
class SineRun:
    """Tracking at one load.

    Attributes
    ----------
    load_kg : float
    result : SimulationResult
    t : ndarray
        Times of the analysed periods, s.
    error : ndarray
        Tracking error ``x_d - x`` over them, m.
    error_min_m, error_max_m : float
        Range of the error, m.
    peak_at_reversal : bool
        The largest ``|error|`` lies within 1/8 period after a change of
        direction of the reference.
    peak_lag_periods : float
        Time from the last reversal to the largest ``|error|``, periods.
    segments : RunSegments
        Step segments of the run: the hold at the bottom before tracking
        (approach from rest) only; the sinusoid itself has none.
    """

    load_kg: float
    result: SimulationResult
    t: np.ndarray
    error: np.ndarray
    error_min_m: float
    error_max_m: float
    peak_at_reversal: bool
    peak_lag_periods: float
    segments: RunSegments

    @property
    def max_abs_error_m(self) -> float:
        """Largest ``|x_d - x|``, m."""
        return max(abs(self.error_min_m), abs(self.error_max_m))


@dataclass(frozen=True)
class SineExperiment:
    """Sinusoid tracking at several loads (``gain_factor``: tracking gain over step gain).

    ``frequency`` in Hz, ``range_m`` in m, ``k_i`` in bar/(m s).
    """

    name: str
    preset: str
    frequency: float
    range_m: tuple[float, float]
    k_i: float
    runs: tuple[SineRun, ...]
    gain_factor: float | None = None


def _holds_still(res: SimulationResult, lo: float, hi: float, t_hold: float) -> bool:
    sel = (res.t > 0.5 * t_hold) & (res.t <= t_hold)
    return bool(np.max(np.abs(res.x[sel] - lo)) <= 0.05 * abs(hi - lo))


def sine_experiment(
    preset: str | RigPreset,
    *,
    frequency: float,
    range_m: tuple[float, float],
    loads,
    k_i: float | None = None,
    t_hold: float = 8.0,
    periods: int = 3,
    analysed: int = 2,
    name: str = "",
) -> SineExperiment:
    """Hold the bottom for ``t_hold`` s, then track ``periods`` periods; analyse the last ``analysed``.

    Without ``k_i`` the gain is retuned: the largest of
    :data:`SINE_GAIN_FACTORS` times the step gain for which every load holds
    the bottom level within 5 % of the range (no hunting) before tracking.
    """
    pre = load_preset(preset) if isinstance(preset, str) else preset
    lo, hi = range_m
    T = 1.0 / frequency
    t_end = t_hold + periods * T
    ref = _sine_reference(lo, hi, frequency, t_hold)
    if k_i is None:
        factor = SINE_GAIN_FACTORS[-1]
        results = None
        for f in SINE_GAIN_FACTORS:
            trial = [run_twin(pre, load, f * pre.k_i, ref, t_end) for load in loads]
            if all(_holds_still(r, lo, hi, t_hold) for r in trial):
                factor, results = f, trial
                break
        k = factor * pre.k_i
        if results is None:
            results = [run_twin(pre, load, k, ref, t_end) for load in loads]
    else:
        factor = None
        k = k_i
        results = [run_twin(pre, load, k, ref, t_end) for load in loads]
    runs = []
    for load, res in zip(loads, results):
        sel = res.t >= t_end - analysed * T
        t, e = res.t[sel], (res.x_ref - res.x)[sel]
        i = int(np.argmax(np.abs(e)))
        # Reversals of x_d = off - amp cos(...): every half period after t_hold.
        phase = ((t[i] - t_hold) % (0.5 * T)) / T  # time since the last reversal, in periods
        runs.append(SineRun(float(load), res, t, e, float(e.min()), float(e.max()), bool(phase <= 0.125),
                            float(phase), segment_metrics(res, reference=ref)))
    return SineExperiment(name or pre.name, pre.name, frequency, (lo, hi), k, tuple(runs), factor)


def fig9a(*, loads=(1.0, 2.5, 5.0, 7.5, 10.0, 12.5)) -> SineExperiment:
    """Fig. 9a: rayon tracking at 0.1 Hz, 1 to 12.5 kg."""
    return sine_experiment("rayon", frequency=0.1, range_m=(0.02, 0.09), loads=loads,
                           name="Fig. 9a: rayon, 0.1 Hz")


def fig10(*, loads=(0.5, 1.0, 2.0)) -> tuple[SineExperiment, SineExperiment]:
    """Fig. 10a-c: plastic and metal tracking at 0.2 Hz, 0.5, 1 and 2 kg."""
    return (
        sine_experiment("plastic", frequency=0.2, range_m=(0.01, 0.05), loads=loads, name="Fig. 10: plastic, 0.2 Hz"),
        sine_experiment("metal", frequency=0.2, range_m=(0.01, 0.05), loads=loads, name="Fig. 10: metal, 0.2 Hz"),
    )


@dataclass(frozen=True)
class PerturbationRun:
    """A tracking run with the load caught and released, beside the same run undisturbed.

    Attributes
    ----------
    preset : str
    load_kg : float
    catch : tuple of float
        (start, end) of the catch, s.
    disturbed, nominal : SimulationResult
    deviation : ndarray
        ``x_disturbed - x_nominal``, m.
    peak_after_release_m : float
        Largest ``|deviation|`` after the release, m.
    recovery_s : float or None
        Time after the release until ``|deviation|`` stays below 1 mm, s.
    decay_ratio : float
        After the release, ``|extremum following the largest| / |largest|``
        of the deviation's half-waves (0: no rebound; smaller is better damped).
    swings : int
        Half-waves of the deviation larger than 2 mm from the catch on
        (fewer is better damped).
    stable : bool
        The deviation has died out (< 1 mm) by the end of the run.
    extra_rest_landings : int
        Landings on the rest stop of the disturbed run beyond those of the
        nominal one (from the engine's event counters): hunting on the stop
        while the load is held.
    """

    preset: str
    load_kg: float
    catch: tuple[float, float]
    disturbed: SimulationResult
    nominal: SimulationResult
    deviation: np.ndarray
    peak_after_release_m: float
    recovery_s: float | None
    decay_ratio: float
    swings: int
    stable: bool
    extra_rest_landings: int


def _extrema(d: np.ndarray) -> list[float]:
    """Signed extrema of successive half-waves of ``d`` (split at sign changes)."""
    out = []
    sign = np.sign(d)
    start = 0
    for i in range(1, d.size + 1):
        if i == d.size or (sign[i] != sign[start] and sign[i] != 0):
            seg = d[start:i]
            out.append(float(seg[np.argmax(np.abs(seg))]))
            start = i
    return out


def perturbation_experiment(
    preset: str,
    *,
    load_kg: float,
    frequency: float,
    range_m: tuple[float, float],
    catch: tuple[float, float] | None = None,
    k_i: float | None = None,
    t_hold: float = 8.0,
    periods: int = 3,
) -> PerturbationRun:
    """Catch the load (an upward force equal to its weight) over ``catch`` during tracking.

    ``k_i`` (bar/(m s)) defaults to the preset's gain; the report passes the retuned tracking gain.
    """
    pre = load_preset(preset)
    k = k_i if k_i is not None else pre.k_i
    T = 1.0 / frequency
    t_end = t_hold + periods * T
    t0, t1 = catch if catch is not None else (t_hold + 0.6 * T, t_hold + 0.6 * T + 3.0)
    weight = pre.plant(load_kg).weight

    def hand(t):
        return np.where((t >= t0) & (t < t1), weight, 0.0)

    ref = _sine_reference(*range_m, frequency, t_hold)
    nominal = run_twin(pre, load_kg, k, ref, t_end)
    disturbed = run_twin(pre, load_kg, k, ref, t_end, force=hand)
    d = disturbed.x - nominal.x
    after = disturbed.t >= t1
    peak = float(np.max(np.abs(d[after])))
    big = np.where(after & (np.abs(d) > 1e-3))[0]
    if big.size == 0:
        rec = 0.0
    elif big[-1] + 1 < d.size:
        rec = float(disturbed.t[big[-1] + 1] - t1)
    else:
        rec = None
    ext = [e for e in _extrema(d[after]) if abs(e) > 1e-4]
    decay = 0.0
    if ext:
        j = int(np.argmax(np.abs(ext)))
        decay = abs(ext[j + 1] / ext[j]) if j + 1 < len(ext) else 0.0
    swings = sum(1 for e in _extrema(d[disturbed.t >= t0]) if abs(e) > 2e-3)
    stable = bool(np.max(np.abs(d[-int(1.0 / disturbed.dt):])) < 1e-3) and not disturbed.diverged
    landings = int(disturbed.counters["rest_landings"] - nominal.counters["rest_landings"])
    return PerturbationRun(pre.name, float(load_kg), (t0, t1), disturbed, nominal, d, peak, rec,
                           float(decay) if math.isfinite(decay) else math.inf, swings, stable, landings)
