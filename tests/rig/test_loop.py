"""The real-time loop: same controller as the simulator, faults that vent, logs that survive."""

import gc
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.pressure import PressureController
from mckibben.analysis import step_metrics
from mckibben.models.presets import load_preset
from mckibben.rig import FAULTS, Reading, Rig, RigError, SafetyLimits, SimulatedRig, StopFlag, read_log, run


def _metrics(res, lo, hi, t_step):
    return step_metrics(res, x_target=hi, x_start=lo, t_step=t_step)


def test_in_process_step_matches_the_offline_twin(tmp_path):
    pre = load_preset("rayon")
    ref = mk.StepSequence((0.0, 2.0), (0.02, 0.09))
    # What is compared is the run with the twin, not this shared machine's scheduling: a stall of a few cycles
    # (seen once in a full suite: 6 late cycles) is tolerated up to 20 (0.2 s, still inside the rig's 0.3 s
    # watchdog); the overrun stop itself is tested below ("slow", and a stall past the watchdog).
    gc.collect()
    res = run(SimulatedRig(pre.plant(5.0)), mk.PressureController.from_preset(pre), ref, period=0.01, duration=7.0,
              log_dir=tmp_path, limits=SafetyLimits(max_consecutive_overruns=20))
    off = mk.simulate(pre.plant(5.0), mk.PressureController.from_preset(pre), ref, t_end=7.0)
    m, mo = _metrics(res, 0.02, 0.09, 2.0), step_metrics(off, x_target=0.09, x_start=0.02, t_step=2.0)
    assert res.stop_reason == "duration" and res.vented
    assert abs(m.t95_s / mo.t95_s - 1) < 0.2
    assert abs(res.x[-1] - off.x[-1]) < 1e-3
    tm = res.timing()
    assert tm["rate_hz"] == pytest.approx(100.0, rel=0.01)
    log = read_log(res.log_path)
    assert log.complete and log.end["stop_reason"] == "duration"
    assert log.columns["t_s"].size == res.t.size


class _Faulty(Rig):
    """Wraps a simulated rig and misbehaves after ``after`` reads."""

    def __init__(self, inner, kind, after=50):
        super().__init__()
        self.inner, self.kind, self.after, self.n = inner, kind, after, 0
        self.p_max_bar, self.stroke_m = inner.p_max_bar, inner.stroke_m
        self.writes = []

    def _open(self):
        self.inner.open()

    def _close(self):
        self.inner.close()

    def _read(self):
        r = self.inner.read()
        self.n += 1
        if self.n < self.after:
            return r
        k = self.kind
        if k == "nan":
            return Reading(r.t, float("nan"), r.pressure_bar, r.sequence)
        if k == "jump":
            return Reading(r.t, r.position_m + 0.05, r.pressure_bar, r.sequence)
        if k == "stroke":
            return Reading(r.t, -0.2 if self.n > self.after + 1 else r.position_m, r.pressure_bar, r.sequence)
        if k == "stale":
            return Reading(r.t, r.position_m, r.pressure_bar, 7)
        if k == "lost":
            raise RigError("connection reset by peer")
        if k == "slow":
            time.sleep(0.05)
        return r

    def _write(self, p):
        self.writes.append(p)
        self.inner._write(p)


@pytest.mark.parametrize("kind, reason", [
    ("nan", "nonfinite_reading"),
    ("jump", "position_jump"),
    ("stale", "stale_reading"),
    ("lost", "lost_connection"),
    ("slow", "overruns"),
])
def test_every_fault_vents_and_is_logged(kind, reason, tmp_path):
    pre = load_preset("rayon")
    rig = _Faulty(SimulatedRig(pre.plant(5.0)), kind)
    t0 = time.monotonic()
    res = run(rig, mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=10.0, log_dir=tmp_path)
    assert time.monotonic() - t0 < 3.0  # stopped, not hung
    assert res.stop_reason == reason and res.faulted
    assert reason in FAULTS
    assert rig.writes[-1] == 0.0 and res.vented
    log = read_log(res.log_path)
    assert log.end["stop_reason"] == reason
    assert log.faults and log.faults[-1][1].startswith(reason)


def test_out_of_stroke_is_a_fault():
    pre = load_preset("rayon")
    lim = SafetyLimits(max_speed_m_per_s=1000.0)  # let the jump through, the stroke check must catch it
    res = run(_Faulty(SimulatedRig(pre.plant(5.0)), "stroke"), mk.PressureController.from_preset(pre), mk.Step(0.05),
              period=0.01, duration=5.0, limits=lim)
    assert res.stop_reason == "outside_stroke"


def test_pressure_is_clamped_and_rate_limited():
    pre = load_preset("rayon")
    rig = _Faulty(SimulatedRig(pre.plant(5.0)), "none", after=10**9)
    lim = SafetyLimits(p_max_bar=2.0, max_rate_bar_per_s=5.0)
    ctl = mk.PressureController.from_preset(pre, 500.0)  # aggressive, so the limits bind
    res = run(rig, ctl, mk.Step(0.12), period=0.01, duration=2.0, limits=lim)
    assert max(rig.writes) <= 2.0
    # The limit is per second of *measured* cycle time (a late cycle may move further).
    assert np.all(np.diff(res.p_cmd) <= 5.0 * res.cycle[1:] + 1e-9)
    assert np.max(np.diff(res.p_cmd)) > 0.9 * 5.0 * 0.01  # and it does bind


def test_stop_flag_stops_and_vents():
    pre = load_preset("rayon")
    flag = StopFlag()
    timer = threading.Timer(0.5, flag.set, args=("operator",))
    timer.start()
    rig = _Faulty(SimulatedRig(pre.plant(5.0)), "none", after=10**9)
    try:
        res = run(rig, mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=10.0, stop=flag)
    finally:
        timer.cancel()
        timer.join()
    assert res.stop_reason == "signal" and res.fault_detail == "operator"
    assert rig.writes[-1] == 0.0 and res.t[-1] < 1.0


def _wait_for_rows(folder, n, timeout=30.0):
    """Poll until the run's log holds n samples (the process is past its imports and running)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        logs = list(folder.glob("*.mlog"))
        if logs and logs[0].read_text().count("\n") > n + 2:
            return
        time.sleep(0.05)
    raise AssertionError(f"no log with {n} rows in {folder} after {timeout} s")


def test_sigterm_is_a_clean_stop(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "mckibben.cli", "run", "--rig", "sim:rayon", "--duration", "20",
                             "--log", str(tmp_path), "--quiet", "--json"], stdout=subprocess.PIPE, text=True)
    _wait_for_rows(tmp_path, 50)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=10)
    import json

    res = json.loads(out)
    assert res["stop_reason"] == "signal" and res["vented"]
    assert read_log(tmp_path).complete


def test_sigkill_leaves_a_readable_log(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "mckibben.cli", "run", "--rig", "sim:rayon", "--duration", "20",
                             "--log", str(tmp_path), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for_rows(tmp_path, 150)
    time.sleep(0.37)  # kill at an arbitrary point between two syncs
    t_kill = time.time()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(5)
    log = read_log(tmp_path)
    assert not log.complete  # no end line: it was killed
    last = float(log.columns["unix_s"][-1])
    assert t_kill - last < 0.1  # at most the last 100 ms are missing
    assert log.columns["t_s"].size > 100


def test_log_convert_and_plot(tmp_path):
    from mckibben.cli import main

    pre = load_preset("metal")
    res = run(SimulatedRig(pre.plant(1.0)), mk.PressureController.from_preset(pre), mk.Step(0.03), period=0.01, duration=1.5,
              log_dir=tmp_path)
    assert main(["log", "convert", str(res.log_path), "--out", str(tmp_path / "r.csv")]) == 0
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,unix_s,x_ref_m,x_m") and len(rows) == res.t.size + 1
    pq = pytest.importorskip("pyarrow.parquet")
    assert main(["log", "convert", str(res.log_path), "--out", str(tmp_path / "r.parquet")]) == 0
    table = pq.read_table(tmp_path / "r.parquet")
    assert table.num_rows == res.t.size and "x_m" in table.column_names
    assert main(["log", "plot", str(tmp_path), "--out", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


def test_torn_last_line_is_dropped(tmp_path):
    pre = load_preset("metal")
    res = run(SimulatedRig(pre.plant(1.0)), mk.PressureController.from_preset(pre), mk.Step(0.03), period=0.01, duration=0.5,
              log_dir=tmp_path)
    text = res.log_path.read_text()
    cut = text[: text.rfind("# end")]  # as if killed: no end line...
    res.log_path.write_text(cut + "0.5,1797000000.1,0.03,0.02")  # ...and a half-written row
    log = read_log(res.log_path)
    assert not log.complete and log.torn_lines == 1
    assert log.columns["t_s"].size == res.t.size
    with pytest.raises(mk.MckibbenError, match="not a mckibben log"):
        (tmp_path / "x.mlog").write_text("hello\n")
        read_log(tmp_path / "x.mlog")


class _SecondWriter(_Faulty):
    """After ``after`` reads another writer sets the converter to 4 bar behind the loop's back."""

    def _read(self):
        self.n += 1
        if self.n == self.after:
            self.inner.stepper.command(4.0 * mk.models.BAR)
        return self.inner.read()


def test_second_writer_stops_the_loop_with_nothing_lost(tmp_path):
    pre = load_preset("rayon")
    rig = _SecondWriter(SimulatedRig(pre.plant(5.0)), "none", after=60)
    res = run(rig, mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=5.0, log_dir=tmp_path)
    assert res.stop_reason == "command_mismatch" and "reads 4.000 bar" in res.fault_detail
    assert res.t.size == 60 - 2  # the two reads before the clock starts, then the cycles up to the one that saw it
    assert rig.writes[-1] == 0.0 and res.vented
    log = read_log(res.log_path)
    assert log.end["stop_reason"] == "command_mismatch"
    np.testing.assert_array_equal(log.columns["x_m"][:-1], res.x)  # every cycle, then the fault row
    assert log.faults[-1][1].startswith("command_mismatch")


def test_command_within_tolerance_is_not_a_mismatch():
    pre = load_preset("rayon")
    rig = _Faulty(SimulatedRig(pre.plant(5.0)), "none", after=10**9)
    res = run(rig, mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=1.0,
              limits=SafetyLimits(command_tolerance_bar=1e-9))
    assert res.stop_reason == "duration"  # the in-process rig reads back exactly what it was told


def test_simulated_rig_watchdog_vents_when_not_fed():
    clock = [0.0]
    rig = SimulatedRig(load_preset("rayon").plant(5.0), clock=lambda: clock[0])
    with rig:
        rig.write(3.0)
        rig.feed()
        clock[0] += 0.25
        assert rig.read().command_bar == pytest.approx(3.0)
        rig.feed()
        clock[0] += rig.watchdog_s + 0.01
        assert rig.read().command_bar == 0.0


def test_period_is_bounded_by_the_watchdog():
    pre = load_preset("rayon")
    with pytest.raises(mk.ParameterError, match=r"`period` must be <= 0.15 s, half the rig's 0.3 s watchdog"):
        run(SimulatedRig(pre.plant(1.0)), mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.2, duration=1e9)


def test_reference_is_checked_against_the_rig_stroke_as_simulate_does():
    pre = load_preset("rayon")
    ref = mk.control.parse_reference("sine:0.05:1:1")
    with pytest.raises(mk.ParameterError) as sim_err:
        mk.simulate(pre.plant(1.0), mk.PressureController.from_preset(pre), ref, t_end=1.0)
    with pytest.raises(mk.ParameterError) as rig_err:
        run(SimulatedRig(pre.plant(1.0)), mk.PressureController.from_preset(pre), ref, period=0.01, duration=1.0)
    assert str(rig_err.value).split(";")[0] == str(sim_err.value).split(";")[0]


def test_long_duration_allocates_only_what_it_records():
    pre = load_preset("rayon")
    flag = StopFlag()
    res = run(SimulatedRig(pre.plant(1.0)), mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=1e8, stop=flag,
              progress=lambda d: flag.set("enough") if d["t"] > 0.3 else None, install_signal_handlers=False)
    assert res.stop_reason == "signal" and 20 < res.t.size < 100


class _Stall(_Faulty):
    """A rig with a 0.3 s watchdog whose host stalls once for 0.4 s (longer than the watchdog)."""

    watchdog_s = 0.3

    def _write(self, p):
        self.n += 1
        if self.n == self.after:
            time.sleep(0.4)
        super()._write(p)

    def _read(self):
        return self.inner.read()


def test_a_stall_past_the_watchdog_stops_the_run():
    pre = load_preset("rayon")
    rig = _Stall(SimulatedRig(pre.plant(5.0)), "none", after=30)
    res = run(rig, mk.PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=5.0)
    assert res.stop_reason == "overruns" and "longer than the rig's 0.3 s watchdog" in res.fault_detail
    assert res.t[-1] < 1.0 and rig.writes[-1] == 0.0


def test_the_record_keeps_every_sample_across_its_blocks():
    from mckibben.rig.loop import _Record

    rec = _Record(10)
    n = 2 * _Record.BLOCK + 5
    for i in range(n):
        rec.add((i, 0.1, 0.2, 0.3, np.nan, 0.0, 0.01))
    cols = rec.columns()
    assert set(cols) == set(_Record.KEYS) and len(rec.blocks) == 3
    assert np.array_equal(cols["t"], np.arange(n)) and np.all(cols["x"] == 0.2) and np.all(np.isnan(cols["p_meas"]))


class _Constant:
    """A controller by protocol only (no base class): a constant command ``u`` in ``output_range``."""

    def __init__(self, u, output_range=None):
        self.u, self.calls = u, 0
        if output_range is not None:
            self.output_range = output_range

    def init(self, x0):
        return (x0,)

    def step(self, state, x_ref, x, dt):
        self.calls += 1
        return self.u, state


@pytest.mark.parametrize("u, output_range, fraction", [
    (0.3, None, 0.3),  # no output_range: an activation in [0, 1]
    (0.0, (-1.0, 1.0), 0.5),  # the range is mapped linearly onto [0, p_max]
    (2.0, (0.0, 4.0), 0.5),
])
def test_any_object_with_init_and_step_is_a_controller(u, output_range, fraction):
    pre = load_preset("rayon")
    rig = _Faulty(SimulatedRig(pre.plant(5.0)), "none", after=10**9)
    ctl = _Constant(u, output_range)
    res = run(rig, ctl, mk.Step(0.05), period=0.01, duration=0.3, install_signal_handlers=False,
              limits=SafetyLimits(p_max_bar=4.0, max_rate_bar_per_s=1e4))
    assert res.stop_reason == "duration" and ctl.calls == res.t.size + 1  # every cycle, plus the warm-up
    np.testing.assert_allclose(res.p_cmd, fraction * 4.0, rtol=0, atol=1e-12)  # scaled to the ceiling


def test_a_control_base_controller_is_scaled_to_the_ceiling_and_a_pressure_controller_is_not():
    from mckibben.control import IntegralController
    from mckibben.control.base import Controller

    pre = load_preset("rayon")
    ctl = PressureController.from_preset(pre)
    ic = ctl.normalised()
    assert isinstance(ic, Controller) and ic.output_range == (0.0, 1.0)
    lim = SafetyLimits(p_max_bar=2.0, max_rate_bar_per_s=1e4)
    cases = {"bar": ctl, "activation": IntegralController(k_i=50.0, lag=0.0, period=0.01)}
    for name, c in cases.items():
        rig = _Faulty(SimulatedRig(pre.plant(5.0)), "none", after=10**9)
        res = run(rig, c, mk.Step(0.1), period=0.01, duration=0.3, limits=lim, install_signal_handlers=False)
        # Replay the controller on the recorded samples: the loop commands its u, clamped to 2 bar.
        st, expect = c.init(res.x[0]), []  # (the integral's initial state does not depend on x0)
        for x_ref, x, dt in zip(res.x_ref, res.x, res.cycle):
            u, st = c.step(st, x_ref, x, dt)
            expect.append(min(u * (1.0 if name == "bar" else 2.0), 2.0))
        np.testing.assert_allclose(res.p_cmd, expect, rtol=1e-12, atol=1e-15, err_msg=name)
        assert 0.0 < res.p_cmd[-1]


@pytest.mark.parametrize("bad", [object(), "integral", 10.0, _Constant])
def test_a_wrong_controller_is_refused_by_name(bad):
    pre = load_preset("rayon")
    with pytest.raises(mk.ParameterError, match=r"`controller` must follow the controller protocol .*got "):
        run(SimulatedRig(pre.plant(1.0)), bad, mk.Step(0.05), period=0.01, duration=1.0)


@pytest.mark.parametrize("output_range", [(1.0, 1.0), (1.0, 0.0), (0.0, float("inf")), (0.0, 1.0, 2.0), 3.0])
def test_an_output_range_that_is_no_range_is_refused(output_range):
    pre = load_preset("rayon")
    with pytest.raises(mk.ParameterError, match="`controller.output_range` must"):
        run(SimulatedRig(pre.plant(1.0)), _Constant(0.5, output_range), mk.Step(0.05), period=0.01, duration=1.0)


@pytest.mark.parametrize("kw, name", [
    ({"spin_s": -0.001}, "spin_s"),
    ({"progress_every": float("nan")}, "progress_every"),
    ({"limits": {"p_max_bar": 2.0}}, "limits"),
    ({"period": 0.0}, "period"),
    ({"duration": -1.0}, "duration"),
])
def test_run_options_are_validated_by_name(kw, name):
    from mckibben.rig.loop import RunOptions

    args = dict(period=0.01, duration=1.0) | kw
    with pytest.raises(mk.ParameterError, match=f"`{name}`"):
        RunOptions(**args)
    pre = load_preset("rayon")
    with pytest.raises(mk.ParameterError, match=f"`{name}`"):
        run(SimulatedRig(pre.plant(1.0)), PressureController.from_preset(pre), mk.Step(0.05), **args)


class _Broken(_Constant):
    def step(self, state, x_ref, x, dt):
        raise ZeroDivisionError("broken law")


def test_signal_handlers_are_restored_after_a_run_and_after_a_failing_controller():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    pre = load_preset("rayon")
    run(SimulatedRig(pre.plant(5.0)), PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=0.1)
    assert {s: signal.getsignal(s) for s in before} == before
    rig = SimulatedRig(pre.plant(5.0))
    with pytest.raises(ZeroDivisionError):
        run(rig, _Broken(0.0), mk.Step(0.05), period=0.01, duration=0.1)
    assert {s: signal.getsignal(s) for s in before} == before
    assert not rig.is_open  # the warm-up failed before the rig was opened


def test_log_rows_are_the_recorded_cycles(tmp_path):
    from mckibben.rig.log import COLUMNS, LogRow

    pre = load_preset("rayon")
    res = run(SimulatedRig(pre.plant(5.0)), PressureController.from_preset(pre), mk.Step(0.05), period=0.01, duration=0.3,
              log_dir=tmp_path, install_signal_handlers=False)
    log = read_log(res.log_path)
    assert tuple(log.columns) == COLUMNS == LogRow._fields
    pairs = {"t_s": res.t, "x_ref_m": res.x_ref, "x_m": res.x, "p_cmd_bar": res.p_cmd, "p_meas_bar": res.p_meas,
             "lateness_s": res.lateness, "cycle_s": res.cycle}
    for column, recorded in pairs.items():
        np.testing.assert_array_equal(log.columns[column], recorded, err_msg=column)
    assert np.all(np.diff(log.columns["unix_s"]) >= 0) and set(log.columns["fault"]) == {""}


def test_cli_runs_a_registry_controller_on_the_simulated_rig(capsys):
    """`mckibben run --controller pid`: the loop takes any protocol controller, its u mapped onto the ceiling."""
    import json

    from mckibben.cli import main

    rc = main(["run", "--rig", "sim:rayon", "--controller", "pid", "--gains", "k_p=2,k_i=4,k_d=0.2",
               "--reference", "step:0.02:0.05:1", "--duration", "3", "--quiet", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["final_x_m"] == pytest.approx(0.05, abs=2.5e-3)  # inside the 5 % band of the 3 cm step
