"""examples/my_muscle.toml is complete, and the commands the README shows for it accept it."""

import json
import re
import tomllib
from pathlib import Path

from mckibben.cli import main
from mckibben.models import load_file, presets

FILE = Path(__file__).resolve().parents[1] / "examples" / "my_muscle.toml"


def test_every_key_is_in_the_file_set_or_shown_commented():
    text = FILE.read_text()
    doc = tomllib.loads(text)
    assert set(doc) == set(presets._KEYS)
    for table, keys in presets._KEYS.items():
        for key in keys or ():  # [calibration], [baseline]: read by analysis.calibration
            assert re.search(rf"^#?\s*{key} = ", text, flags=re.M), f"[{table}] {key}"
    commented = set(re.findall(r"^# (\w+) = ", text, flags=re.M))
    assert commented == {"fk_5bar_N", "paper_k_i"}  # the exclusive alternative and the paper-only key


def test_the_file_loads_with_the_values_it_states():
    doc = tomllib.loads(FILE.read_text())
    rig = load_file(FILE)
    assert rig.name == doc["muscle"]["name"]
    assert rig.muscle.length == doc["muscle"]["length_m"]
    assert rig.friction.f_k == doc["friction"]["fs_5bar_N"] * doc["friction"]["fk_over_fs"]
    assert rig.mechanics.hard_stop == doc["mechanics"]["hard_stop_m"] <= rig.muscle.x_max
    assert rig.k_i == doc["control"]["k_i_bar_per_m_s"]


def test_mckibben_muscle_accepts_it(capsys):
    assert main(["muscle", "--file", str(FILE), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["name"] == "my_muscle"
    assert out["f_max_5bar_N"] > 0.0


def test_mckibben_simulate_twin_accepts_it(capsys):
    argv = ["simulate", "--plant", "twin", "--file", str(FILE), "--load-kg", "2",
            "--reference", "step:0.02:0.06:1", "--t-end", "3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["preset"] == "my_muscle"
    assert not out["diverged"]
    assert out["k_i_bar_per_m_s"] == tomllib.loads(FILE.read_text())["control"]["k_i_bar_per_m_s"]
