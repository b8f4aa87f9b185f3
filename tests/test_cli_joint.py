"""`mckibben joint static`: torque, stiffness and equilibrium of a joint file or preset."""

import json
import math
from pathlib import Path

import pytest

from mckibben.cli import _JOINT_PRESETS, main
from mckibben.models.joint_presets import JOINT_PRESET_NAMES, load_joint_file, load_joint_preset
from mckibben.models.mckibben import BAR

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "joint.toml")


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_the_cli_knows_every_preset():
    assert _JOINT_PRESETS == JOINT_PRESET_NAMES


def test_the_issue_command_prints_torque_and_stiffness(capsys):
    out = _json(capsys, ["joint", "static", "--file", EXAMPLE, "--p1", "3", "--p2", "1.5", "--theta", "0.2",
                         "--json"])
    j = load_joint_file(EXAMPLE).joint
    # independently: R [F(x1, P1) - F(x2, P2)] - G sin(theta) from the muscle's own force law
    m, r = j.muscle, j.pulley_radius
    x1, x2 = j.x0 + r * 0.2, j.x0 - r * 0.2
    tau = r * (m.force(3 * BAR, x1 / m.length) - m.force(1.5 * BAR, x2 / m.length)) - j.gravity_torque * math.sin(0.2)
    assert out["torque_Nm"] == pytest.approx(float(tau), rel=1e-6)
    h = 1e-6
    s = -(j.torque(0.2 + h, 3 * BAR, 1.5 * BAR) - j.torque(0.2 - h, 3 * BAR, 1.5 * BAR)) / (2 * h)
    assert out["stiffness_Nm_per_rad"] == pytest.approx(float(s), rel=1e-5)
    assert "theta_eq_rad" not in out


@pytest.mark.parametrize("preset", JOINT_PRESET_NAMES)
def test_equilibrium_is_where_the_torque_vanishes(capsys, preset):
    out = _json(capsys, ["joint", "static", "--preset", preset, "--p1", "2.5", "--p2", "2", "--equilibrium",
                         "--json"])
    j = load_joint_preset(preset).joint
    assert out["theta_eq_rad"] > 0.0  # muscle 1 pulls harder: theta grows
    assert abs(float(j.torque(out["theta_eq_rad"], 2.5 * BAR, 2 * BAR))) < 1e-9
    assert out["stiffness_at_eq_Nm_per_rad"] > 0.0


def test_human_readable_output(capsys):
    assert main(["joint", "static", "--preset", "laas-elbow", "--p1", "1", "--p2", "1", "--equilibrium"]) == 0
    text = capsys.readouterr().out
    assert "torque_Nm" in text and "theta_eq_rad" in text and not text.lstrip().startswith("{")


@pytest.mark.parametrize("argv, flag", [
    (["--p1", "7", "--p2", "1"], "--p1"),
    (["--p1", "1", "--p2", "-1"], "--p2"),
    (["--p1", "1", "--p2", "1", "--theta", "9"], "--theta"),
    (["--p1", "1", "--p2", "1", "--theta", "nan"], "--theta"),
    (["--p1", "one", "--p2", "1"], "--p1"),
    (["--p2", "1"], "--p1"),
])
def test_bad_input_is_one_line_naming_the_flag(capsys, argv, flag):
    assert main(["joint", "static", "--file", EXAMPLE, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and flag in err


def test_a_bad_file_is_one_line_naming_it(capsys, tmp_path):
    f = tmp_path / "j.toml"
    f.write_text("[muscle]\nlength_m = 0.2\n")
    assert main(["joint", "static", "--file", str(f), "--p1", "1", "--p2", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(f) in err and "radius_m" in err
