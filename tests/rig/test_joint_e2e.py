"""A served joint (`mckibben rig serve-sim --plant joint`) on loopback: check, faults, safe states, CLI."""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.cocontraction import CoContraction
from mckibben.models.joint_presets import load_joint_preset
from mckibben.models.mckibben import BAR
from mckibben.rig import RigError, check_joint_rig, joint_plant, read_log, run
from mckibben.rig.server import FAULT_CODES

from .conftest import JointServer, stiction_band

STEP_RAD = 1.2
"""The runs' step: from the vented rest near 0 to 1.2 rad, above the laas-elbow's 0.86 rad rest at P0."""


def _integral(p0_bar):
    cc = CoContraction(p0=p0_bar * BAR, p_max=5.0 * BAR)
    return mk.IntegralController(k_i=cc.controller_gain(3.0 * BAR), lag=0.0, period=0.01), cc


def _run_with_fault(server, fault, *, at_s, duration, log_dir, observe_s, param=0):
    """Run a step to STEP_RAD on ``server``; inject ``fault`` ``at_s`` s after the loop's clock starts."""
    ctl, cc = _integral(server.p0)
    timer, errors = [], []

    def inject():
        try:
            server.inject(FAULT_CODES[fault], param)
        except Exception as exc:  # reported by the caller, not lost in a thread
            errors.append(exc)

    def progress(d):
        if not timer:
            timer.append(threading.Timer(at_s, inject))
            timer[0].start()

    try:
        res = run(server.rig(), ctl, mk.Step(STEP_RAD, 0.2), period=0.01, duration=duration, cocontraction=cc,
                  log_dir=log_dir, progress=progress, observe_s=observe_s)
    finally:
        for tm in timer:
            tm.cancel()
            tm.join()
    assert not errors, errors
    return res


def test_served_joint_passes_check_joint_rig(joint_server):
    check_joint_rig(joint_server.rig())
    st = joint_server.status()
    assert st["safe_state_bar"] == [0.0, 0.0] and not st["lease_held"]
    assert (st["output1_bar"], st["output2_bar"]) == (0.0, 0.0)  # closed in its safe state: vented


def test_fault_vents_both_muscles_and_the_joint_falls(joint_server, tmp_path):
    """A NaN pressure at 3 s stops the run at 1.2 rad; both outputs vent; the logged angle falls under the
    laas-elbow's gravity torque (G sin(theta - theta_g), its only torque once vented: the muscles pull nothing
    below their threshold) onto its lower stop near 0 rad, and rests there (theta_g lies just above it)."""
    plant = joint_server.plant
    lo = plant.joint.theta_range[0]
    res = _run_with_fault(joint_server, "nan", at_s=3.0, duration=15.0, log_dir=tmp_path, observe_s=2.5)
    assert res.stop_reason == "nonfinite_reading" and res.vented and res.safe_state == "vent"
    theta_fault = res.x[-1]
    assert theta_fault == pytest.approx(STEP_RAD, abs=0.05)
    log = read_log(res.log_path)
    t_fault = log.faults[0][0]
    after = log.columns["t_s"] > t_fault
    assert np.all(log.columns["p1_cmd_bar"][after] == 0.0) and np.all(log.columns["p2_cmd_bar"][after] == 0.0)
    x_after = log.columns["x_rad"][after]
    assert x_after.size > 100 and np.all(np.isfinite(x_after))
    quantum = 2 * math.pi / joint_server.map.counts_per_rev
    assert np.all(x_after >= lo - quantum)  # the stop holds it
    assert x_after[-1] == pytest.approx(plant.joint.equilibrium(0.0, 0.0), abs=0.005)  # the vented rest
    assert abs(x_after[-1] - lo) < 0.005 and abs(x_after[-1]) < 0.05  # on the stop, near 0 rad
    joint_server.inject(FAULT_CODES["none"])
    st = joint_server.status()
    assert (st["output1_bar"], st["output2_bar"]) == (0.0, 0.0)
    assert st["p1_bar"] < 0.05 and st["p2_bar"] < 0.05


def test_hold_p0_safe_state_holds_both_muscles_after_a_second_writer(tmp_path):
    """Another writer (override) stops the run with command_mismatch; both muscles then hold P0 (2.5 bar, not
    the preset's), also after the run (the device's own safe state), and the joint goes to the equilibrium
    of equal pressures, joint.equilibrium(P0, P0), within the sleeves' stiction band."""
    srv = JointServer(safe_state="hold-p0", p0=2.5)
    try:
        raw = srv.map.raw_for_pressure(4.0)
        res = _run_with_fault(srv, "override", at_s=2.5, duration=15.0, log_dir=tmp_path, observe_s=2.5, param=raw)
        assert res.stop_reason == "command_mismatch" and res.vented and res.safe_state == "hold-p0"
        assert res.after["p1_meas"][-1] == pytest.approx(2.5, abs=0.1)
        assert res.after["p2_meas"][-1] == pytest.approx(2.5, abs=0.1)
        plant = joint_plant(p0_bar=2.5)
        theta_eq = plant.joint.equilibrium(2.5 * BAR, 2.5 * BAR)
        assert abs(theta_eq - STEP_RAD) > 0.2  # the safe state moves it, not holds it where it was
        assert res.after["x"][-1] == pytest.approx(theta_eq, abs=stiction_band(plant, 2.5 * BAR, 2.5 * BAR) + 0.01)
        time.sleep(0.5)  # lease released, watchdog long expired: the device holds its safe state
        assert srv.outputs() == pytest.approx((2.5, 2.5), abs=1e-3)
    finally:
        srv.stop()


def test_a_safe_state_the_device_does_not_have_is_refused(joint_server):
    with pytest.raises(RigError, match="the device's safe state holds .* 'hold-p0'"):
        joint_server.rig(safe_state="hold-p0", p0_bar=2.1).open()
    assert not joint_server.status()["lease_held"]


def test_no_client_can_change_the_watchdog_or_the_safe_state(joint_server):
    m = joint_server.map
    with joint_server.rig() as rig:  # even the lease owner
        for addr in (m.wd_timeout_address, m.safe_address, m.safe_address + 1):
            with pytest.raises(RigError, match=r"not writable .*Modbus exception 2"):
                rig._call("write", rig._client.write_register, addr, 0)
    st = joint_server.status()
    assert st["watchdog_timeout_ms"] == m.wd_timeout_ms and st["refused_read_only"] == 3


def test_killed_joint_controller_leaves_the_device_safe_state():
    """SIGKILL of `mckibben run --plant joint`: the device drops to its safe state (here hold P0) by itself."""
    srv = JointServer(safe_state="hold-p0", p0=2.5, fault_injection=False)
    proc = None
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "mckibben.cli", "run", "--plant", "joint", "--rig", srv.url, "--p0", "2.5",
             "--safe-state", "hold-p0", "--reference", f"step:0:{STEP_RAD}:0.5", "--duration", "30", "--quiet"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while srv.outputs()[0] - srv.outputs()[1] < 0.5:  # lifting above the rest: P1 well above P2
            assert time.monotonic() - t0 < 30.0 and proc.poll() is None, "the controller never lifted the joint"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5)
        t0 = time.monotonic()
        while srv.outputs() != pytest.approx((2.5, 2.5), abs=1e-3):
            assert time.monotonic() - t0 < srv.map.wd_timeout_ms / 1000.0 + 0.5, srv.outputs()
            time.sleep(0.02)
        assert not srv.status()["lease_held"]
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        srv.stop()


def test_cli_run_plant_joint_settles(joint_server, tmp_path, capsys):
    """A step to 0.5 rad, below the 0.86 rad rest of equal pressures: muscle 2 pulls harder (P2 > P1), the
    pair split around the preset's P0 (2.1 bar: --p0 left out)."""
    from mckibben.cli import main

    code = main(["run", "--plant", "joint", "--rig", joint_server.url, "--reference", "step:0:0.5:0.5",
                 "--ki", "3", "--duration", "5", "--observe", "0.2", "--log", str(tmp_path), "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["stop_reason"] == "duration" and out["plant"] == "joint" and out["vented"]
    assert out["final_x_rad"] == pytest.approx(0.5, abs=0.03) and "final_x_m" not in out
    p0 = load_joint_preset("laas-elbow").p0 / BAR  # --p0 left out: the preset's, 2.1 bar
    assert out["p0_bar"] == pytest.approx(p0) and p0 == joint_server.p0
    assert out["final_p1_bar"] + out["final_p2_bar"] == pytest.approx(2.0 * p0, abs=1e-6)
    assert out["final_p2_bar"] > out["final_p1_bar"]
    log = read_log(tmp_path)
    assert log.meta["plant"] == "joint" and log.meta["safe_state"] == "vent" and log.complete


@pytest.mark.parametrize("argv, match", [
    (["--plant", "joint", "--preset", "rayon"], "is a muscle preset"),
    (["--plant", "joint", "--preset", "rayon-joint"], "`--preset rayon-joint` must be the joint `--rig sim:laas-elbow`"),
    (["--safe-state", "vent"], "`--safe-state` needs --plant joint"),
    (["--plant", "joint", "--transport", "rtu"], "`--port` must name the serial device"),
    (["--plant", "joint", "--baud", "9600"], "`--baud` needs --transport rtu"),
])
def test_cli_run_refuses_flags_that_do_not_apply(argv, match, capsys):
    from mckibben.cli import main

    assert main(["run", "--rig", "sim:laas-elbow", *argv]) == 2
    assert match in capsys.readouterr().err


def test_cli_rig_status_reads_a_served_joint(joint_server, capsys):
    from mckibben.cli import main

    assert main(["rig", "status", joint_server.url, "--plant", "joint", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    lo, hi = joint_server.plant.joint.theta_range  # untouched since the start: at the vented rest, on its stop
    assert lo - 1e-3 <= out["angle_rad"] <= hi
    assert out["angle_rad"] == pytest.approx(joint_server.plant.joint.equilibrium(0.0, 0.0), abs=1e-3)
    assert out["p1_bar"] == pytest.approx(0.0, abs=1e-9) and len(out["safe_state_bar"]) == 2  # vented (a twin's
    # gauge pressure may sit a rounding error below 0: -4e-18 bar seen)


def test_cli_run_refuses_a_sim_rig_that_is_no_joint(capsys):
    from mckibben.cli import main

    assert main(["run", "--plant", "joint", "--rig", "sim:rayon"]) == 2
    assert "`--rig sim:rayon` must name a joint preset (laas-elbow, rayon-joint)" in capsys.readouterr().err


def test_rayon_joint_is_served_too():
    """`serve-sim --plant joint --preset rayon-joint` serves that preset: it hangs vented at its own rest
    (0 rad, theta_g = 0, between its stops at -1.5 and 1.5 rad), and its P0 (2.5 bar) is the hold-p0 one."""
    srv = JointServer(preset="rayon-joint", safe_state="hold-p0")
    try:
        st = srv.status()
        assert srv.p0 == pytest.approx(load_joint_preset("rayon-joint").p0 / BAR)
        assert st["safe_state_bar"] == pytest.approx([srv.p0, srv.p0], abs=1e-3)
        assert st["angle_rad"] == pytest.approx(srv.plant.joint.equilibrium(0.0, 0.0), abs=1e-3)
        check_joint_rig(srv.rig())
    finally:
        srv.stop()


def test_cli_run_joint_follows_a_p0_schedule_in_process(tmp_path, capsys):
    """A stiffness command on the rig: P0 from 2.1 to 3 bar while the integral law holds the angle; both
    commands then sum to twice the last P0 (neither clips at this angle)."""
    from mckibben.cli import main

    code = main(["run", "--plant", "joint", "--rig", "sim:laas-elbow", "--reference", "step:0.86:0.9:0.2",
                 "--ki", "2", "--p0-schedule", "0=2.1,1=2.1,2=3", "--duration", "5", "--observe", "0.1",
                 "--log", str(tmp_path), "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["stop_reason"] == "duration"
    assert out["p0_schedule_bar"][-1] == [2.0, 3.0]
    assert out["final_p1_bar"] + out["final_p2_bar"] == pytest.approx(6.0, abs=1e-6)
    assert max(out["final_p1_bar"], out["final_p2_bar"]) < 5.0
    assert out["final_x_rad"] == pytest.approx(0.9, abs=0.04)  # the run starts from the vented rest


def test_cli_p0_schedule_needs_the_joint(capsys):
    from mckibben.cli import main

    assert main(["run", "--rig", "sim:rayon", "--p0-schedule", "0=2"]) == 2
    assert "`--p0-schedule` needs --plant joint" in capsys.readouterr().err
