"""Modbus RTU over a serial line: the simulated rig server on one end of a pty pair, the client on the other."""

import json

import pytest

import mckibben as mk
from mckibben.control.cocontraction import CoContraction
from mckibben.models.mckibben import BAR
from mckibben.rig import ModbusJointRig, ModbusRig, RigError, check_joint_rig, check_rig, run

from .conftest import JointServer, SimServer


def test_muscle_rig_over_rtu_passes_check_rig(pty_pair):
    srv = SimServer(rtu_port=pty_pair.a, fault_injection=False)
    try:
        srv.with_port(pty_pair.b)
        rig = ModbusRig(srv.map)
        assert repr(rig) == f"ModbusRig(modbus-rtu:{pty_pair.b}@115200)"
        check_rig(rig)
        st = srv.status()
        assert st["output_bar"] == 0.0 and not st["lease_held"]  # vented and released on close
    finally:
        srv.stop()


def test_joint_over_rtu_checks_runs_and_vents(pty_pair, tmp_path, capsys):
    """check_joint_rig, then `mckibben run --plant joint --transport rtu`: the served laas-elbow follows its
    step from the vented rest near 0 to 1.2 rad (above its 0.86 rad rest at P0: muscle 1 lifts) and both
    outputs end vented. A cycle costs four RTU transactions (~10 ms here): the loop runs at 20 Hz."""
    from mckibben.cli import main

    srv = JointServer(rtu_port=pty_pair.a, fault_injection=False)
    try:
        srv.with_port(pty_pair.b)
        check_joint_rig(ModbusJointRig(srv.map))
        code = main(["run", "--plant", "joint", "--transport", "rtu", "--port", pty_pair.b, "--baud", "115200",
                     "--period", "0.05", "--reference", "step:0:1.2:0.2", "--ki", "2", "--duration", "4",
                     "--observe", "0", "--log", str(tmp_path), "--json", "--quiet"])
        out = json.loads(capsys.readouterr().out)
        assert code == 0 and out["stop_reason"] == "duration" and out["vented"], out
        assert out["final_x_rad"] == pytest.approx(1.2, abs=0.05) and out["final_p1_bar"] > out["final_p2_bar"]
        assert out["timing"]["rate_hz"] == pytest.approx(20.0, rel=0.05)
        assert srv.outputs() == (0.0, 0.0)
    finally:
        srv.stop()


def test_rtu_without_a_server_is_a_lost_rig(pty_pair):
    """Nobody answers on the line: opening fails with a RigError (no hang), and run() never starts."""
    import dataclasses

    from mckibben.rig import load_register_map

    m = dataclasses.replace(load_register_map(None, preset="joint"), transport="rtu", serial_port=pty_pair.b)
    cc = CoContraction(p0=2.0 * BAR, p_max=5.0 * BAR)
    ctl = mk.IntegralController(k_i=cc.controller_gain(2.0 * BAR), lag=0.0, period=0.05)
    with pytest.raises(RigError, match=r"ModbusJointRig\(modbus-rtu:.*command lease claim failed"):
        run(ModbusJointRig(m), ctl, mk.Step(0.3), period=0.05, duration=1.0, cocontraction=cc)
