"""The real-time loop: the simulator's controller object against a rig clock, safely.

Every cycle, at an absolute deadline ``t0 + k * period`` (sleep, then a
short spin): read the rig, check the reading, step the controller with
the *measured* period, clamp and rate-limit the pressure, write it, feed
the device watchdog, and hand the sample to the log writer through a
bounded queue (no disk I/O in the loop) as a named
:class:`~mckibben.rig.log.LogRow`. Where the rig reads its output
back with each sample, the loop compares it with its own last command and
stops with ``command_mismatch`` when another writer changed it. Any fault
stops the loop; the loop then commands 0 bar (vent), confirms it was
accepted, and closes.
SIGINT/SIGTERM only set a flag that the loop checks every cycle.

Any controller that follows the protocol of :mod:`mckibben.control.base`
runs here (checked by its ``init``/``step``, not by its class): its
command ``u`` in ``output_range`` is mapped onto [0, the pressure ceiling]
bar; a :class:`~mckibben.control.pressure.PressureController` commands bar.

On a :class:`~mckibben.rig.base.JointRig` (two muscles on a pulley) the
same loop runs in :mod:`mckibben.rig.joint_loop`: the command is split
into two pressures by a :class:`~mckibben.control.cocontraction.CoContraction`
and every stop ends in the rig's safe state (vent both, or hold ``P0``).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from .._validate import validate_finite, validate_nonnegative, validate_positive
from ..control.base import Controller
from ..control.pressure import PressureController
from ..control.reference import as_reference, check_range
from ..errors import ParameterError
from ..layout import Layout
from .base import Reading, Rig, RigError
from .log import LogRow, LogWriter

__all__ = ["SafetyLimits", "RunOptions", "RunResult", "run", "FAULTS", "StopFlag"]

FAULTS = (
    "nonfinite_reading",
    "position_jump",
    "outside_stroke",
    "stale_reading",
    "lost_connection",
    "overruns",
    "log_stalled",
    "controller_nonfinite",
    "command_mismatch",
)
"""Causes that stop a run (besides the normal ``duration`` and ``signal`` stops)."""


@dataclass(frozen=True)
class SafetyLimits:
    """Limits the loop enforces every cycle.

    Parameters
    ----------
    p_max_bar : float or None
        Pressure ceiling, bar (None: the rig's full scale).
    max_rate_bar_per_s : float
        Largest change of the command per second, bar/s.
    max_speed_m_per_s : float
        Fastest physically possible motion; a larger jump between two
        readings is a sensor fault, m/s.
    stroke_margin_m : float
        Tolerance outside the rig's stroke, m.
    stale_cycles : int
        Consecutive cycles with an unchanged device sequence counter (or
        timestamp) before the reading counts as stale.
    max_consecutive_overruns : int
        Consecutive late cycles (later than one period) before stopping.
    command_tolerance_bar : float
        Largest accepted difference between the output the rig reads back
        and this loop's last command, bar (a raw count of the preset map is
        about 2e-4 bar); a larger one means another writer.
    max_speed_rad_per_s : float
        On a joint rig: the fastest possible rotation, rad/s (a larger jump
        is a sensor fault).
    angle_margin_rad : float
        On a joint rig: tolerance outside its angle range, rad.
    """

    p_max_bar: float | None = None
    max_rate_bar_per_s: float = 20.0
    max_speed_m_per_s: float = 2.0
    stroke_margin_m: float = 0.005
    stale_cycles: int = 5
    max_consecutive_overruns: int = 5
    command_tolerance_bar: float = 0.002
    max_speed_rad_per_s: float = 30.0
    angle_margin_rad: float = 0.05

    def __post_init__(self) -> None:
        if self.p_max_bar is not None:
            object.__setattr__(self, "p_max_bar", validate_positive("p_max_bar", self.p_max_bar, "bar"))
        for name, unit in (("max_rate_bar_per_s", "bar/s"), ("max_speed_m_per_s", "m/s"), ("stroke_margin_m", "m"),
                           ("command_tolerance_bar", "bar"), ("max_speed_rad_per_s", "rad/s"),
                           ("angle_margin_rad", "rad")):
            object.__setattr__(self, name, validate_positive(name, getattr(self, name), unit))
        for name in ("stale_cycles", "max_consecutive_overruns"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"`{name}` must be a whole number >= 1; got {v!r}")


class StopFlag:
    """Set by SIGINT/SIGTERM (or by hand); the loop stops at its next cycle."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def set(self, reason: str = "stop requested") -> None:
        self.reason = reason
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()


@dataclass(frozen=True)
class RunResult:
    """What a run did.

    Attributes
    ----------
    t, x_ref, x, p_cmd : ndarray
        Per cycle: time from start (s), reference and position (m), command (bar).
    p_meas : ndarray
        Measured pressure, bar (NaN where not measured).
    lateness, cycle : ndarray
        Wake-up lateness after the deadline and measured period, s.
    stop_reason : str
        ``"duration"``, ``"signal"`` or one of :data:`FAULTS`.
    fault_detail : str
    overruns : int
        Cycles that woke more than one period late.
    vented : bool
        The final 0 bar command was accepted, and read back as 0 where the
        device allows it.
    log_path : Path or None
    """

    t: np.ndarray
    x_ref: np.ndarray
    x: np.ndarray
    p_cmd: np.ndarray
    p_meas: np.ndarray
    lateness: np.ndarray
    cycle: np.ndarray
    stop_reason: str
    fault_detail: str
    overruns: int
    vented: bool
    period: float
    log_path: Path | None = None
    p_max_bar: float = math.inf
    extra: dict = field(default_factory=dict)

    # Read by analysis.metrics.step_metrics, so a rig run gets the same metrics as a simulation.
    limit_contact = False
    stick_slip_transitions = 0

    @property
    def diverged(self) -> bool:
        """True if a recorded position is not finite."""
        return bool(not np.all(np.isfinite(self.x)))

    @property
    def saturated(self) -> bool:
        """True if the command reached the pressure ceiling."""
        return bool(np.any(self.p_cmd >= self.p_max_bar))

    @property
    def faulted(self) -> bool:
        """True if a fault (not the duration or a signal) stopped the run."""
        return self.stop_reason in FAULTS

    def timing(self) -> dict:
        """Achieved rate and jitter of the measured period (median, p99, max), s."""
        c = self.cycle[1:] if self.cycle.size > 1 else self.cycle
        if c.size == 0:
            return {}
        dev = np.abs(c - self.period)
        return {
            "rate_hz": float(1.0 / np.median(c)),
            "period_median_s": float(np.median(c)),
            "jitter_median_s": float(np.median(dev)),
            "jitter_p99_s": float(np.percentile(dev, 99)),
            "jitter_max_s": float(np.max(dev)),
            "lateness_p99_s": float(np.percentile(self.lateness, 99)),
        }


RECORD = Layout("t", "x_ref", "x", "p_cmd", "p_meas", "lateness", "cycle",
                units=("s", "m", "m", "bar", "bar", "s", "s"))
"""Rows of the in-memory record, one column per cycle; the names are :class:`RunResult`'s fields."""


class _Record:
    """Per-cycle samples in fixed-size blocks (rows: :data:`RECORD`), joined once at the end.

    A long run allocates only what it records, and no cycle ever copies what
    was recorded before (a doubling buffer would stall the loop for hundreds
    of ms at a few 10^5 samples).
    """

    KEYS = RECORD.names
    """The names of the default layout (:data:`RECORD`)."""
    BLOCK = 1 << 16

    def __init__(self, n_expected: int, layout: Layout = RECORD) -> None:
        self.layout = layout
        self.n = 0
        self._i = 0
        self.blocks = [np.empty((layout.size, max(16, min(n_expected, self.BLOCK))))]

    def add(self, values: tuple) -> None:
        """Append one cycle: ``values`` in the layout's order."""
        if self._i == self.blocks[-1].shape[1]:
            self.blocks.append(np.empty((self.layout.size, self.BLOCK)))
            self._i = 0
        self.blocks[-1][:, self._i] = values
        self._i += 1
        self.n += 1

    def columns(self) -> dict[str, np.ndarray]:
        """Every recorded cycle, one array per name of the layout."""
        a = np.concatenate(self.blocks, axis=1)[:, :self.n]
        return {k: a[self.layout.index(k)].copy() for k in self.layout.names}


@dataclass(frozen=True)
class RunOptions:
    """How :func:`run` runs: its clock, limits, log, stop and progress report (validated).

    Parameters
    ----------
    period, duration : float
        Loop period and run length, s.
    limits : SafetyLimits
        What the loop enforces every cycle.
    log_dir : path or None
        Folder for the run's ``.mlog`` (None: no log).
    meta : dict or None
        Extra metadata for the log's first line.
    stop : StopFlag or None
        A flag that stops the run at its next cycle (None: a new one).
    progress : callable or None
        Called about every ``progress_every`` s with a dict (t, x, error, p, overruns).
    progress_every : float
        Interval between two progress calls, s (>= 0).
    install_signal_handlers : bool
        SIGINT/SIGTERM set the stop flag during the run (main thread only).
    spin_s : float
        The loop sleeps until ``spin_s`` before each deadline, then spins, s (>= 0).
    observe_s : float
        Joint rigs: after a stop, the loop keeps reading (and logging) the
        rig in its safe state for this long, s (>= 0), so that the log shows
        what the safe state did (the joint falling when vented).
    """

    period: float
    duration: float
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    log_dir: object = None
    meta: dict | None = None
    stop: StopFlag | None = None
    progress: Callable[[dict], None] | None = None
    progress_every: float = 0.25
    install_signal_handlers: bool = True
    spin_s: float = 0.002
    observe_s: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", validate_positive("period", self.period, "s"))
        object.__setattr__(self, "duration", validate_positive("duration", self.duration, "s"))
        if self.limits is None:
            object.__setattr__(self, "limits", SafetyLimits())
        elif not isinstance(self.limits, SafetyLimits):
            raise ParameterError(f"`limits` must be a SafetyLimits or None; got {type(self.limits).__name__}")
        object.__setattr__(self, "progress_every",
                           validate_nonnegative("progress_every", self.progress_every, "s"))
        object.__setattr__(self, "spin_s", validate_nonnegative("spin_s", self.spin_s, "s"))
        object.__setattr__(self, "observe_s", validate_nonnegative("observe_s", self.observe_s, "s"))


def _check_run(rig: Rig, period: float, duration: float, ref, log_dir) -> None:
    """Refuse, before anything is opened, what cannot run safely: the same reference rules as simulate()."""
    _check_period(rig.watchdog_s, period)
    t = np.linspace(0.0, duration, int(min(math.ceil(duration / period), 1_000_000)) + 1)
    check_range(ref, np.asarray(ref.value(t), dtype=float), x_max=rig.stroke_m[1])
    _check_log_dir(log_dir)


def _check_period(wd: float | None, period: float) -> None:
    """The loop period (s) must be at most half the rig's watchdog timeout ``wd`` (s, None: none)."""
    if wd is not None and period > wd / 2:
        raise ParameterError(
            f"`period` must be <= {wd / 2:g} s, half the rig's {wd:g} s watchdog (one late cycle must not trip "
            f"it); got {period:g}")


def _check_log_dir(log_dir) -> None:
    """``log_dir`` (None: no log) must be a folder, created here if missing."""
    if log_dir is not None:
        d = Path(log_dir)
        if d.exists() and not d.is_dir():
            raise ParameterError(f"`log_dir` must be a folder; got {str(d)!r}, an existing file")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(f"`log_dir` must be a folder that can be created; got {str(d)!r} "
                                 f"({exc.strerror or exc})") from None


def _check_controller(controller) -> None:
    """Refuse what does not follow the controller protocol.

    The loop takes a :class:`~mckibben.control.base.Controller` (any
    controller of the package), a
    :class:`~mckibben.control.pressure.PressureController`, or any object
    with ``init(x0)`` and ``step(state, x_ref, x, dt) -> (u, state)`` (duck
    typing) whose ``output_range`` (default ``(0, 1)``) is a range.
    """
    duck = callable(getattr(controller, "init", None)) and callable(getattr(controller, "step", None))
    if isinstance(controller, type) or not (isinstance(controller, (Controller, PressureController)) or duck):
        got = f"the class {controller.__name__}" if isinstance(controller, type) else type(controller).__name__
        raise ParameterError(
            "`controller` must follow the controller protocol (init(x0) and step(state, x_ref, x, dt)), e.g. an "
            f"IntegralController, a PressureController or any control.base.Controller instance; got {got}"
        )
    _command_map(controller, 1.0)


def _command_map(controller, p_max: float) -> tuple[float, float]:
    """``(offset, gain)``: the pressure asked for (bar) is ``(u - offset) * gain``.

    A PressureController's ``u`` is already in bar (gain 1); a controller
    whose commands mean fixed pressures (``command_scale_bar``: the bar of
    ``u = 1``, e.g. a policy) is mapped onto that scale (the loop's ceiling
    then clips it); any other controller's ``output_range`` is mapped
    linearly onto ``[0, p_max]`` bar (an activation in [0, 1]: ``u * p_max``).
    """
    if isinstance(controller, PressureController):
        return 0.0, 1.0
    scale = getattr(controller, "command_scale_bar", None)
    if scale is not None:
        p_max = validate_positive("controller.command_scale_bar", scale, "bar")
    rng = getattr(controller, "output_range", (0.0, 1.0))
    try:
        lo, hi = rng
    except (TypeError, ValueError):
        lo = hi = math.nan
    lo, hi = validate_finite("controller.output_range", lo), validate_finite("controller.output_range", hi)
    if not hi > lo:
        raise ParameterError(f"`controller.output_range` must be (lo, hi) with hi > lo; got {rng!r}")
    return lo, p_max / (hi - lo)


def _unfed(gap: float, watchdog_s: float) -> str:
    return f"{gap:.3f} s between two watchdog feeds, longer than the rig's {watchdog_s:g} s watchdog (it has vented)"


def _sleep_until(deadline: float, spin: float) -> None:
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        if left > spin:
            time.sleep(left - spin)


def _install_signal_handlers(stop: StopFlag) -> dict:
    """SIGINT/SIGTERM set ``stop`` (main thread only); returns the handlers they replace."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, lambda s, f: stop.set(f"signal {signal.Signals(s).name}"))
            for sig in (signal.SIGINT, signal.SIGTERM)}


class _Halt(NamedTuple):
    """Why the cycles end: ``reason`` (``"signal"`` or one of :data:`FAULTS`) and its detail."""

    reason: str
    detail: str


class _Loop:
    """One run: the rig, the controller, the clocks and counters of its cycles (see :func:`run`)."""

    def __init__(self, rig: Rig, controller, ref, opts: RunOptions) -> None:
        self.rig, self.ctl, self.ref, self.opts, self.lim = rig, controller, ref, opts, opts.limits
        self.stop = opts.stop or StopFlag()
        self.rec = _Record(int(min(opts.duration / opts.period, 1e9)) + 2)
        self.reason, self.detail = "duration", ""
        self.overruns = self.consecutive = 0
        self.vented = False
        self.p_max = rig.p_max_bar
        self.writer: LogWriter | None = None
        self.log_path: Path | None = None
        self.t0 = time.perf_counter()

    def execute(self) -> RunResult:
        """Start, cycle until the duration or a stop, then vent, close and write the end of the log."""
        # Warm up the compiled law before the rig is opened: its watchdog starts counting at open.
        self.ctl.step(self.ctl.init(0.0), 0.0, 0.0, self.opts.period)
        handlers = _install_signal_handlers(self.stop) if self.opts.install_signal_handlers else {}
        try:
            self._start()
            halt = self._cycles()
            if halt is not None:
                self.reason, self.detail = halt
        finally:
            try:
                self._finish()
            finally:
                for sig, h in handlers.items():
                    signal.signal(sig, h)
        return self._result()

    def _result(self) -> RunResult:
        return RunResult(**self.rec.columns(), stop_reason=self.reason, fault_detail=self.detail,
                         overruns=self.overruns, vented=self.vented, period=self.opts.period,
                         log_path=self.log_path, p_max_bar=self.p_max)

    # -- setup -------------------------------------------------------------
    def _start(self) -> None:
        """Open the rig and the log, read the start position, command 0 bar, start the clock."""
        rig = self.rig
        if not rig.is_open:
            rig.open()
        self.p_max = min(self.lim.p_max_bar or rig.p_max_bar, rig.p_max_bar)
        if self.opts.log_dir is not None:
            self._open_log()
        first = rig.read()
        self.offset, self.gain = _command_map(self.ctl, self.p_max)
        self.state = self.ctl.init(first.position_m)
        self.stroke = rig.stroke_m
        rig.write(0.0)
        rig.feed()
        self.t_fed = time.perf_counter()
        self.prev_x, self.prev_seq, self.prev_rt = first.position_m, first.sequence, first.t
        self.same = 0
        self.p_cmd = 0.0
        self.t0 = time.perf_counter()
        self.t_prev = self.t0
        self.next_progress = 0.0

    def _open_log(self) -> None:
        o, rig = self.opts, self.rig
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S-%f")
        self.log_path = Path(o.log_dir) / f"run-{stamp}.mlog"
        info = dict(o.meta or {}, period_s=o.period, duration_s=o.duration, rig=type(rig).__name__,
                    started_utc=stamp, p_max_bar=self.p_max, stroke_m=list(rig.stroke_m))
        self.writer = LogWriter(self.log_path, info)

    # -- the timed cycles --------------------------------------------------
    def _cycles(self) -> _Halt | None:
        """Every ``period`` s at an absolute deadline until the duration (None) or a stop (its :class:`_Halt`)."""
        o = self.opts
        k = 0
        while True:
            deadline = self.t0 + k * o.period
            _sleep_until(deadline, o.spin_s)
            now = time.perf_counter()
            late = now - deadline
            t = now - self.t0
            if t >= o.duration:
                return None
            if self.stop.is_set():
                return _Halt("signal", self.stop.reason)
            if late > o.period:
                halt = self._overrun(now)
                if halt is not None:
                    return halt
                k = int((now - self.t0) / o.period)  # skip the missed cycles, keep the grid
            else:
                self.consecutive = 0
            dt = now - self.t_prev if k > 0 else o.period
            self.t_prev = now
            halt = self._cycle(t, late, dt)
            if halt is not None:
                return halt
            k += 1

    def _cycle(self, t: float, late: float, dt: float) -> _Halt | None:
        """Read and check, step the controller on the measured ``dt`` (s), command, record, log, report."""
        try:
            r = self.rig.read()
        except RigError as exc:
            return _Halt("lost_connection", str(exc))
        halt = self._check_reading(r, dt)
        if halt is not None:
            return halt
        x = r.position_m
        x_ref = float(self.ref.value(t))
        u, self.state = self.ctl.step(self.state, x_ref, x, dt)
        halt = self._command(u, dt)
        if halt is not None:
            return halt
        p_cmd = self.p_cmd
        self.rec.add((t, x_ref, x, p_cmd, np.nan if r.pressure_bar is None else r.pressure_bar, late, dt))
        if self.writer is not None and not self.writer.put(
            LogRow(t, time.time(), x_ref, x, p_cmd, r.pressure_bar, late, dt, self.overruns, "")
        ):
            return _Halt("log_stalled", "the log writer's buffer is full")
        progress = self.opts.progress
        if progress is not None and t >= self.next_progress:
            progress(dict(t=t, x=x, error=x_ref - x, p=p_cmd, overruns=self.overruns))
            self.next_progress = t + self.opts.progress_every
        return None

    def _command(self, u: float, dt: float) -> _Halt | None:
        """Rate-limit and clamp the controller's ``u`` as bar, write it (``p_cmd``) and feed the watchdog."""
        target = (u - self.offset) * self.gain
        if not math.isfinite(target):
            return _Halt("controller_nonfinite", f"command {target!r}")
        step_max = self.lim.max_rate_bar_per_s * dt
        target = min(max(target, self.p_cmd - step_max), self.p_cmd + step_max)
        target = min(max(target, 0.0), self.p_max)
        try:
            self.p_cmd = self.rig.write(target)
            self.rig.feed()
        except RigError as exc:
            return _Halt("lost_connection", str(exc))
        fed = time.perf_counter()
        halt = self._check_fed(fed)
        self.t_fed = fed
        return halt

    # -- safety and watchdog -----------------------------------------------
    def _overrun(self, now: float) -> _Halt | None:
        """Count a cycle that woke more than one period late; stop on an unfed watchdog or too many in a row."""
        self.overruns += 1
        self.consecutive += 1
        halt = self._check_fed(now)
        if halt is None and self.consecutive > self.lim.max_consecutive_overruns:
            halt = _Halt("overruns", f"{self.consecutive} consecutive cycles later than one period")
        return halt

    def _check_fed(self, now: float) -> _Halt | None:
        """A stop if the rig's watchdog went unfed longer than its timeout (it has vented by itself)."""
        wd = self.rig.watchdog_s
        if wd is not None and now - self.t_fed > wd:
            return _Halt("overruns", _unfed(now - self.t_fed, wd))
        return None

    def _check_reading(self, r: Reading, dt: float) -> _Halt | None:
        """A stop unless the reading is finite, of a plausible speed, in stroke, fresh, and shows our command."""
        lim, x = self.lim, r.position_m
        if not math.isfinite(x) or (r.pressure_bar is not None and not math.isfinite(r.pressure_bar)):
            return _Halt("nonfinite_reading", f"position {x!r}, pressure {r.pressure_bar!r}")
        if abs(x - self.prev_x) > lim.max_speed_m_per_s * max(dt, self.opts.period) + 1e-4:
            return _Halt("position_jump", f"{(x - self.prev_x) * 1e3:.2f} mm in {dt * 1e3:.1f} ms")
        lo, hi = self.stroke
        if not (lo - lim.stroke_margin_m <= x <= hi + lim.stroke_margin_m):
            return _Halt("outside_stroke", f"x = {x:.4f} m outside [{lo:g}, {hi:g}] m")
        fresh = (r.sequence != self.prev_seq) if r.sequence is not None else (r.t != self.prev_rt)
        self.same = 0 if fresh else self.same + 1
        if self.same >= lim.stale_cycles:
            return _Halt("stale_reading", f"no new sample for {self.same} cycles")
        self.prev_x, self.prev_seq, self.prev_rt = x, r.sequence, r.t
        if r.command_bar is not None and abs(r.command_bar - self.p_cmd) > lim.command_tolerance_bar:
            return _Halt("command_mismatch", (
                f"the rig's output reads {r.command_bar:.3f} bar but this loop commanded {self.p_cmd:.3f} bar: "
                f"another writer (or the device) changed it"))
        return None

    # -- finishing -----------------------------------------------------------
    def _finish(self) -> None:
        """Command 0 bar and confirm it, close the rig, then write the fault row and the log's end line."""
        try:
            if self.rig.is_open:
                self.rig.write(0.0)
                held = self.rig.commanded_bar()  # confirm where the device can be read back
                self.vented = held is None or held <= 1e-3
                if not self.vented:
                    self._note(f"vent not confirmed: output reads {held:g} bar")
        except RigError as exc:
            self._note(f"vent not confirmed: {exc}")
        try:
            self.rig.close()
        except RigError:
            pass
        if self.writer is not None:
            if self.reason in FAULTS:
                self.writer.put(LogRow(t_s=time.perf_counter() - self.t0, unix_s=time.time(), x_ref_m=None,
                                       x_m=None, p_cmd_bar=0.0, p_meas_bar=None, lateness_s=None, cycle_s=None,
                                       overruns=self.overruns, fault=f"{self.reason}: {self.detail}"))
            self.writer.close(dict(stop_reason=self.reason, detail=self.detail, vented=self.vented,
                                   overruns=self.overruns, cycles=self.rec.n))

    def _note(self, text: str) -> None:
        self.detail = self.detail + ("; " if self.detail else "") + text


def run(
    rig: Rig,
    controller,
    reference,
    *,
    period: float,
    duration: float,
    limits: SafetyLimits | None = None,
    log_dir=None,
    meta: dict | None = None,
    stop: StopFlag | None = None,
    progress: Callable[[dict], None] | None = None,
    progress_every: float = 0.25,
    install_signal_handlers: bool = True,
    spin_s: float = 0.002,
    cocontraction=None,
    observe_s: float = 0.5,
) -> RunResult:
    """Run ``controller`` on ``rig`` for ``duration`` s at ``period`` s.

    Parameters
    ----------
    rig : Rig or JointRig
        Opened here if it is not open; always vented (a joint rig: put in
        its safe state) and closed at the end.
    controller : Controller, PressureController or any object with init and step
        The same objects as in simulation, checked by protocol, not by
        class: anything with ``init(x0)`` and ``step(state, x_ref, x, dt)``.
        A PressureController's ``u`` is in bar; any other controller's ``u``
        (in its ``output_range``, an activation in [0, 1] by default) is
        mapped linearly onto [0, the pressure ceiling] bar.
    reference : reference, float or callable
        Position reference, m (rad on a joint rig), as for :func:`~mckibben.simulate` (time from the start).
    period, duration : float
        Loop period and run length, s. ``period`` must be at most half the
        rig's watchdog timeout, where it has one.
    limits, log_dir, meta, stop, progress, progress_every, install_signal_handlers, spin_s
        As :class:`RunOptions` (``log_dir``: folder for the crash-safe
        ``.mlog`` of this run, created if missing; ``progress``: called
        about every ``progress_every`` s with a dict (t, x, error, p, overruns)).
    cocontraction : CoContraction or None
        Joint rigs only (required there): how the command ``u`` splits into
        ``(P1, P2)`` (``P0``, span, ``P_max`` in Pa; see
        :mod:`mckibben.control.cocontraction`).
    observe_s : float
        Joint rigs: how long the safe state is read and logged after a stop, s.

    Returns
    -------
    RunResult
        A :class:`~mckibben.rig.joint_loop.JointRunResult` on a joint rig.

    References
    ----------
    Tondu 2014, Section 3.2 (the rig), Section 4 (the joint).
    """
    opts = RunOptions(period=period, duration=duration, limits=limits, log_dir=log_dir, meta=meta, stop=stop,
                      progress=progress, progress_every=progress_every,
                      install_signal_handlers=install_signal_handlers, spin_s=spin_s, observe_s=observe_s)
    from .base import JointRig

    if isinstance(rig, JointRig):
        from .joint_loop import run_joint

        return run_joint(rig, controller, as_reference(reference), opts, cocontraction)
    if cocontraction is not None:
        raise ParameterError("`cocontraction` applies to a joint rig (JointRig) only; got a "
                             f"{type(rig).__name__}")
    _check_controller(controller)
    ref = as_reference(reference)
    _check_run(rig, opts.period, opts.duration, ref, opts.log_dir)
    return _Loop(rig, controller, ref, opts).execute()
