"""`mckibben simulate --plant joint`: the muscle's metrics in rad, the joint's own entries, the P0 schedule."""

import json

import pytest

from mckibben.cli import main
from mckibben.models.joint_presets import load_joint_preset
from mckibben.models.mckibben import BAR


def _run(capsys, *argv):
    code = main(["simulate", "--plant", "joint", *argv])
    out = capsys.readouterr()
    return code, out


def test_simulate_joint_json_has_the_metrics_in_rad_and_the_joint_entries(capsys):
    code, out = _run(capsys, "--pressure", "lag", "--p0", "2", "--ki", "3", "--reference", "step:0.6:0.9:0",
                     "--t-end", "8", "--json")
    assert code == 0
    d = json.loads(out.out)
    assert d["plant"] == "joint" and d["pressure_model"] == "lag"
    assert "final_x_rad" in d and "final_x_m" not in d and "steady_state_error_rad" in d["segments"][0]
    assert d["k_i_bar_per_rad_s"] == pytest.approx(3.0)
    assert abs(d["final_x_rad"] - 0.9) < 0.02
    plant = load_joint_preset("laas-elbow").plant(p0_bar=2.0, pressure="lag")
    s = float(plant.joint.stiffness(d["final_x_rad"], d["final_p1_bar"] * BAR, d["final_p2_bar"] * BAR))
    assert d["stiffness_final_Nm_per_rad"] == pytest.approx(s, rel=1e-9)


def test_a_p0_schedule_stiffens_the_joint_while_it_holds_its_angle(capsys):
    code, out = _run(capsys, "--pressure", "lag", "--p0-schedule", "0=1,4=1,8=3", "--ki", "3",
                     "--reference", "step:0.7:0.8:0", "--t-end", "14", "--json")
    assert code == 0
    d = json.loads(out.out)
    assert max(d["final_p1_bar"], d["final_p2_bar"]) < 5.0  # unclipped: the mean is P0
    assert (d["final_p1_bar"] + d["final_p2_bar"]) / 2 == pytest.approx(3.0, abs=0.05)
    assert abs(d["final_x_rad"] - 0.8) < 0.02
    assert d["p0_schedule_bar"][-1] == [8.0, 3.0]
    plant = load_joint_preset("laas-elbow").plant(p0_bar=1.0, pressure="lag")
    s_end = plant.joint.stiffness(d["final_x_rad"], d["final_p1_bar"] * BAR, d["final_p2_bar"] * BAR)
    assert d["stiffness_final_Nm_per_rad"] == pytest.approx(float(s_end), rel=1e-9)


@pytest.mark.parametrize("argv, message", [
    (["--p0-schedule", "0=x"], "`--p0-schedule` must look like T=BAR"),
    (["--xmax", "0.1"], "`--xmax` does not apply to --plant joint"),
    (["--friction", "textile"], "`--friction` does not apply to --plant joint"),
])
def test_simulate_joint_refuses_what_does_not_apply(capsys, argv, message):
    code, out = _run(capsys, *argv, "--t-end", "1")
    assert code == 2 and message in out.err


def test_joint_flags_need_the_joint(capsys):
    assert main(["simulate", "--p0", "2"]) == 2
    assert "`--p0` needs --plant joint" in capsys.readouterr().err
