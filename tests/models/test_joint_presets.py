"""Joint files (TOML) and the shipped joint presets."""

import math
import re
import tomllib
from pathlib import Path

import pytest

from mckibben.errors import ParameterError, PresetError
from mckibben.models.joint_plant import JointPlant
from mckibben.models.joint_presets import (
    JOINT_PRESET_NAMES, JointPreset, load_joint_file, load_joint_preset, parse_joint_text,
)
from mckibben.models.joint_presets import _KEYS as JOINT_KEYS
from mckibben.models.mckibben import BAR

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "joint.toml"

GOOD = """
[muscle]
length_m = 0.2
radius_m = 0.008
braid_angle_deg = 22.0
k = 1.1
[joint]
pulley_radius_m = 0.02
pre_contraction = 0.12
inertia_kg_m2 = 0.01
link_mass_kg = 0.4
link_com_m = 0.1
[pressure]
model = "lag"
lag_s = 0.08
max_bar = 6.0
"""


@pytest.mark.parametrize("name", JOINT_PRESET_NAMES)
def test_presets_load_and_build_both_plants(name):
    p = load_joint_preset(name)
    assert isinstance(p, JointPreset) and p.source == f"preset:{name}" and p.name == name
    twin, ideal = p.plant(pressure="twin"), p.plant(pressure="lag")
    assert isinstance(twin, JointPlant) and twin.twin and not ideal.twin
    assert twin.pneumatics.converter.p_max == pytest.approx(p.joint.p_max)
    lo, hi = p.joint.theta_range
    assert lo < 0.0 < hi
    assert p.friction_law is not None and p.friction_law.name == "textile"


def test_every_number_of_a_preset_is_tagged_with_its_source():
    for name in JOINT_PRESET_NAMES:
        lines = Path(__file__).resolve().parents[2].joinpath(
            "src", "mckibben", "models", "presets", "joints", f"{name}.toml").read_text().splitlines()
        for i, line in enumerate(lines):
            if re.match(r"^\w+ = [-0-9.]", line):
                tagged = re.search(r"#.*\[[A-Z0-9]+\]", line) or re.search(r"^#.*\[[A-Z0-9]+\]", lines[i - 1])
                assert tagged, f"{name}: {line}"


def test_laas_elbow_keeps_the_published_geometry():
    p = load_joint_preset("laas-elbow")
    m, j = p.joint.muscle, p.joint
    assert (m.length, m.radius, m.k) == (0.185, 0.0085, 1.25)
    assert math.degrees(m.alpha0) == pytest.approx(20.0)
    assert (j.pulley_radius, j.pre_contraction, j.link_com) == (0.015, 0.15, 0.12)
    assert p.joint.p_max == pytest.approx(5.0 * BAR) and p.pressure_model == "twin"
    # the logs' operating point (P1 = P2 = P0, effective): the small-signal gain dtheta/ddP, a central
    # difference of the equilibrium, is near the LAAS identification's 207.1/366 rad/bar (not fitted to it)
    th = j.equilibrium(p.p0, p.p0)
    h = 0.01 * BAR
    gain = (j.equilibrium(p.p0 + h, p.p0 - h) - j.equilibrium(p.p0 - h, p.p0 + h)) / (2.0 * h / BAR)
    assert gain == pytest.approx(207.1 / 366.0, rel=0.05)
    # and its 7.53 rad/s natural frequency (the identified complex poles), gravity's stiffness included
    assert math.sqrt(float(j.stiffness(th, p.p0, p.p0)) / j.total_inertia) == pytest.approx(7.53, rel=0.02)
    # vented, gravity holds the link at (within 2 mrad of) its lower stop, as in the logs
    assert j.equilibrium(0.0, 0.0) == pytest.approx(j.theta_range[0], abs=0.002)


def test_rayon_joint_uses_the_rayon_muscle():
    from mckibben.models.presets import load_preset

    rig, p = load_preset("rayon"), load_joint_preset("rayon-joint")
    assert p.joint.muscle == rig.muscle
    assert (p.friction_law.f_s, p.friction_law.f_k) == (rig.friction.f_s, rig.friction.f_k)


def test_a_file_with_defaults(tmp_path):
    f = tmp_path / "j.toml"
    f.write_text(GOOD)
    p = load_joint_file(f)
    assert p.name == "j" and p.source == str(f)
    assert p.joint.p_max == pytest.approx(6.0 * BAR) and p.p0 == pytest.approx(3.0 * BAR)
    assert p.span == pytest.approx(6.0 * BAR) and p.lag == 0.08 and p.friction_law is None
    assert p.joint.stops is None and p.joint.viscous == 0.0 and p.k_i is None
    plant = p.plant(p0_bar=1.5, load_kg=0.7)
    assert plant.p0 == pytest.approx(1.5 * BAR) and plant.joint.load_mass == 0.7 and not plant.twin
    assert plant.joint.gravity_torque == pytest.approx((0.4 * 0.1 + 0.7 * 0.1) * 9.81)
    twin = p.plant(pressure="twin")
    assert twin.pneumatics.converter.p_max_bar == 6.0


def test_one_stop_keeps_the_muscles_limit_on_the_other_side():
    p = parse_joint_text(GOOD.replace("[pressure]", "stop_max_rad = 0.4\n[pressure]"))
    free = parse_joint_text(GOOD)
    assert p.joint.theta_range == (free.joint.theta_limits[0], 0.4)


def test_gain_friction_and_controller_gain():
    text = GOOD + '[friction]\nlaw = "viscous"\nf_v = 50.0\n[control]\nk_i_bar_per_rad_s = 4.0\n'
    p = parse_joint_text(text)
    assert p.friction_law.name == "viscous" and p.friction_law.f_v == 50.0
    assert p.k_i == 4.0
    # the plant's own conversion of a joint gain in Pa/(rad s) agrees
    assert p.controller_gain() == pytest.approx(p.plant().controller_gain(4.0 * BAR))
    with pytest.raises(PresetError, match="k_i_bar_per_rad_s"):
        parse_joint_text(GOOD).controller_gain()


def test_example_file_lists_every_key():
    text = EXAMPLE.read_text()
    doc = tomllib.loads(text)
    for table, keys in JOINT_KEYS.items():
        assert re.search(rf"^#? ?\[{table}\]", text, flags=re.M), table
        for key in keys or ():
            if key != "p_max_bar":  # the converter's full scale is max_bar
                assert re.search(rf"^#?\s*{key} = ", text, flags=re.M), f"[{table}] {key}"
    p = load_joint_file(EXAMPLE)
    assert p.joint.inertia == doc["joint"]["inertia_kg_m2"] and p.lag == doc["pressure"]["lag_s"]


@pytest.mark.parametrize("edit, key", [
    (("[pressure]", "[pressur]"), "pressur"),
    (("k = 1.1", "k = 1.1\ncolour = 3"), "colour"),
    (("pulley_radius_m = 0.02", "pulley_radius_m = -0.02"), "pulley_radius_m"),
    (("pulley_radius_m = 0.02", 'pulley_radius_m = "big"'), "pulley_radius_m"),
    (("pulley_radius_m = 0.02\n", ""), "pulley_radius_m"),
    (("pre_contraction = 0.12", "pre_contraction = 0.9"), "pre_contraction"),
    (('model = "lag"', 'model = "fast"'), "model"),
    (("max_bar = 6.0", "max_bar = 6.0\np0_bar = 7.0"), "p0_bar"),
    (("max_bar = 6.0", "max_bar = 6.0\np_max_bar = 5.0"), "p_max_bar"),
    (("max_bar = 6.0", "max_bar = 6.0\ni_min_mA = 30.0"), "i_min_mA"),
    (("max_bar = 6.0", "max_bar = 0.0"), "max_bar"),
    (("lag_s = 0.08", "lag_s = -1"), "lag_s"),
    (("link_com_m = 0.1", "link_com_m = 0.1\nencoder_counts = 1.5"), "encoder_counts"),
    (("link_com_m = 0.1", "link_com_m = 0.1\nstop_min_rad = 0.2"), "stop"),
    (("k = 1.1", "k = 1.1\nbladder_stiffness_N_per_m = 500.0"), "bladder_stiffness_N_per_m"),
    (("[pressure]", "[friction]\nlaw = \"sticky\"\n[pressure]"), "law"),
    (("[pressure]", "[control]\nk_i_bar_per_rad_s = 0\n[pressure]"), "k_i_bar_per_rad_s"),
])
def test_refusals_name_file_and_key(edit, key):
    text = GOOD.replace(*edit)
    assert text != GOOD
    with pytest.raises(PresetError, match=re.escape(key)) as info:
        parse_joint_text(text, source="my.toml")
    assert str(info.value).startswith("my.toml")


def test_refusals_outside_files(tmp_path):
    with pytest.raises(PresetError, match="preset"):
        load_joint_preset("knee")
    with pytest.raises(PresetError, match="cannot be read"):
        load_joint_file(tmp_path / "missing.toml")
    with pytest.raises(PresetError, match="not valid TOML"):
        parse_joint_text("[muscle\n")
    p = parse_joint_text(GOOD)
    for kw, name in (({"p0_bar": 9.0}, "p0_bar"), ({"load_kg": -1.0}, "load_kg"), ({"pressure": "air"}, "pressure")):
        with pytest.raises(ParameterError, match=name):
            p.plant(**kw)


def test_laas_elbow_carries_what_the_static_fit_of_the_logs_gives():
    """The [F] numbers of laas-elbow.toml are fit_static's on the LAAS logs (rounded as the file writes them);
    where the logs are not present the folder lookup must say so (the check then has nothing to read)."""
    from mckibben.errors import DataError
    from mckibben.experiments import joint_data as jd

    try:
        folder = jd.data_dir()
    except DataError:
        with pytest.raises(DataError, match=jd.DATA_ENV):
            jd.data_dir()
        return
    p = load_joint_preset("laas-elbow")
    fit = jd.fit_static(jd.all_settled_points(folder), p.joint)
    j, x = p.joint, fit.x
    assert j.symmetric_angle == pytest.approx(x["symmetric_angle_rad"], abs=5e-4)
    assert j.gravity_zero == pytest.approx(x["gravity_zero_rad"], abs=5e-5)
    assert j.gravity_torque == pytest.approx(x["gravity_torque_Nm"], abs=5e-3)
    assert j.pressure_threshold / BAR == pytest.approx(x["pressure_threshold_bar"], abs=5e-4)
    assert p.friction_law.f_s == pytest.approx(x["sleeve_friction_N"], abs=0.05)
    assert j.theta_range[0] == pytest.approx(fit.rest_rad, abs=5e-5)
    # I = S / w^2 at the logs' operating point (recorded P1 = P2 = P0) with the identified 7.53 rad/s
    th = fit.joint.equilibrium(p.p0, p.p0)
    assert j.inertia == pytest.approx(float(fit.joint.stiffness(th, p.p0, p.p0)) / 7.53**2, rel=1e-3)
