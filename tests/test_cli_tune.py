"""`mckibben tune` and `mckibben run --gains GAINS.toml` (issue 15, section 4): output, the gains file, refusals."""

from __future__ import annotations

import json
import re

import pytest

import mckibben.rig.loop as loop_mod
from mckibben.cli import main
from mckibben.experiments import offline_tune as T

REF = "steps:0=0.02,3=0.06,7=0.02"
TUNE = ["tune", "--preset", "rayon", "--controller", "pi", "--load-kg", "5", "--objective", "iae",
        "--max-overshoot", "0.01", "--budget", "24", "--seed", "3", "--reference", REF, "--t-end", "11"]
GOOD = """[controller]
name = "pi"
plant = "muscle"
anti_windup = true
period_s = 0.01

[gains]
k_p = 0.5
k_i = 3.0
lag = 0.0
"""


@pytest.fixture(scope="module")
def gains_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("tune") / "gains.toml"
    assert main(TUNE + ["--out", str(path)]) == 0
    return path


def test_tune_json_is_the_library_tuning(gains_file, capsys):
    assert main(TUNE + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = T.tune_offline(T.load_spec(preset="rayon"), controller="pi", load_kg=5.0, budget=24, seed=3,
                         reference=REF, t_end=11.0)
    assert out["gains"] == ref.gains and out["controller"] == "pi" and out["simulations"] == 24
    assert out["objective_value"] == pytest.approx(ref.objective_value, rel=1e-12)
    assert [s["overshoot_pct"] <= 1.0 for s in out["segments"]] == [True] * 3
    assert out["bound"] is None and out["margin"] == 1.5 and out["elapsed_s"] > 0 and out["out"] is None
    assert T.read_gains(gains_file).params["k_i"] == ref.gains["k_i"]  # --out wrote the same gains


def test_tune_table_names_each_gain_with_its_unit(capsys):
    assert main(TUNE[:-4] + ["--reference", REF, "--t-end", "11"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^k_p\s+\S+ 1/m$", text, flags=re.M) and re.search(r"^k_i\s+\S+ 1/\(m s\)$", text, flags=re.M)
    assert re.search(r"^objective\s+iae = ", text, flags=re.M) and "overshoot <= 1 %" in text
    assert len(re.findall(r"^\d\s+", text, flags=re.M)) == 3  # one row per step segment


def test_the_gains_file_runs_on_the_simulated_rig(gains_file, monkeypatch, capsys):
    """`run --gains GAINS.toml` drives the rig with the file's controller and gains, nothing else."""
    seen = []
    real = loop_mod.run

    def spy(rig, controller, *args, **kwargs):
        seen.append(controller)
        return real(rig, controller, *args, **kwargs)

    monkeypatch.setattr(loop_mod, "run", spy)
    rc = main(["run", "--rig", "sim:rayon", "--load-kg", "5", "--gains", str(gains_file), "--reference",
               "step:0.02:0.04:0.3", "--duration", "1.2", "--quiet", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["stop_reason"] == "duration" and not out["diverged"]
    want = T.read_gains(gains_file)
    (ctl,) = seen
    assert ctl == want.controller(0.01) and ctl.name == "pi" and ctl.anti_windup and ctl.lag == 0.0


def _bad(tmp_path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return str(path)


RUN = ["run", "--rig", "sim:rayon", "--duration", "1", "--quiet"]


@pytest.mark.parametrize("argv, text, match", [
    (["tune", "--controller", "pi"], None, "one of the arguments --preset --file is required"),
    (["tune", "--preset", "nope"], None, "`preset` must be one of"),
    (["tune", "--preset", "rayon", "--max-overshoot", "2"], None, "`max_overshoot`"),
    (["tune", "--preset", "rayon", "--budget", "7"], None, "`budget`"),
    (["tune", "--preset", "rayon", "--reference", "sine:0.05:0.01:0.5"], None, "step or a sequence of steps"),
    (["tune", "--file", "{f}"], "[muscle\n", "not valid TOML"),
    (RUN + ["--gains", "{f}", "--controller", "pid"], GOOD, "must be the gains file's controller 'pi'"),
    (RUN + ["--gains", "{f}", "--ki", "3"], GOOD, "`--ki` does not apply with a gains file"),
    (RUN + ["--gains", "{f}", "--period", "0.005"], GOOD, "the period the gains were tuned at"),
    (["run", "--plant", "joint", "--rig", "sim:laas-elbow", "--gains", "{f}", "--duration", "1", "--quiet"], GOOD,
     "holds gains for a muscle"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_p = 0.5", "k_q = 0.5"), "`[gains] k_q` is not a field of the pi"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_i = 3.0", "k_i = inf"), "`[gains] k_i` must be a finite number"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_i = 3.0", "k_i = nan"), "`[gains] k_i` must be a finite number"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_i = 3.0", 'k_i = "3"'), "`[gains] k_i` must be a finite number"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_i = 3.0", "k_i = -3.0"), "`k_i` must be >= 0"),
    (RUN + ["--gains", "{f}"], GOOD + "[extra]\n", "exactly the tables [controller] and [gains]"),
    (RUN + ["--gains", "{f}"], GOOD.replace('"pi"', '"policy"'), "`[controller] name` must be one of"),
    (RUN + ["--gains", "{f}"], GOOD.replace("anti_windup = true", "anti_windup = 1"), "must be a bool"),
    (RUN + ["--gains", "{f}"], GOOD.replace("plant", "rig"), "`[controller] rig` is not a key"),
    (RUN + ["--gains", "{f}"], "[controller\n", "not valid TOML"),
    (RUN + ["--gains", "{f}"], GOOD.replace("k_p = 0.5\n", ""), "must set every gain of the pi controller (k_p, k_i); missing k_p"),
    (RUN + ["--gains", "{f}"], GOOD.replace('"pi"', '"smc"').replace("k_p = 0.5\n", ""), "missing u_0, k_s, lam, phi"),
    (RUN + ["--gains", "{d}"], None, "cannot be read"),
    (RUN + ["--gains", "no-such-gains"], None, "`--gains` must be FIELD=NUMBER,... or a gains file (GAINS.toml); got 'no-such-gains'"),
    (RUN + ["--controller", "pid", "--gains", "k_p=1,k_p=2"], None, "`--gains` gives k_p twice"),
    (["tune", "--preset", "rayon", "--t-end", "1e6"], None, "`t_end` must be <= 600 s"),
    (["tune", "--preset", "laas-elbow", "--reference", "step:100"], None, "rad; got 100"),  # the joint's unit
    (["tune", "--preset", "rayon", "--reference", "steps:0=0.02,700=0.05"], None, "got 708 s (the reference's last change plus 8 s)"),
    (["tune", "--preset", "rayon", "--budget", "1000000000"], None, "simulations from 8 to 4000; got 1000000000"),
    (["tune", "--preset", "rayon", "--budget", "4000", "--t-end", "500"], None, "lower `budget` or `t_end`"),
    (["tune", "--preset", "rayon", "--out", "{f}/g.toml"], "", "`--out` cannot be written: folder"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 40 else None)
def test_bad_arguments_are_refused_in_one_line(argv, text, match, tmp_path, capsys):
    f = _bad(tmp_path, text) if text is not None else ""
    assert main([a.replace("{f}", f).replace("{d}", str(tmp_path)) for a in argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], lines
    assert re.match(r"mckibben( [a-z-]+)*: error: ", lines[0])


def test_run_keeps_its_field_list_gains(capsys):
    """`--gains FIELD=V,...` is as before: refused with the integral law, read as fields otherwise."""
    assert main(RUN + ["--gains", "k_p=1"]) == 2
    assert "applies to a non-integral --controller" in capsys.readouterr().err
    assert main(RUN + ["--controller", "pi", "--gains", "k_q=1"]) == 2
    assert "must be among" in capsys.readouterr().err


def test_no_admissible_gains_exit_1_with_the_reason(tmp_path, capsys):
    """Half a second cannot hold a 95 % response: nothing is admissible, no file is written, status 1."""
    out = tmp_path / "gains.toml"
    rc = main(["tune", "--preset", "rayon", "--budget", "8", "--reference", "step:0.07", "--t-end", "0.5",
               "--json", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 1 and json.loads(cap.out)["gains"] is None and not out.exists()
    assert len(cap.err.strip().splitlines()) == 1 and "no admissible gains" in cap.err
