"""Hunting: a limit cycle about a constant reference (stick-slip under integral action).

A loop with integral action on a mass with stiction (static friction above
kinetic) may never settle: the integral winds up while the mass sticks,
the mass breaks free, slides past the level, sticks again, and the integral
winds up the other way. This module counts such cycles in a sampled
trajectory.

Rules:

* Cycles are counted with hysteresis (a Schmitt trigger) about a level:
  the signal is *high* once above ``level + amplitude / 2``, *low* once
  below ``level - amplitude / 2``, and keeps its last phase in between. A
  phase is complete when the signal leaves it (the phase flips, or the
  last sample is back inside the band); one cycle is two complete phases
  (a high excursion followed by a low one, or the reverse). Noise whose
  peak-to-peak stays below ``amplitude`` counts nothing.
* :func:`detect_hunting` looks at the tail (last ``tail_fraction`` of the
  time) of every step segment of the run, cut at the changes of the
  reference by the rules of :mod:`mckibben.analysis.metrics`, and counts
  about that tail's *mean*, not the reference: a steady offset is not
  hunting, nor is a transient that dies before the tail.
* A cycle must be sustained: a tail counts (its cycles, and as hunting) only
  if the peak-to-peak of its second half is at least :data:`SUSTAIN_RATIO`
  of its first half's, so a transient still dying in the tail is no limit
  cycle.
* The default amplitude of a segment is the largest of :data:`HUNTING_FLOOR`,
  :data:`STEP_FRACTION` of the run's largest step and :data:`NOISE_FACTOR`
  times the tail's robust noise standard deviation (from the first
  differences, through their median absolute deviation, divided by
  ``sqrt(2)``: the differences of white noise have twice its variance;
  a slow cycle barely moves between two samples, so it does not inflate
  the estimate). A cycle needs about 20 samples per period to stand above
  its own first differences.

Positions are in the trajectory's unit: m for a muscle, rad for the joint.

References
----------
Tondu 2014, Section 2.3 (stick-slip with the textile friction law, Eq. (6)).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from numbers import Integral

import numpy as np

from .._validate import validate_vector, validate_finite, validate_interval, validate_positive
from ..errors import ParameterError
from .metrics import LEVEL_TOLERANCE_M, segment_bounds
from .performance import _run as _checked_run

__all__ = [
    "Hunting",
    "hunting_cycles",
    "SUSTAIN_RATIO",
    "detect_hunting",
    "robust_noise_std",
    "HUNTING_FLOOR",
    "STEP_FRACTION",
    "NOISE_FACTOR",
    "MIN_TAIL_SAMPLES",
]

HUNTING_FLOOR = 2e-4
"""Smallest default hysteresis amplitude, in the position's unit (m; rad on the joint)."""
STEP_FRACTION = 0.01
"""Default amplitude's share of the run's largest step (dimensionless)."""
NOISE_FACTOR = 10.0
"""Default amplitude in robust noise standard deviations: thresholds at +-5 sigma. (At 6 sigma, thresholds at
+-3 sigma, white noise alone counts about 3 cycles per 5000 samples and 34 per 50000, measured.)"""
SUSTAIN_RATIO = 0.8
"""A tail's second half must keep this share of its first half's peak-to-peak for its cycles to count."""
MIN_TAIL_SAMPLES = 16
"""Fewest samples of a segment's tail that are examined; shorter tails are left out."""
_MAD_TO_STD = 1.4826
"""Standard deviation of a normal variable per median absolute deviation."""


@dataclass(frozen=True)
class Hunting:
    """Hunting found in a run by :func:`detect_hunting`.

    Attributes
    ----------
    cycles : int
        Complete cycles counted over the tails of all examined segments.
    segments : int
        Segments examined (constant reference, tail of at least
        :data:`MIN_TAIL_SAMPLES` finite samples).
    peak_to_peak : float
        Largest peak-to-peak of the tail among the hunting segments, in the
        position's unit (m or rad); 0 if none hunts.
    period_s : float
        Median cycle period over the hunting segments, s (between successive
        phase flips of the same direction); NaN if none hunts.
    hunting : bool
        Some segment has at least ``min_cycles`` cycles in its tail.
    """

    cycles: int
    segments: int
    peak_to_peak: float
    period_s: float
    hunting: bool

    def as_dict(self) -> dict:
        """Plain-Python dictionary (JSON-ready but for a NaN period)."""
        return asdict(self)


def _schmitt(x: np.ndarray, level: float, amplitude: float) -> tuple[np.ndarray, np.ndarray]:
    """``(raw, held)``: +1 above the band, -1 below, 0 inside; ``held`` keeps the last non-zero (0 before any)."""
    raw = np.where(x > level + 0.5 * amplitude, 1, np.where(x < level - 0.5 * amplitude, -1, 0))
    idx = np.maximum.accumulate(np.where(raw != 0, np.arange(raw.size), 0))
    return raw, raw[idx]  # before the first exit idx is 0, where raw is 0 too (or the first exit itself)


def _flips(held: np.ndarray) -> np.ndarray:
    """Sample indices at which the held phase changes from one side to the other."""
    return np.nonzero((held[1:] != held[:-1]) & (held[:-1] != 0))[0] + 1


def _count(raw: np.ndarray, held: np.ndarray) -> int:
    if raw.size == 0 or held[-1] == 0:
        return 0
    complete = _flips(held).size + int(raw[-1] == 0)  # the last phase is complete once left
    return complete // 2


def hunting_cycles(x, level, amplitude) -> int:
    """Count the complete oscillations of ``x`` about ``level`` with hysteresis ``amplitude``.

    Parameters
    ----------
    x : array_like, shape (n,)
        Position samples, m (rad on the joint); non-finite samples are left out.
    level : float
        Centre of the band, same unit.
    amplitude : float
        Full width of the hysteresis band, same unit (> 0): a cycle is an
        excursion above ``level + amplitude / 2`` followed by one below
        ``level - amplitude / 2`` and back (or the reverse).

    Returns
    -------
    int
        Complete cycles (two complete phases each; see the module's rules).
    """
    xs = validate_vector("x", x)
    level = validate_finite("level", level)
    amplitude = validate_positive("amplitude", amplitude)
    xs = xs[np.isfinite(xs)]
    return _count(*_schmitt(xs, level, amplitude))


def robust_noise_std(x) -> float:
    """White-noise standard deviation of ``x`` from its first differences.

    ``1.4826 * median(|d - median(d)|) / sqrt(2)`` with ``d = diff(x)``: the
    median absolute deviation scaled to a normal standard deviation, halved
    in variance (the differences of white noise have twice its variance).
    Steps and a slow oscillation move few differences far, so they hardly
    change it.

    Parameters
    ----------
    x : array_like, shape (n,)
        Finite samples (n >= 3), any unit (the result has it: m or rad).
    """
    x = validate_vector("x", x)
    if x.size < 3 or not np.all(np.isfinite(x)):
        raise ParameterError(f"`x` must hold at least 3 samples, all finite; got {x.size} samples")
    d = np.diff(x)
    return float(_MAD_TO_STD * np.median(np.abs(d - np.median(d))) / math.sqrt(2.0))


def _largest_step(x: np.ndarray, r: np.ndarray, bounds) -> float:
    steps = []
    for k0, _, jump in bounds:
        x_from = x[0] if k0 == 0 else (r[k0 - 1] if jump else r[k0])
        steps.append(abs(r[k0] - x_from))
    steps = [s for s in steps if math.isfinite(s) and s > LEVEL_TOLERANCE_M]
    return max(steps, default=0.0)


@dataclass(frozen=True)
class _Tail:
    cycles: int
    peak_to_peak: float
    periods: np.ndarray


def _tail(t: np.ndarray, x: np.ndarray, amplitude: float) -> _Tail:
    raw, held = _schmitt(x, float(np.mean(x)), amplitude)
    flips = _flips(held)
    periods = [np.diff(t[flips[held[flips] == side]]) for side in (1, -1)]
    return _Tail(_count(raw, held), float(np.ptp(x)), np.concatenate(periods))


def _check_run(t, x, x_ref) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, x, r = _checked_run(t, x, x_ref)
    if not np.all(np.isfinite(r)):
        raise ParameterError("`x_ref` must be finite at every sample")
    return t, x, r


def _check_options(amplitude, tail_fraction, min_cycles) -> tuple[float | None, float, int]:
    amp = None if amplitude is None else validate_positive("amplitude", amplitude)
    frac = validate_interval("tail_fraction", tail_fraction, 0.0, 1.0, open_lo=True)
    if isinstance(min_cycles, bool) or not isinstance(min_cycles, Integral) or min_cycles < 1:
        raise ParameterError(f"`min_cycles` must be a whole number >= 1; got {min_cycles!r}")
    return amp, frac, int(min_cycles)


def _sustained(xx: np.ndarray) -> bool:
    """The second half of a tail keeps :data:`SUSTAIN_RATIO` of the first half's peak-to-peak."""
    half = xx.size // 2
    first, second = np.ptp(xx[:half]), np.ptp(xx[half:])
    return bool(second >= SUSTAIN_RATIO * first)


def detect_hunting(t, x, x_ref, *, amplitude=None, tail_fraction=0.5, min_cycles=3) -> Hunting:
    """Look for a limit cycle in the tail of every segment of constant reference.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s (strictly increasing).
    x : array_like, shape (n,)
        Position, m (rad on the joint); may hold NaN after a divergence (a
        tail with a non-finite sample is not examined).
    x_ref : array_like, shape (n,)
        Reference, same unit (finite); cut into segments as
        :func:`mckibben.analysis.metrics.segment_bounds` does.
    amplitude : float or None
        Hysteresis width, same unit (> 0); None: per segment, the largest of
        :data:`HUNTING_FLOOR`, :data:`STEP_FRACTION` of the largest step and
        :data:`NOISE_FACTOR` robust noise deviations of the tail (see the
        module's rules).
    tail_fraction : float
        Share of each segment's duration, at its end, that is examined, in (0, 1].
    min_cycles : int
        Cycles in one tail that make it hunting (>= 1).

    Returns
    -------
    Hunting

    References
    ----------
    Tondu 2014, Section 2.3 (stick-slip limit cycles under integral action).
    """
    t, x, r = _check_run(t, x, x_ref)
    amp, frac, need = _check_options(amplitude, tail_fraction, min_cycles)
    bounds, _ = segment_bounds(r)
    step = _largest_step(x, r, bounds)
    cycles, examined, ptp, periods = 0, 0, 0.0, []
    for k0, k1, _ in bounds:
        tt, xx = t[k0:k1 + 1], x[k0:k1 + 1]
        keep = tt >= tt[-1] - frac * (tt[-1] - tt[0])
        tt, xx = tt[keep], xx[keep]
        if tt.size < MIN_TAIL_SAMPLES or not np.all(np.isfinite(xx)):
            continue
        width = amp if amp is not None else max(HUNTING_FLOOR, STEP_FRACTION * step,
                                                NOISE_FACTOR * robust_noise_std(xx))
        seg = _tail(tt, xx, width)
        examined += 1
        if not _sustained(xx):
            continue
        cycles += seg.cycles
        if seg.cycles >= need:
            ptp = max(ptp, seg.peak_to_peak)
            periods.append(seg.periods)
    found = bool(periods)
    period = float(np.median(np.concatenate(periods))) if found and sum(p.size for p in periods) else math.nan
    return Hunting(cycles=cycles, segments=examined, peak_to_peak=ptp, period_s=period, hunting=found)
