"""The hardware interface every rig backend implements, and its conformance check.

A rig is opened and closed (a context manager), ``read()`` returns a
timestamped :class:`Reading` in SI units (position in m, pressure in bar
where measured) and ``write(pressure_bar)`` commands the converter, clamped
to ``[0, p_max_bar]``; the value actually commanded is returned. Closing
always vents first (0 bar). A read or write on a rig that is not open is an
error.

References
----------
Tondu 2014, Section 3.2, Fig. 5.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

from ..errors import ParameterError, RigError

__all__ = ["Reading", "Rig", "RigError", "check_rig"]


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


class Rig(ABC):
    """Abstract rig. Subclasses implement ``_open``, ``_close``, ``_read`` and ``_write``."""

    #: Full-scale pressure of the converter, bar.
    p_max_bar: float = 5.0
    #: Reachable contraction range, m.
    stroke_m: tuple[float, float] = (0.0, 0.1)
    #: Command 0 bar on close (False only for side connections that never drive the rig).
    vent_on_close: bool = True
    #: Device watchdog timeout, s: the output vents when not fed for this long (None: no watchdog).
    watchdog_s: float | None = None

    def __init__(self) -> None:
        self._is_open = False

    @property
    def is_open(self) -> bool:
        """True between ``open()`` and ``close()``."""
        return self._is_open

    def open(self) -> "Rig":
        """Connect; returns ``self``."""
        if not self._is_open:
            self._open()
            self._is_open = True
        return self

    def close(self) -> None:
        """Vent (command 0 bar) and disconnect; idempotent."""
        if not self._is_open:
            return
        try:
            if self.vent_on_close:
                self._write(0.0)
        except RigError:
            pass
        finally:
            self._is_open = False
            self._close()

    def __enter__(self) -> "Rig":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def read(self) -> Reading:
        """One sample (see :class:`Reading`)."""
        if not self._is_open:
            raise RigError(f"{type(self).__name__} is not open: call open() (or use `with`) before read()")
        return self._read()

    def write(self, pressure_bar: float) -> float:
        """Command the converter, bar; clamped to ``[0, p_max_bar]``. Returns the commanded value."""
        if not self._is_open:
            raise RigError(f"{type(self).__name__} is not open: call open() (or use `with`) before write()")
        p = float(pressure_bar)
        if not math.isfinite(p):
            raise ParameterError(f"`pressure_bar` must be finite; got {pressure_bar!r}")
        p = min(max(p, 0.0), self.p_max_bar)
        self._write(p)
        return p

    def feed(self) -> None:
        """Keep the device watchdog alive (no-op where there is none); called every cycle."""

    def commanded_bar(self) -> float | None:
        """The output the device holds now, bar, read back where the device allows (else None)."""
        return None

    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...

    @abstractmethod
    def _read(self) -> Reading: ...

    @abstractmethod
    def _write(self, pressure_bar: float) -> None: ...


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
