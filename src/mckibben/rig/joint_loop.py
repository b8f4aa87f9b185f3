"""The real-time loop on an antagonistic joint rig: one command, two pressures, a safe state.

The same cycle as :mod:`mckibben.rig.loop` (absolute deadlines, the
controller stepped on the measured period, the watchdog fed, a bounded
log queue, every safety stop of :data:`~mckibben.rig.loop.FAULTS`), with
the joint's differences:

* the controller's command ``u`` (in its ``output_range``, mapped onto
  [0, 1]) is split into ``(P1, P2)`` by a
  :class:`~mckibben.control.cocontraction.CoContraction` (``dP = span (2u - 1)``
  around ``P0``, which may follow a schedule); each pressure is
  rate-limited and clamped to [0, the ceiling] bar, and both are written;
* the angle (rad) is checked against the rig's angle range and the
  fastest plausible rotation; both outputs read back are compared with the
  loop's commands;
* the controller starts in the state that commands ``u = 1/2`` (both
  muscles at ``P0``) where it gives one (its ``equilibrium_state``); the
  outputs start from what the device holds and move to the first commands
  at the rate limit (no step, but a ramp towards ``P0`` on both);
* every stop (the duration, a signal or a fault) ends in the rig's **safe
  state** (:data:`~mckibben.rig.base.SAFE_STATES`): ``"vent"``, both
  muscles at 0 bar, the joint goes limp and falls under gravity; or
  ``"hold-p0"``, both at ``P0``, the joint stays stiff about the
  equilibrium of equal pressures. The loop commands it, confirms it (read
  back), then keeps reading and logging the joint for ``observe_s`` s (the
  log shows what the safe state did) before it closes the rig. The device
  watchdog goes to the same safe state by itself if this process stops.

References
----------
Tondu 2014, Section 3.2 (the rig), Section 4 (the joint, double effect).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..control.cocontraction import CoContraction
from ..control.pressure import PressureController
from ..control.reference import check_range
from ..errors import ParameterError
from ..layout import Layout
from ..models.mckibben import BAR
from .base import JointReading, JointRig, RigError
from .log import JOINT_COLUMNS, JointLogRow, LogWriter
from .loop import (FAULTS, RunOptions, RunResult, _check_controller, _check_log_dir, _check_period, _command_map,
                   _Halt, _Loop, _Record)

__all__ = ["JointRunResult", "run_joint", "JOINT_RECORD"]

JOINT_RECORD = Layout("t", "x_ref", "x", "p1_cmd", "p2_cmd", "p1_meas", "p2_meas", "lateness", "cycle",
                      units=("s", "rad", "rad", "bar", "bar", "bar", "bar", "s", "s"))
"""Rows of a joint run's in-memory record, one column per cycle (the fields of :class:`JointRunResult`)."""
OBSERVED = Layout("t", "x", "p1_meas", "p2_meas", units=("s", "rad", "bar", "bar"))
"""Rows recorded in the safe state after a stop (:attr:`JointRunResult.after`)."""


@dataclass(frozen=True)
class JointRunResult(RunResult):
    """What a joint run did: :class:`~mckibben.rig.loop.RunResult` with both muscles' columns.

    ``x_ref`` and ``x`` are angles, rad; ``p_cmd`` and ``p_meas`` the
    pressure difference ``P1 - P2`` commanded and measured, bar.

    Attributes
    ----------
    p1_cmd, p2_cmd, p1_meas, p2_meas : ndarray
        Per cycle: both commands and measured pressures, bar (NaN where not measured).
    safe_state : str
        The safe state the run ended in.
    vented : bool
        (Inherited) the safe state's command was accepted, and read back where the device allows it.
    after : dict of ndarray
        The joint in its safe state after the stop (:data:`OBSERVED`: t from the start in s, angle in
        rad, pressures in bar).
    """

    p1_cmd: np.ndarray = field(default_factory=lambda: np.empty(0))
    p2_cmd: np.ndarray = field(default_factory=lambda: np.empty(0))
    p1_meas: np.ndarray = field(default_factory=lambda: np.empty(0))
    p2_meas: np.ndarray = field(default_factory=lambda: np.empty(0))
    safe_state: str = "vent"
    after: dict = field(default_factory=dict)

    @property
    def saturated(self) -> bool:
        """True if either command reached the pressure ceiling."""
        return bool(np.any(np.maximum(self.p1_cmd, self.p2_cmd) >= self.p_max_bar))


def _nan(v) -> float:
    return np.nan if v is None else v


class _JointLoop(_Loop):
    """One joint run (see :func:`run_joint`)."""

    def __init__(self, rig: JointRig, controller, ref, opts: RunOptions, cc: CoContraction) -> None:
        super().__init__(rig, controller, ref, opts)
        self.cc = cc
        self.rec = _Record(int(min(opts.duration / opts.period, 1e9)) + 2, JOINT_RECORD)
        self.after = {k: [] for k in OBSERVED.names}
        self.t_now = 0.0

    def _result(self) -> JointRunResult:
        c = self.rec.columns()
        return JointRunResult(
            t=c["t"], x_ref=c["x_ref"], x=c["x"], p_cmd=c["p1_cmd"] - c["p2_cmd"], p_meas=c["p1_meas"] - c["p2_meas"],
            lateness=c["lateness"], cycle=c["cycle"], stop_reason=self.reason, fault_detail=self.detail,
            overruns=self.overruns, vented=self.vented, period=self.opts.period, log_path=self.log_path,
            p_max_bar=self.p_max, p1_cmd=c["p1_cmd"], p2_cmd=c["p2_cmd"], p1_meas=c["p1_meas"],
            p2_meas=c["p2_meas"], safe_state=self.rig.safe_state,
            after={k: np.asarray(v, dtype=float) for k, v in self.after.items()})

    # -- setup -------------------------------------------------------------
    def _start(self) -> None:
        """Open the rig and the log, read the start angle, take over the held outputs, start the clock."""
        rig = self.rig
        if not rig.is_open:
            rig.open()
        self.p_max = min(self.lim.p_max_bar or rig.p_max_bar, rig.p_max_bar)
        if self.opts.log_dir is not None:
            self._open_log()
        first = rig.read()
        self.offset, self.gain = _command_map(self.ctl, 1.0)  # u01 = (u - offset) * gain, in [0, 1]
        self.state = self._start_state(first.angle_rad)
        self.stroke = rig.angle_range_rad
        held = first.command_bar if first.command_bar is not None else rig.safe_outputs()
        self.p_cmd = rig.write(*(min(p, self.p_max) for p in held))
        rig.feed()
        self.t_fed = time.perf_counter()
        self.prev_x, self.prev_seq, self.prev_rt = first.angle_rad, first.sequence, first.t
        self.same = 0
        self.t0 = time.perf_counter()
        self.t_prev = self.t0
        self.next_progress = 0.0

    def _start_state(self, theta0: float):
        """The controller's state commanding ``u = 1/2`` (both at P0) at ``theta0``, else its initial state."""
        ctl = self.ctl
        u_mid = self.offset + 0.5 / self.gain
        try:
            cs = ctl.equilibrium_state(theta0, u_mid)
            return ctl.state_type()(*(float(v) for v in cs))
        except (AttributeError, ParameterError, TypeError):
            return ctl.init(theta0)

    def _open_log(self) -> None:
        o, rig = self.opts, self.rig
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S-%f")
        self.log_path = Path(o.log_dir) / f"run-{stamp}.mlog"
        info = dict(o.meta or {}, period_s=o.period, duration_s=o.duration, rig=type(rig).__name__, plant="joint",
                    started_utc=stamp, p_max_bar=self.p_max, angle_range_rad=list(rig.angle_range_rad),
                    safe_state=rig.safe_state, p0_bar=float(self.cc.p0_at(0.0)) / BAR)
        self.writer = LogWriter(self.log_path, info, columns=JOINT_COLUMNS)

    # -- the timed cycles --------------------------------------------------
    def _cycle(self, t: float, late: float, dt: float) -> _Halt | None:
        """Read and check, step the controller, split and command both muscles, record, log, report."""
        try:
            r = self.rig.read()
        except RigError as exc:
            return _Halt("lost_connection", str(exc))
        halt = self._check_reading(r, dt)
        if halt is not None:
            return halt
        x = r.angle_rad
        x_ref = float(self.ref.value(t))
        u, self.state = self.ctl.step(self.state, x_ref, x, dt)
        self.t_now = t
        halt = self._command(u, dt)
        if halt is not None:
            return halt
        (p1, p2), m1, m2 = self.p_cmd, _nan(r.p1_bar), _nan(r.p2_bar)
        self.rec.add((t, x_ref, x, p1, p2, m1, m2, late, dt))
        if self.writer is not None and not self.writer.put(
            JointLogRow(t, time.time(), x_ref, x, p1, p2, r.p1_bar, r.p2_bar, late, dt, self.overruns, "")
        ):
            return _Halt("log_stalled", "the log writer's buffer is full")
        progress = self.opts.progress
        if progress is not None and t >= self.next_progress:
            progress(dict(t=t, x=x, error=x_ref - x, p=p1 - p2, p1=p1, p2=p2, overruns=self.overruns))
            self.next_progress = t + self.opts.progress_every
        return None

    def _command(self, u: float, dt: float) -> _Halt | None:
        """Split ``u`` into (P1, P2) bar, rate-limit and clamp each, write both and feed the watchdog."""
        u01 = (u - self.offset) * self.gain
        if not math.isfinite(u01):
            return _Halt("controller_nonfinite", f"command {u!r}")
        step_max = self.lim.max_rate_bar_per_s * dt
        target = []
        for p_pa, last in zip(self.cc.pressures(min(max(u01, 0.0), 1.0), self.t_now), self.p_cmd):
            p = min(max(p_pa / BAR, last - step_max), last + step_max)
            target.append(min(max(p, 0.0), self.p_max))
        try:
            self.p_cmd = self.rig.write(*target)
            self.rig.feed()
        except RigError as exc:
            return _Halt("lost_connection", str(exc))
        fed = time.perf_counter()
        halt = self._check_fed(fed)
        self.t_fed = fed
        return halt

    def _check_reading(self, r: JointReading, dt: float) -> _Halt | None:
        """A stop unless the reading is finite, of a plausible speed, in range, fresh, and shows our commands."""
        lim, x = self.lim, r.angle_rad
        if not math.isfinite(x) or any(p is not None and not math.isfinite(p) for p in (r.p1_bar, r.p2_bar)):
            return _Halt("nonfinite_reading", f"angle {x!r}, pressures {r.p1_bar!r}, {r.p2_bar!r}")
        if abs(x - self.prev_x) > lim.max_speed_rad_per_s * max(dt, self.opts.period) + 1e-3:
            return _Halt("position_jump", f"{x - self.prev_x:+.3f} rad in {dt * 1e3:.1f} ms")
        lo, hi = self.stroke
        if not (lo - lim.angle_margin_rad <= x <= hi + lim.angle_margin_rad):
            return _Halt("outside_stroke", f"angle {x:.4f} rad outside [{lo:g}, {hi:g}] rad")
        fresh = (r.sequence != self.prev_seq) if r.sequence is not None else (r.t != self.prev_rt)
        self.same = 0 if fresh else self.same + 1
        if self.same >= lim.stale_cycles:
            return _Halt("stale_reading", f"no new sample for {self.same} cycles")
        self.prev_x, self.prev_seq, self.prev_rt = x, r.sequence, r.t
        if r.command_bar is not None:
            for i, (held, cmd) in enumerate(zip(r.command_bar, self.p_cmd), start=1):
                if abs(held - cmd) > lim.command_tolerance_bar:
                    return _Halt("command_mismatch", (
                        f"the rig's output {i} reads {held:.3f} bar but this loop commanded {cmd:.3f} bar: "
                        f"another writer (or the device) changed it"))
        return None

    # -- finishing -----------------------------------------------------------
    def _finish(self) -> None:
        """Command the safe state and confirm it, log the fault, observe the safe state, close, end the log."""
        rig = self.rig
        safe = rig.safe_outputs()
        try:
            if rig.is_open:
                rig.write(*safe)
                held = rig.commanded_bar()
                self.vented = held is None or all(abs(h - s) <= 1e-3 * rig.p_max_bar for h, s in zip(held, safe))
                if not self.vented:
                    self._note(f"safe state {rig.safe_state} not confirmed: outputs read {held[0]:g}, {held[1]:g} bar")
        except RigError as exc:
            self._note(f"safe state {rig.safe_state} not confirmed: {exc}")
        if self.writer is not None and self.reason in FAULTS:
            self.writer.put(JointLogRow(time.perf_counter() - self.t0, time.time(), None, None, safe[0], safe[1],
                                        None, None, None, None, self.overruns, f"{self.reason}: {self.detail}"))
        if self.vented:
            self._observe(safe)
        try:
            rig.close()
        except RigError:
            pass
        if self.writer is not None:
            self.writer.close(dict(stop_reason=self.reason, detail=self.detail, vented=self.vented,
                                   safe_state=rig.safe_state, overruns=self.overruns, cycles=self.rec.n))

    def _observe(self, safe: tuple[float, float]) -> None:
        """Read and log the joint in its safe state for ``observe_s`` s (until a read fails)."""
        o = self.opts
        end = time.perf_counter() + o.observe_s
        k = 1
        start = time.perf_counter()
        while time.perf_counter() < end:
            try:
                r = self.rig.read()
                self.rig.feed()
            except RigError:
                return
            t = time.perf_counter() - self.t0
            for name, v in zip(OBSERVED.names, (t, r.angle_rad, _nan(r.p1_bar), _nan(r.p2_bar))):
                self.after[name].append(v)
            if self.writer is not None:
                self.writer.put(JointLogRow(t, time.time(), None, r.angle_rad, safe[0], safe[1], r.p1_bar, r.p2_bar,
                                            None, None, self.overruns, ""))
            _sleep = start + k * o.period - time.perf_counter()
            if _sleep > 0:
                time.sleep(_sleep)
            k += 1


def _check_joint_run(rig: JointRig, controller, ref, opts: RunOptions, cc) -> None:
    """Refuse, before anything is opened, what cannot run on this joint rig."""
    if not isinstance(cc, CoContraction):
        raise ParameterError("`cocontraction` must be a CoContraction (P0, span, p_max in Pa) for a joint rig; "
                             f"got {type(cc).__name__}")
    if abs(cc.p_max / BAR - rig.p_max_bar) > 1e-6 * rig.p_max_bar:
        raise ParameterError(f"`cocontraction.p_max` ({cc.p_max / BAR:g} bar) must be the rig's full scale "
                             f"({rig.p_max_bar:g} bar)")
    if isinstance(controller, PressureController):
        raise ParameterError("`controller` must command u (an activation), not bar, on a joint rig: a "
                             "PressureController drives one muscle; use e.g. IntegralController")
    _check_controller(controller)
    lo, hi = rig.angle_range_rad
    t = np.linspace(0.0, opts.duration, int(min(math.ceil(opts.duration / opts.period), 1_000_000)) + 1)
    check_range(ref, np.asarray(ref.value(t), dtype=float), x_max=hi, x_min=lo, unit="rad")


def run_joint(rig: JointRig, controller, ref, opts: RunOptions, cocontraction) -> JointRunResult:
    """Run ``controller`` on the joint rig ``rig`` (called by :func:`mckibben.rig.loop.run`; see it)."""
    _check_joint_run(rig, controller, ref, opts, cocontraction)
    _check_period(rig.watchdog_s, opts.period)
    _check_log_dir(opts.log_dir)
    return _JointLoop(rig, controller, ref, opts, cocontraction).execute()
