"""Position references ``x_d(t)`` (m) for the controllers.

Every reference is a frozen object with a vectorised, right-continuous
``value(t)`` (t in s, result in m), a ``t_end_hint`` and a short ``spec``.
``parse_reference`` reads the CLI form (``step:X``, ``step:X0:X1[:T]``,
``steps:T0=X0,T1=X1,...``, ``sine:OFFSET:AMPLITUDE:FREQ``).
"""

from __future__ import annotations

from dataclasses import dataclass
import warnings
from typing import Callable

import numpy as np

from .._validate import validate_finite, validate_interval, validate_nonnegative, validate_positive
from ..errors import AliasingWarning, ParameterError

__all__ = [
    "Step",
    "StepSequence",
    "Sinusoid",
    "ArrayReference",
    "CallableReference",
    "as_reference",
    "parse_reference",
    "AliasingWarning",
    "check_sampling",
    "check_horizon",
    "check_range",
]


@dataclass(frozen=True)
class Step:
    """A step from ``x0`` to ``x_d`` (m) at time ``t0`` (s)."""

    x_d: float
    t0: float = 0.0
    x0: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_d", validate_finite("x_d", self.x_d))
        object.__setattr__(self, "t0", validate_nonnegative("t0", self.t0, "s"))
        object.__setattr__(self, "x0", validate_finite("x0", self.x0))

    def value(self, t):
        """Reference at times ``t`` (s), m."""
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.t0, self.x_d, self.x0)

    @property
    def spec(self) -> str:
        """A one-line description for logs and reports (levels in m, times in s)."""
        return f"step {self.x0:g} -> {self.x_d:g} m at {self.t0:g} s"


@dataclass(frozen=True)
class StepSequence:
    """Piecewise-constant reference: level ``levels[i]`` (m) from ``times[i]`` (s) on.

    Before ``times[0]`` the reference is ``levels[0]``.
    """

    times: tuple[float, ...]
    levels: tuple[float, ...]

    def __post_init__(self) -> None:
        times = tuple(validate_nonnegative(f"times[{i}]", t, "s") for i, t in enumerate(self.times))
        levels = tuple(validate_finite(f"levels[{i}]", x) for i, x in enumerate(self.levels))
        if len(times) == 0 or len(times) != len(levels):
            raise ParameterError(
                "`times` and `levels` must be non-empty and of equal length; "
                f"got {len(times)} and {len(levels)}"
            )
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ParameterError(f"`times` must be strictly increasing; got {list(times)}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "levels", levels)

    def value(self, t):
        """Reference at times ``t`` (s), m."""
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(np.asarray(self.times), t, side="right") - 1
        return np.asarray(self.levels)[np.clip(idx, 0, None)]

    @property
    def spec(self) -> str:
        """A one-line description for logs and reports (levels in m, times in s)."""
        return "steps " + ", ".join(f"{x:g} m@{t:g} s" for t, x in zip(self.times, self.levels))


@dataclass(frozen=True)
class Sinusoid:
    """``offset + amplitude * sin(2 pi f t + phase)``, m; ``frequency`` in Hz, ``phase`` in rad."""

    offset: float
    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", validate_finite("offset", self.offset))
        object.__setattr__(self, "amplitude", validate_nonnegative("amplitude", self.amplitude, "m"))
        object.__setattr__(self, "frequency", validate_positive("frequency", self.frequency, "Hz"))
        object.__setattr__(self, "phase", validate_finite("phase", self.phase))

    def value(self, t):
        """Reference at times ``t`` (s), m."""
        t = np.asarray(t, dtype=float)
        return self.offset + self.amplitude * np.sin(2.0 * np.pi * self.frequency * t + self.phase)

    @property
    def spec(self) -> str:
        """A one-line description for logs and reports (levels in m, times in s)."""
        return f"sine {self.offset:g} + {self.amplitude:g} sin(2 pi {self.frequency:g} t) m"


@dataclass(frozen=True, eq=False)
class ArrayReference:
    """Samples ``x`` (m) at increasing times ``t`` (s), linearly interpolated, held outside."""

    t: np.ndarray
    x: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        x = np.asarray(self.x, dtype=float)
        if t.ndim != 1 or x.shape != t.shape or t.size < 1:
            raise ParameterError(
                f"`t` and `x` must be 1-D arrays of equal, non-zero length; got shapes {t.shape} and {x.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise ParameterError("`t` and `x` must be finite; got NaN or infinite values")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("`t` must be strictly increasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)

    def value(self, t):
        """Reference at times ``t`` (s), m."""
        return np.interp(np.asarray(t, dtype=float), self.t, self.x)

    @property
    def spec(self) -> str:
        """A one-line description for logs and reports (levels in m, times in s)."""
        return f"array of {self.t.size} samples"


@dataclass(frozen=True, eq=False)
class CallableReference:
    """Wraps ``fn(t) -> x`` (s -> m); ``fn`` is called with a NumPy array of times."""

    fn: Callable

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise ParameterError(f"`fn` must be callable; got {type(self.fn).__name__}")

    def value(self, t):
        """Reference at times ``t`` (s), m."""
        t = np.asarray(t, dtype=float)
        out = np.asarray(self.fn(t), dtype=float)
        if out.shape != t.shape:
            out = np.broadcast_to(out, t.shape).astype(float)
        return out

    @property
    def spec(self) -> str:
        """A one-line description for logs and reports (levels in m, times in s)."""
        return f"callable {getattr(self.fn, '__name__', 'fn')}"


Reference = Step | StepSequence | Sinusoid | ArrayReference | CallableReference
_REFERENCES = (Step, StepSequence, Sinusoid, ArrayReference, CallableReference)


def as_reference(ref) -> Reference:
    """Accept a reference object, a constant (m, a step at t = 0) or a callable."""
    if isinstance(ref, _REFERENCES):
        return ref
    if callable(ref):
        return CallableReference(ref)
    if isinstance(ref, (int, float)) and not isinstance(ref, bool):
        return Step(float(ref))
    raise ParameterError(
        "`reference` must be a reference object, a number (m) or a callable t -> x; "
        f"got {type(ref).__name__}"
    )


def parse_reference(text: str) -> Reference:
    """Parse ``step:X``, ``step:X0:X1[:T0]``, ``steps:T0=X0,T1=X1,...`` or ``sine:OFF:AMP:FREQ``.

    Positions in m, times in s, frequency in Hz.
    """
    kind, _, rest = text.partition(":")
    try:
        if kind == "step":
            parts = [float(p) for p in rest.split(":")]
            if len(parts) == 1:
                return Step(parts[0])
            if len(parts) == 2:
                return StepSequence((0.0, 1.0), (parts[0], parts[1]))
            if len(parts) == 3:
                if parts[2] == 0.0:  # from X0 at t = 0 (where a joint starts) straight to X1
                    return Step(parts[1], 0.0, parts[0])
                return StepSequence((0.0, parts[2]), (parts[0], parts[1]))
        elif kind == "steps":
            pairs = [p.split("=") for p in rest.split(",")]
            return StepSequence(
                tuple(float(t) for t, _ in pairs), tuple(float(x) for _, x in pairs)
            )
        elif kind == "sine":
            parts = [float(p) for p in rest.split(":")]
            if len(parts) in (3, 4):
                return Sinusoid(*parts)
    except ValueError as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"`reference` {text!r} has a non-numeric field ({exc})") from None
    raise ParameterError(
        f"`reference` must look like step:X, step:X0:X1[:T], steps:T0=X0,T1=X1,... "
        f"or sine:OFFSET:AMPLITUDE:FREQ; got {text!r}"
    )


def check_sampling(ref, *, dt: float, period: float | None = None) -> None:
    """Warn when a sinusoidal reference lies at or above the Nyquist frequency of its sampling.

    The output is recorded every ``dt`` (s) and a sampled controller reads
    the reference every ``period`` (s); a sine of frequency ``f >= 1/(2 h)``
    (``h`` the coarser of the two) is aliased: the recorded or the
    controlled reference is a slower, false sine.

    Raises
    ------
    ParameterError
        ``dt`` or ``period`` not a finite positive number.

    Warns
    -----
    AliasingWarning
        Naming the frequency, the Nyquist frequency and the step to use.
    """
    dt = validate_positive("dt", dt, "s")
    steps = {"`dt`": dt}
    if period is not None:
        steps["`period`"] = validate_positive("period", period, "s")
    if not isinstance(ref, Sinusoid):
        return
    name, h = max(steps.items(), key=lambda kv: kv[1])
    nyquist = 0.5 / h
    if ref.frequency >= nyquist:
        warnings.warn(
            f"reference frequency {ref.frequency:g} Hz is at or above the Nyquist frequency {nyquist:g} Hz of "
            f"{name} = {h:g} s: the sampled reference is aliased; use a step below {0.5 / ref.frequency:g} s",
            AliasingWarning,
            stacklevel=2,
        )


def check_horizon(ref, *, t_end: float, name: str = "t_end") -> None:
    """Refuse a step reference whose last change comes at or after the horizon.

    A level that starts at or after ``t_end`` (s) is never simulated: the
    run would answer a shorter reference than the one asked for. ``name``
    is the horizon's name in the message (``"duration"`` for a rig run).

    Raises
    ------
    ParameterError
        ``t_end`` not a finite positive number, or a :class:`StepSequence`
        change time ``>= t_end``.
    """
    t_end = validate_positive(name, t_end, "s")
    if isinstance(ref, StepSequence) and ref.times[-1] >= t_end:
        raise ParameterError(
            f"`reference` changes at t = {ref.times[-1]:g} s, at or after {name} = {t_end:g} s, so that level is "
            f"never reached; lengthen {name} or move the change; got {ref.spec}"
        )


def check_range(ref, values, *, x_max: float, x_min: float = 0.0, unit: str = "m") -> None:
    """Refuse a reference that leaves the stroke ``[x_min, x_max]`` (m; rad on a joint) or is not finite.

    One check for every consumer (``simulate``, the batch engine, the rig
    loop), so that a reference refused by one is refused by all.

    Parameters
    ----------
    ref : reference
        The reference; a :class:`Step` target must lie in (0, x_max) and
        every :class:`StepSequence` level in [0, x_max].
    values : array_like
        The reference sampled where it will be used, m.
    x_max : float
        Upper end of the reachable stroke, m (rad on a joint).
    x_min : float
        Lower end, m (0 for a muscle; the lower end of the range of motion, rad, on a joint).
    unit : str
        The position's unit, for the messages ("m"; "rad" on a joint).

    Raises
    ------
    ParameterError
        A level or a sampled value outside the stroke, or a non-finite value.

    References
    ----------
    Tondu 2014, Section 2.2 (0 < x_d < x_max).
    """
    values = np.asarray(values, dtype=float)
    if isinstance(ref, Step):
        validate_interval("x_d", ref.x_d, x_min, x_max, unit=unit, open_lo=True, open_hi=True)
    if isinstance(ref, StepSequence):
        for i, lv in enumerate(ref.levels):
            validate_interval(f"levels[{i}]", lv, x_min, x_max, unit=unit)
    lo, hi = float(values.min()), float(values.max())
    if lo >= x_min and hi <= x_max:  # NaN fails both comparisons; an infinity the second or the first
        return
    if not np.all(np.isfinite(values)):
        raise ParameterError("`reference` must be finite; it returned NaN or infinite values")
    if lo < x_min or hi > x_max:
        label = "[0, x_max]" if x_min == 0.0 else "[x_min, x_max]"
        raise ParameterError(
            f"`reference` must lie within {label} = [{x_min:g}, {x_max:g}] {unit}; "
            f"got values in [{lo:g}, {hi:g}]"
        )
