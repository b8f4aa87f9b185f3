"""The real-time loop: the simulator's controller object against a rig clock, safely.

Every cycle, at an absolute deadline ``t0 + k * period`` (sleep, then a
short spin): read the rig, check the reading, step the controller with
the *measured* period, clamp and rate-limit the pressure, write it, feed
the device watchdog, and hand the sample to the log writer through a
bounded queue (no disk I/O in the loop). Where the rig reads its output
back with each sample, the loop compares it with its own last command and
stops with ``command_mismatch`` when another writer changed it. Any fault
stops the loop; the loop then commands 0 bar (vent), confirms it was
accepted, and closes.
SIGINT/SIGTERM only set a flag that the loop checks every cycle.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from .._validate import validate_positive
from ..control.integral import IntegralController
from ..control.pressure import PressureController
from ..control.reference import as_reference, check_range
from ..errors import ParameterError
from .base import Rig, RigError
from .log import LogWriter

__all__ = ["SafetyLimits", "RunResult", "run", "FAULTS", "StopFlag"]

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
    """

    p_max_bar: float | None = None
    max_rate_bar_per_s: float = 20.0
    max_speed_m_per_s: float = 2.0
    stroke_margin_m: float = 0.005
    stale_cycles: int = 5
    max_consecutive_overruns: int = 5
    command_tolerance_bar: float = 0.002

    def __post_init__(self) -> None:
        if self.p_max_bar is not None:
            object.__setattr__(self, "p_max_bar", validate_positive("p_max_bar", self.p_max_bar, "bar"))
        for name, unit in (("max_rate_bar_per_s", "bar/s"), ("max_speed_m_per_s", "m/s"), ("stroke_margin_m", "m"),
                           ("command_tolerance_bar", "bar")):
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


class _Record:
    """Per-cycle samples in fixed-size blocks, joined once at the end.

    A long run allocates only what it records, and no cycle ever copies what
    was recorded before (a doubling buffer would stall the loop for hundreds
    of ms at a few 10^5 samples).
    """

    KEYS = ("t", "x_ref", "x", "p_cmd", "p_meas", "lateness", "cycle")
    BLOCK = 1 << 16

    def __init__(self, n_expected: int) -> None:
        self.n = 0
        self._i = 0
        self.blocks = [np.empty((len(self.KEYS), max(16, min(n_expected, self.BLOCK))))]

    def add(self, values: tuple) -> None:
        if self._i == self.blocks[-1].shape[1]:
            self.blocks.append(np.empty((len(self.KEYS), self.BLOCK)))
            self._i = 0
        self.blocks[-1][:, self._i] = values
        self._i += 1
        self.n += 1

    def columns(self) -> dict[str, np.ndarray]:
        a = np.concatenate(self.blocks, axis=1)[:, :self.n]
        return {k: a[i].copy() for i, k in enumerate(self.KEYS)}


def _check_run(rig: Rig, period: float, duration: float, ref, log_dir) -> None:
    """Refuse, before anything is opened, what cannot run safely: the same reference rules as simulate()."""
    wd = rig.watchdog_s
    if wd is not None and period > wd / 2:
        raise ParameterError(
            f"`period` must be <= {wd / 2:g} s, half the rig's {wd:g} s watchdog (one late cycle must not trip "
            f"it); got {period:g}")
    t = np.linspace(0.0, duration, int(min(math.ceil(duration / period), 1_000_000)) + 1)
    check_range(ref, np.asarray(ref.value(t), dtype=float), x_max=rig.stroke_m[1])
    if log_dir is not None:
        d = Path(log_dir)
        if d.exists() and not d.is_dir():
            raise ParameterError(f"`log_dir` must be a folder; got {str(d)!r}, an existing file")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(f"`log_dir` must be a folder that can be created; got {str(d)!r} "
                                 f"({exc.strerror or exc})") from None


def _unfed(gap: float, watchdog_s: float) -> str:
    return f"{gap:.3f} s between two watchdog feeds, longer than the rig's {watchdog_s:g} s watchdog (it has vented)"


def _sleep_until(deadline: float, spin: float) -> None:
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        if left > spin:
            time.sleep(left - spin)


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
) -> RunResult:
    """Run ``controller`` on ``rig`` for ``duration`` s at ``period`` s.

    Parameters
    ----------
    rig : Rig
        Opened here if it is not open; always vented and closed at the end.
    controller : PressureController or IntegralController
        The same objects as in simulation; an IntegralController's ``u`` is
        scaled to the rig's full scale.
    reference : reference, float or callable
        Position reference, m, as for :func:`~mckibben.simulate` (time from the start).
    period, duration : float
        Loop period and run length, s. ``period`` must be at most half the
        rig's watchdog timeout, where it has one.
    log_dir : path, optional
        Folder for the crash-safe ``.mlog`` of this run (created if missing).
    progress : callable, optional
        Called about every ``progress_every`` s with a dict (t, x, error, p, overruns).
    """
    period = validate_positive("period", period, "s")
    duration = validate_positive("duration", duration, "s")
    if not isinstance(controller, (PressureController, IntegralController)):
        raise ParameterError(
            f"`controller` must be a PressureController or IntegralController; got {type(controller).__name__}"
        )
    lim = limits or SafetyLimits()
    ref = as_reference(reference)
    _check_run(rig, period, duration, ref, log_dir)
    stop = stop or StopFlag()
    old_handlers = {}
    if install_signal_handlers and threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old_handlers[sig] = signal.signal(sig, lambda s, f: stop.set(f"signal {signal.Signals(s).name}"))
    writer = None
    log_path = None
    rec = _Record(int(min(duration / period, 1e9)) + 2)
    reason, detail = "duration", ""
    overruns = consecutive = 0
    vented = False
    p_max = rig.p_max_bar
    t0 = time.perf_counter()
    # Warm up the compiled law before the rig is opened: its watchdog starts counting at open.
    controller.step(controller.init(0.0), 0.0, 0.0, period)
    try:
        if not rig.is_open:
            rig.open()
        p_max = min(lim.p_max_bar or rig.p_max_bar, rig.p_max_bar)
        lo, hi = rig.stroke_m
        if log_dir is not None:
            stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S-%f")
            log_path = Path(log_dir) / f"run-{stamp}.mlog"
            info = dict(meta or {}, period_s=period, duration_s=duration, rig=type(rig).__name__,
                        started_utc=stamp, p_max_bar=p_max, stroke_m=list(rig.stroke_m))
            writer = LogWriter(log_path, info)
        first = rig.read()
        x0 = first.position_m
        scale = 1.0 if isinstance(controller, PressureController) else p_max
        state = controller.init(x0)
        rig.write(0.0)
        rig.feed()
        t_fed = time.perf_counter()
        prev_x, prev_seq, prev_rt = x0, first.sequence, first.t
        same = 0
        p_cmd = 0.0
        t0 = time.perf_counter()
        t_prev = t0
        next_progress = 0.0
        k = 0
        while True:
            deadline = t0 + k * period
            _sleep_until(deadline, spin_s)
            now = time.perf_counter()
            late = now - deadline
            t = now - t0
            if t >= duration:
                break
            if stop.is_set():
                reason, detail = "signal", stop.reason
                break
            if late > period:
                overruns += 1
                consecutive += 1
                if rig.watchdog_s is not None and now - t_fed > rig.watchdog_s:
                    reason, detail = "overruns", _unfed(now - t_fed, rig.watchdog_s)
                    break
                k = int((now - t0) / period)  # skip the missed cycles, keep the grid
                if consecutive > lim.max_consecutive_overruns:
                    reason, detail = "overruns", f"{consecutive} consecutive cycles later than one period"
                    break
            else:
                consecutive = 0
            dt = now - t_prev if k > 0 else period
            t_prev = now
            try:
                r = rig.read()
            except RigError as exc:
                reason, detail = "lost_connection", str(exc)
                break
            x = r.position_m
            if not math.isfinite(x) or (r.pressure_bar is not None and not math.isfinite(r.pressure_bar)):
                reason, detail = "nonfinite_reading", f"position {x!r}, pressure {r.pressure_bar!r}"
                break
            if abs(x - prev_x) > lim.max_speed_m_per_s * max(dt, period) + 1e-4:
                reason, detail = "position_jump", f"{(x - prev_x) * 1e3:.2f} mm in {dt * 1e3:.1f} ms"
                break
            if not (lo - lim.stroke_margin_m <= x <= hi + lim.stroke_margin_m):
                reason, detail = "outside_stroke", f"x = {x:.4f} m outside [{lo:g}, {hi:g}] m"
                break
            fresh = (r.sequence != prev_seq) if r.sequence is not None else (r.t != prev_rt)
            same = 0 if fresh else same + 1
            if same >= lim.stale_cycles:
                reason, detail = "stale_reading", f"no new sample for {same} cycles"
                break
            prev_x, prev_seq, prev_rt = x, r.sequence, r.t
            if r.command_bar is not None and abs(r.command_bar - p_cmd) > lim.command_tolerance_bar:
                reason, detail = "command_mismatch", (
                    f"the rig's output reads {r.command_bar:.3f} bar but this loop commanded {p_cmd:.3f} bar: "
                    f"another writer (or the device) changed it")
                break
            x_ref = float(ref.value(t))
            u, state = controller.step(state, x_ref, x, dt)
            target = u * scale
            if not math.isfinite(target):
                reason, detail = "controller_nonfinite", f"command {target!r}"
                break
            step_max = lim.max_rate_bar_per_s * dt
            target = min(max(target, p_cmd - step_max), p_cmd + step_max)
            target = min(max(target, 0.0), p_max)
            try:
                p_cmd = rig.write(target)
                rig.feed()
            except RigError as exc:
                reason, detail = "lost_connection", str(exc)
                break
            fed = time.perf_counter()
            if rig.watchdog_s is not None and fed - t_fed > rig.watchdog_s:
                reason, detail = "overruns", _unfed(fed - t_fed, rig.watchdog_s)
                break
            t_fed = fed
            rec.add((t, x_ref, x, p_cmd, np.nan if r.pressure_bar is None else r.pressure_bar, late, dt))
            if writer is not None and not writer.put(
                (t, time.time(), x_ref, x, p_cmd, r.pressure_bar, late, dt, overruns, "")
            ):
                reason, detail = "log_stalled", "the log writer's buffer is full"
                break
            if progress is not None and t >= next_progress:
                progress(dict(t=t, x=x, error=x_ref - x, p=p_cmd, overruns=overruns))
                next_progress = t + progress_every
            k += 1
    finally:
        try:
            if rig.is_open:
                rig.write(0.0)
                held = rig.commanded_bar()  # confirm where the device can be read back
                vented = held is None or held <= 1e-3
                if not vented:
                    detail = detail + ("; " if detail else "") + f"vent not confirmed: output reads {held:g} bar"
        except RigError as exc:
            detail = detail + ("; " if detail else "") + f"vent not confirmed: {exc}"
        try:
            rig.close()
        except RigError:
            pass
        if writer is not None:
            t_end = time.perf_counter() - t0
            if reason in FAULTS:
                writer.put((t_end, time.time(), None, None, 0.0, None, None, None, overruns, f"{reason}: {detail}"))
            writer.close(dict(stop_reason=reason, detail=detail, vented=vented, overruns=overruns, cycles=rec.n))
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
    return RunResult(**rec.columns(), stop_reason=reason, fault_detail=detail, overruns=overruns, vented=vented,
                     period=period, log_path=log_path, p_max_bar=p_max)
