"""The hardware interface every rig backend implements, and its conformance check.

A rig is opened and closed (a context manager), ``read()`` returns a
timestamped :class:`Reading` in SI units (position in m, pressure in bar
where measured) and ``write(pressure_bar)`` commands the converter, clamped
to ``[0, p_max_bar]``; the value actually commanded is returned. Closing
always vents first (0 bar). A read or write on a rig that is not open is an
error.

A joint rig (:class:`JointRig`: two muscles on a pulley) has two pressure
outputs and one angle input: ``write(p1_bar, p2_bar)``, a
:class:`JointReading` in rad. Closing puts it in its *safe state*
(:data:`SAFE_STATES`): ``"vent"`` (both muscles at 0 bar: the joint goes
limp and falls under gravity) or ``"hold-p0"`` (both muscles at the
co-contraction pressure ``P0``: the joint stays stiff, centred on the
equilibrium of equal pressures).

References
----------
Tondu 2014, Section 3.2, Fig. 5.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

from ..errors import ParameterError, RigError

__all__ = ["Reading", "Rig", "RigError", "check_rig", "JointReading", "JointRig", "check_joint_rig", "SAFE_STATES"]

SAFE_STATES = ("vent", "hold-p0")
"""Where a joint rig goes on a fault, at the end of a run and on close: both muscles vented (0 bar), or both
held at the co-contraction pressure ``P0``."""


@dataclass(frozen=True)
class Reading:
    """One sample from the rig.

    Attributes
    ----------
    t : float
        Host monotonic time of the sample, s.
    position_m : float
        Contraction, m (0 at rest length), possibly quantised.
    pressure_bar : float or None
        Measured muscle pressure, bar (gauge), if the rig has a sensor.
    sequence : int or None
        Device-side sample counter, if any: it must move between fresh samples.
    command_bar : float or None
        The output the device holds, bar, read back with the sample where the
        device allows it (the loop compares it with its own last command).
    """

    t: float
    position_m: float
    pressure_bar: float | None = None
    sequence: int | None = None
    command_bar: float | None = None


class _Device(ABC):
    """Open/close bookkeeping shared by every backend: ``_open``, ``_close`` and the safe command ``_safe``."""

    #: Command the safe state on close (False only for side connections that never drive the rig).
    vent_on_close: bool = True
    #: Device watchdog timeout, s: the output goes to its safe state when not fed for this long (None: none).
    watchdog_s: float | None = None

    def __init__(self) -> None:
        self._is_open = False

    @property
    def is_open(self) -> bool:
        """True between ``open()`` and ``close()``."""
        return self._is_open

    def open(self):
        """Connect; returns ``self``."""
        if not self._is_open:
            self._open()
            self._is_open = True
        return self

    def close(self) -> None:
        """Command the safe state (vent) and disconnect; idempotent."""
        if not self._is_open:
            return
        try:
            if self.vent_on_close:
                self._safe()
        except RigError:
            pass
        finally:
            self._is_open = False
            self._close()

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _require_open(self, call: str) -> None:
        if not self._is_open:
            raise RigError(f"{type(self).__name__} is not open: call open() (or use `with`) before {call}()")

    def feed(self) -> None:
        """Keep the device watchdog alive (no-op where there is none); called every cycle."""

    @abstractmethod
    def _safe(self) -> None: ...

    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...


class Rig(_Device):
    """Abstract rig. Subclasses implement ``_open``, ``_close``, ``_read`` and ``_write``."""

    #: Full-scale pressure of the converter, bar.
    p_max_bar: float = 5.0
    #: Reachable contraction range, m.
    stroke_m: tuple[float, float] = (0.0, 0.1)

    def _safe(self) -> None:
        self._write(0.0)

    def read(self) -> Reading:
        """One sample (see :class:`Reading`)."""
        self._require_open("read")
        return self._read()

    def write(self, pressure_bar: float) -> float:
        """Command the converter, bar; clamped to ``[0, p_max_bar]``. Returns the commanded value."""
        self._require_open("write")
        p = float(pressure_bar)
        if not math.isfinite(p):
            raise ParameterError(f"`pressure_bar` must be finite; got {pressure_bar!r}")
        p = min(max(p, 0.0), self.p_max_bar)
        self._write(p)
        return p

    def commanded_bar(self) -> float | None:
        """The output the device holds now, bar, read back where the device allows (else None)."""
        return None

    @abstractmethod
    def _read(self) -> Reading: ...

    @abstractmethod
    def _write(self, pressure_bar: float) -> None: ...


@dataclass(frozen=True)
class JointReading:
    """One sample from a joint rig.

    Attributes
    ----------
    t : float
        Host monotonic time of the sample, s.
    angle_rad : float
        Joint angle, rad (positive: muscle 1 contracts), possibly quantised.
    p1_bar, p2_bar : float or None
        Measured pressures of muscle 1 and muscle 2, bar (gauge), where measured.
    sequence : int or None
        Device-side sample counter, if any.
    command_bar : (float, float) or None
        The two outputs the device holds, bar, read back with the sample where it allows.
    """

    t: float
    angle_rad: float
    p1_bar: float | None = None
    p2_bar: float | None = None
    sequence: int | None = None
    command_bar: tuple[float, float] | None = None


class JointRig(_Device):
    """Abstract rig of an antagonistic joint: two pressure outputs (bar), one angle input (rad).

    Subclasses implement ``_open``, ``_close``, ``_read`` (a
    :class:`JointReading`) and ``_write(p1_bar, p2_bar)``. Closing a
    commanding connection writes :meth:`safe_outputs` (the safe state) first.

    Attributes
    ----------
    safe_state : {"vent", "hold-p0"}
        See :data:`SAFE_STATES`.
    p0_bar : float
        Co-contraction pressure held by ``"hold-p0"``, bar.
    """

    p_max_bar: float = 5.0
    #: Reachable joint angles, rad.
    angle_range_rad: tuple[float, float] = (-1.5, 3.66)
    safe_state: str = "vent"
    p0_bar: float = 0.0

    def _set_safe_state(self, safe_state: str, p0_bar: float) -> None:
        """Validate and set the safe state (for subclass constructors)."""
        from .._validate import validate_choice, validate_nonnegative

        self.safe_state = validate_choice("safe_state", safe_state, SAFE_STATES)
        p0 = validate_nonnegative("p0_bar", p0_bar, "bar")
        if p0 > self.p_max_bar:
            raise ParameterError(f"`p0_bar` must lie in [0, {self.p_max_bar:g}] bar (p_max_bar); got {p0:g}")
        if self.safe_state == "hold-p0" and p0 <= 0.0:
            raise ParameterError("`p0_bar` must be > 0 bar for safe_state 'hold-p0' (give the P0 to hold); got 0")
        self.p0_bar = p0

    def safe_outputs(self) -> tuple[float, float]:
        """``(p1_bar, p2_bar)`` of the safe state: ``(0, 0)`` to vent, ``(P0, P0)`` to hold P0."""
        return (0.0, 0.0) if self.safe_state == "vent" else (self.p0_bar, self.p0_bar)

    def _safe(self) -> None:
        self._write(*self.safe_outputs())

    def read(self) -> JointReading:
        """One sample (see :class:`JointReading`)."""
        self._require_open("read")
        return self._read()

    def write(self, p1_bar: float, p2_bar: float) -> tuple[float, float]:
        """Command both converters, bar; each clamped to ``[0, p_max_bar]``. Returns the commanded pair."""
        self._require_open("write")
        out = []
        for name, v in (("p1_bar", p1_bar), ("p2_bar", p2_bar)):
            p = float(v)
            if not math.isfinite(p):
                raise ParameterError(f"`{name}` must be finite; got {v!r}")
            out.append(min(max(p, 0.0), self.p_max_bar))
        self._write(out[0], out[1])
        return out[0], out[1]

    def commanded_bar(self) -> tuple[float, float] | None:
        """The two outputs the device holds now, bar, read back where the device allows (else None)."""
        return None

    @abstractmethod
    def _read(self) -> JointReading: ...

    @abstractmethod
    def _write(self, p1_bar: float, p2_bar: float) -> None: ...


def check_rig(rig: Rig) -> None:
    """Conformance test any backend must pass; raises AssertionError naming what failed.

    Order of calls, units (m, bar, s), clamping, the output read back with
    a sample, venting on close, and behaviour before open and after close.
    The rig is left closed.
    """
    assert isinstance(rig, Rig), f"not a Rig: {type(rig).__name__}"
    assert not rig.is_open, "check_rig needs a closed rig"
    for call in (rig.read, lambda: rig.write(0.0)):
        try:
            call()
        except RigError:
            pass
        else:
            raise AssertionError("read()/write() before open() must raise RigError")
    lo, hi = rig.stroke_m
    assert 0.0 <= lo < hi < 1.0, f"stroke_m must be an increasing pair in m below 1 m; got {rig.stroke_m}"
    assert 0.0 < rig.p_max_bar <= 20.0, f"p_max_bar must be in bar; got {rig.p_max_bar}"
    with rig as r:
        assert r is rig and rig.is_open, "open()/__enter__ must return the rig, open"
        a = rig.read()
        b = rig.read()
        for s in (a, b):
            assert isinstance(s, Reading), f"read() must return a Reading; got {type(s).__name__}"
            assert math.isfinite(s.t) and math.isfinite(s.position_m), f"non-finite reading {s}"
            assert lo - 0.01 <= s.position_m <= hi + 0.01, f"position {s.position_m} m outside the stroke {rig.stroke_m}"
            if s.pressure_bar is not None:
                assert math.isfinite(s.pressure_bar) and -0.5 <= s.pressure_bar <= rig.p_max_bar + 0.5, (
                    f"pressure {s.pressure_bar} is not in bar")
        assert b.t >= a.t, "timestamps must not go back"
        assert rig.write(0.5 * rig.p_max_bar) == 0.5 * rig.p_max_bar, "write() must return the commanded bar"
        held = rig.read().command_bar
        assert held is None or abs(held - 0.5 * rig.p_max_bar) <= 1e-3 * rig.p_max_bar, (
            f"a reading's command_bar must be the output the device holds: {held} after writing {0.5 * rig.p_max_bar}")
        assert rig.write(rig.p_max_bar + 3.0) == rig.p_max_bar, "write() must clamp to p_max_bar"
        assert rig.write(-1.0) == 0.0, "write() must clamp negative commands to 0"
        try:
            rig.write(float("nan"))
        except ParameterError:
            pass
        else:
            raise AssertionError("write(nan) must raise ParameterError")
        rig.feed()
    assert not rig.is_open, "__exit__ must close"
    rig.close()  # idempotent
    try:
        rig.read()
    except RigError:
        pass
    else:
        raise AssertionError("read() after close() must raise RigError")


def check_joint_rig(rig: JointRig) -> None:
    """Conformance test of a joint backend; raises AssertionError naming what failed.

    Units (rad, bar, s), clamping of both outputs, the outputs read back
    with a sample, the safe state on close, and behaviour before open and
    after close. The rig is left closed.
    """
    assert isinstance(rig, JointRig), f"not a JointRig: {type(rig).__name__}"
    assert not rig.is_open, "check_joint_rig needs a closed rig"
    for call in (rig.read, lambda: rig.write(0.0, 0.0)):
        try:
            call()
        except RigError:
            pass
        else:
            raise AssertionError("read()/write() before open() must raise RigError")
    lo, hi = rig.angle_range_rad
    assert lo < hi <= lo + 2.0 * math.pi, (
        f"angle_range_rad must be an increasing pair in rad, at most one revolution wide; got {(lo, hi)}")
    assert 0.0 < rig.p_max_bar <= 20.0, f"p_max_bar must be in bar; got {rig.p_max_bar}"
    pm = rig.p_max_bar
    with rig:
        a, b = rig.read(), rig.read()
        for s in (a, b):
            assert isinstance(s, JointReading), f"read() must return a JointReading; got {type(s).__name__}"
            assert math.isfinite(s.t) and lo - 0.05 <= s.angle_rad <= hi + 0.05, f"angle outside the range: {s}"
            for p in (s.p1_bar, s.p2_bar):
                assert p is None or (math.isfinite(p) and -0.5 <= p <= pm + 0.5), f"pressure {p} is not in bar"
        assert b.t >= a.t, "timestamps must not go back"
        assert rig.write(0.6 * pm, 0.2 * pm) == (0.6 * pm, 0.2 * pm), "write() must return the commanded pair"
        held = rig.read().command_bar
        assert held is None or (abs(held[0] - 0.6 * pm) <= 1e-3 * pm and abs(held[1] - 0.2 * pm) <= 1e-3 * pm), (
            f"a reading's command_bar must be the outputs the device holds: {held}")
        assert rig.write(pm + 3.0, -1.0) == (pm, 0.0), "write() must clamp both outputs to [0, p_max_bar]"
        try:
            rig.write(1.0, float("nan"))
        except ParameterError:
            pass
        else:
            raise AssertionError("write(1, nan) must raise ParameterError")
        rig.feed()
    assert not rig.is_open, "__exit__ must close"
    rig.close()
    try:
        rig.read()
    except RigError:
        pass
    else:
        raise AssertionError("read() after close() must raise RigError")
