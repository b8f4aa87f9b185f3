"""The joint on the rig layer, in process: its map, its stepper, its rig, its loop and safe states."""

import dataclasses
import math

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.cocontraction import CoContraction
from mckibben.errors import ParameterError
from mckibben.models.mckibben import BAR
from mckibben.rig import (JointReading, JointRegisterMap, JointRig, JointStepper, ModbusJointRig, ModbusRig,
                          SimulatedJointRig, check_joint_rig, joint_plant, load_register_map, read_log, run)
from mckibben.models.joint_presets import JOINT_PRESET_NAMES, load_joint_preset
from mckibben.rig.log import JOINT_COLUMNS
from mckibben.rig.simulated import JOINT_PRESETS

from .conftest import stiction_band


@pytest.fixture(scope="module")
def plant():
    """The shipped laas-elbow at its own P0 (2.1 bar), with the twin's pneumatics."""
    return joint_plant("laas-elbow")


@pytest.mark.parametrize("name", JOINT_PRESET_NAMES)
def test_joint_plant_is_the_shipped_preset(name):
    """What the rig serves under a preset's name is that preset: its joint, P0, friction and twin chain."""
    preset = load_joint_preset(name)
    p = joint_plant(name)
    assert name in JOINT_PRESETS and p.name == preset.name and p.twin
    assert p.joint == preset.joint and p.friction == preset.friction_law and p.pneumatics == preset.pneumatics
    assert float(p.p0_at(0.0)) == preset.p0
    loaded = joint_plant(name, p0_bar=1.5, load_kg=0.5)
    assert loaded.p0_at(0.0) == pytest.approx(1.5 * BAR) and loaded.joint.load_mass == 0.5
    assert loaded.joint.gravity_torque > p.joint.gravity_torque  # the load adds M g l_M
    m = load_register_map(None, preset="joint")  # the shipped map covers the preset's range of motion
    lo, hi = p.joint.theta_range
    assert m.angle_range_rad[0] <= lo < hi <= m.angle_range_rad[1]


def test_joint_plant_refuses_an_unknown_preset():
    with pytest.raises(ParameterError, match="`preset` must be one of laas-elbow, rayon-joint .* got 'elbow'"):
        joint_plant("elbow")


def test_laas_elbow_angles_are_the_logs():
    """The served elbow is in its logs' frame: at rest near 0.86 rad at P1 = P2 = 2.1 bar; vented it
    hangs at theta_g, just above its lower stop near 0 (not at a symmetric 0 of a joint built in code)."""
    p = joint_plant("laas-elbow")
    assert p.p0_at(0.0) == pytest.approx(2.1 * BAR)
    assert p.rest_position == pytest.approx(0.856, abs=0.01)
    lo = p.joint.theta_range[0]
    assert abs(lo) < 0.05 and p.joint.equilibrium(0.0, 0.0) == pytest.approx(max(p.joint.gravity_zero, lo))


def test_joint_map_has_two_outputs_and_an_angle():
    m = load_register_map(None, preset="joint")
    assert isinstance(m, JointRegisterMap) and m.outputs == 2 and load_register_map(None).outputs == 1
    used = {m.ao_address, m.ao2_address, m.encoder_address, m.pressure_address, m.pressure2_address, m.safe_address}
    assert len(used) == 6
    # One revolution of the joint is counts_per_rev counts.
    assert m.counts_per_rad * 2 * math.pi == pytest.approx(m.counts_per_rev)
    assert m.angle_range_rad[0] < 0.0 < m.angle_range_rad[1] <= m.angle_range_rad[0] + 2 * math.pi


@pytest.mark.parametrize("text, match", [
    ("[analog_output_2]\naddress = 6\n[encoder]\nangle_range_rad = [1.0, 0.5]\n", "`angle_range_rad` must be a pair"),
    ("[analog_output_2]\naddress = 6\n[encoder]\nangle_range_rad = [-1.0, 5.3]\n", "at most one revolution"),
    ("[encoder]\nangle_range_rad = [0.0, 1.0]\n", r"joint map, which needs \[analog_output_2\]"),
    ("[safe_state]\naddress = 9\n", r"joint map, which needs \[analog_output_2\]"),
    ("[analog_output_2]\naddress = -1\n", "`ao2_address` must be a whole number"),
    ("[modbus]\ntransport = \"udp\"\n", "`transport` must be one of tcp, rtu"),
    ("[modbus]\ntransport = \"rtu\"\n", "`serial_port` must name a serial device"),
    ("[modbus]\nbaudrate = 12\n", r"`baudrate` must be a whole number in \[300"),
])
def test_bad_joint_and_transport_maps_are_refused(tmp_path, text, match):
    p = tmp_path / "rig.toml"
    p.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_register_map(p)


def test_backends_refuse_the_other_kind_of_map():
    with pytest.raises(ParameterError, match="joint map .* ModbusJointRig"):
        ModbusRig(load_register_map(None, preset="joint"))
    with pytest.raises(ParameterError, match="must be a joint map"):
        ModbusJointRig(load_register_map(None))


@pytest.mark.parametrize("name", JOINT_PRESET_NAMES)
def test_stepper_settles_at_the_static_equilibrium(name):
    """It starts vented at the vented rest; held at (3, 1) bar, it comes to rest where the static torque
    balance puts it, within the sleeves' stiction band."""
    p = joint_plant(name)
    st = JointStepper(p)
    start = st.angle
    assert start == pytest.approx(p.joint.equilibrium(0.0, 0.0)) and st.pressures == (0.0, 0.0)
    st.command(3.0 * BAR, 1.0 * BAR)
    st.advance(8.0)
    theta_eq = p.joint.equilibrium(3.0 * BAR, 1.0 * BAR)
    band = stiction_band(p, 3.0 * BAR, 1.0 * BAR)
    assert 0.0 < band < 0.2 * abs(theta_eq - start)  # the band is narrow beside the way travelled
    assert st.angle == pytest.approx(theta_eq, abs=band + 2e-3)
    assert st.pressures == pytest.approx((3.0 * BAR, 1.0 * BAR), rel=1e-3)
    assert st.t == pytest.approx(8.0)


def test_stepper_takes_an_external_torque(plant):
    """A torque that balances gravity at 0.4 rad holds the vented joint there (statics: tau = G sin(theta -
    theta_g); vented, the muscles pull nothing and the sleeves' stiction, scaled by pressure, is 0)."""
    j = plant.joint
    st = JointStepper(plant)
    st.set_external_torque(j.gravity_torque * math.sin(0.4 - j.gravity_zero))
    st.advance(12.0)
    assert st.angle == pytest.approx(0.4, abs=0.02)


@pytest.mark.parametrize("safe", ["vent", "hold-p0"])
def test_simulated_joint_rig_passes_check_joint_rig(plant, safe):
    check_joint_rig(SimulatedJointRig(plant, safe_state=safe))


def test_safe_state_is_validated(plant):
    with pytest.raises(ParameterError, match="`safe_state` must be one of 'vent', 'hold-p0'"):
        SimulatedJointRig(plant, safe_state="hold")
    with pytest.raises(ParameterError, match="`p0_bar` must be > 0 bar for safe_state 'hold-p0'"):
        SimulatedJointRig(plant, safe_state="hold-p0", p0_bar=0.0)
    with pytest.raises(ParameterError, match=r"`p0_bar` must lie in \[0, 5\] bar"):
        SimulatedJointRig(plant, safe_state="hold-p0", p0_bar=6.0)


def test_watchdog_trip_goes_to_the_safe_state(plant):
    clock = [0.0]
    rig = SimulatedJointRig(plant, clock=lambda: clock[0], safe_state="hold-p0", p0_bar=1.5)
    with rig:
        rig.write(3.0, 1.0)
        rig.feed()
        clock[0] += 0.2
        assert rig.read().command_bar == (3.0, 1.0)
        clock[0] += rig.watchdog_s + 0.2  # fed 0.2 s ago, not since: tripped
        assert rig.read().command_bar == (1.5, 1.5)


class _NanOnce(JointRig):
    """A simulated joint whose ``after``-th reading has a NaN pressure (a sensor glitch)."""

    def __init__(self, inner, after):
        super().__init__()
        self.inner, self.after, self.n = inner, after, 0
        self.p_max_bar, self.angle_range_rad = inner.p_max_bar, inner.angle_range_rad
        self.safe_state, self.p0_bar, self.watchdog_s = inner.safe_state, inner.p0_bar, inner.watchdog_s

    def _open(self):
        self.inner.open()

    def _close(self):
        self.inner.close()

    def feed(self):
        self.inner.feed()

    def _read(self):
        r = self.inner.read()
        self.n += 1
        return dataclasses.replace(r, p1_bar=math.nan) if self.n == self.after else r

    def _write(self, p1, p2):
        self.inner._write(p1, p2)

    def commanded_bar(self):
        return self.inner.read().command_bar


def _integral(cc):
    return mk.IntegralController(k_i=cc.controller_gain(3.0 * BAR), lag=0.0, period=0.01)


def test_in_process_step_then_fault_holds_p0(plant, tmp_path):
    """From the vented rest near 0 rad, a step to 1.2 rad (above the 0.86 rad rest of equal pressures)
    settles; a NaN pressure stops the run; both muscles then hold P0 = 2.1 bar and the joint goes back
    down to the equilibrium of equal pressures (theta_eq(P0, P0), within the stiction band)."""
    p0 = float(plant.p0_at(0.0))
    cc = CoContraction(p0=p0, p_max=plant.p_max)
    rig = _NanOnce(SimulatedJointRig(plant, safe_state="hold-p0"), after=400)
    res = run(rig, _integral(cc), mk.Step(1.2, 0.2), period=0.01, duration=10.0, cocontraction=cc,
              log_dir=tmp_path, observe_s=2.5)
    assert res.stop_reason == "nonfinite_reading" and res.vented and res.safe_state == "hold-p0"
    assert res.x[0] < 0.05 and res.x[-1] == pytest.approx(1.2, abs=0.03)
    # The split: dP around P0, P1 + P2 = 2 P0 while neither clips.
    assert np.allclose(res.p1_cmd[-50:] + res.p2_cmd[-50:], 2.0 * p0 / BAR, atol=1e-9)
    assert np.all(res.p1_cmd[-50:] > res.p2_cmd[-50:])  # muscle 1 lifts the link above its rest
    after = res.after
    for key in ("p1_meas", "p2_meas"):
        assert after[key][-1] == pytest.approx(p0 / BAR, abs=0.05)
    theta_eq = plant.joint.equilibrium(p0, p0)
    assert after["x"][-1] == pytest.approx(theta_eq, abs=stiction_band(plant, p0, p0) + 0.01)
    assert after["x"][-1] < 1.2 - 0.25  # it did come down from the step
    log = read_log(res.log_path)
    assert tuple(log.columns) == JOINT_COLUMNS and log.end["safe_state"] == "hold-p0"
    assert log.faults and log.faults[0][1].startswith("nonfinite_reading")
    safe_rows = np.isnan(log.columns["x_ref_rad"]) & np.isfinite(log.columns["x_rad"])
    for key in ("p1_cmd_bar", "p2_cmd_bar"):
        assert np.all(log.columns[key][safe_rows] == pytest.approx(p0 / BAR, abs=1e-12))
    from mckibben.cli import main  # `mckibben log plot` draws a joint log too (angle, both pressures)

    png = tmp_path / "joint.png"
    assert main(["log", "plot", str(res.log_path), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_in_process_run_refuses_what_does_not_apply(plant):
    cc = CoContraction(p0=2.0 * BAR, p_max=plant.p_max)
    lo, hi = plant.joint.theta_range
    rig = SimulatedJointRig(plant)
    with pytest.raises(ParameterError, match="`cocontraction` must be a CoContraction"):
        run(rig, _integral(cc), mk.Step(0.5), period=0.01, duration=1.0)
    with pytest.raises(ParameterError, match="must command u .* PressureController"):
        run(rig, mk.PressureController(k_i=1.0), mk.Step(0.5), period=0.01, duration=1.0, cocontraction=cc)
    import re

    within = rf"must lie .*{re.escape(f'{lo:g}, {hi:g}')}.* rad"  # both refusals name the range of motion, rad
    with pytest.raises(ParameterError, match=within):
        run(rig, _integral(cc), mk.Step(hi + 0.2), period=0.01, duration=1.0, cocontraction=cc)
    with pytest.raises(ParameterError, match=within):
        run(rig, _integral(cc), mk.Step(0.5, 0.5, lo - 0.2), period=0.01, duration=1.0, cocontraction=cc)
    with pytest.raises(ParameterError, match="`cocontraction.p_max`"):
        run(rig, _integral(cc), mk.Step(0.5), period=0.01, duration=1.0,
            cocontraction=CoContraction(p0=2.0 * BAR, p_max=6.0 * BAR))
    assert not rig.is_open


def test_joint_reading_is_in_rad():
    r = JointReading(t=0.0, angle_rad=0.3, p1_bar=2.0, p2_bar=1.0)
    assert r.command_bar is None and r.sequence is None


@pytest.mark.parametrize("name", JOINT_PRESET_NAMES)
def test_joint_server_serves_every_shipped_preset_on_the_shipped_map(name):
    from mckibben.rig.server import SimJointServer

    srv = SimJointServer(joint_plant(name), load_register_map(None, preset="joint"))
    assert srv.plant.joint == load_joint_preset(name).joint


def test_joint_server_refuses_a_map_that_does_not_cover_the_joint(plant):
    from mckibben.rig.server import SimJointServer

    m = dataclasses.replace(load_register_map(None, preset="joint"), angle_range_rad=(0.0, 1.0))
    with pytest.raises(ParameterError, match=r"`regmap.angle_range_rad` = \[0, 1\] rad must cover"):
        SimJointServer(plant, m)
    with pytest.raises(ParameterError, match="must be a joint map"):
        SimJointServer(plant, load_register_map(None))
    with pytest.raises(ParameterError, match="`p0_bar` must be > 0 bar for safe_state 'hold-p0'"):
        SimJointServer(plant, load_register_map(None, preset="joint"), safe_state="hold-p0")
