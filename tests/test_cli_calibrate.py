"""``mckibben calibrate`` and ``mckibben validate`` end to end: a real LAAS excerpt (CSV), a run log of the
project's own format (.mlog), the written model file, the figure, JSON, and bad input in one line."""

import json
from pathlib import Path

import numpy as np
import pytest

import mckibben.analysis.calibration as cal
from mckibben.cli import main
from mckibben.models.joint_presets import load_joint_file
from mckibben.models.mckibben import BAR
from mckibben.models.presets import load_file
from mckibben.rig.log import LogRow, LogWriter

EXCERPT = Path(__file__).resolve().parent / "data" / "laas_elbow_steps_excerpt.csv"


def _split_excerpt(tmp_path):
    """The excerpt cut in two CSV files: 0-30 s to fit, 30-42 s held out."""
    lines = [ln for ln in EXCERPT.read_text().splitlines() if not ln.startswith("#")]
    rows = [ln.split(",") for ln in lines[1:]]
    t0 = float(rows[0][0])
    fit = [r for r in rows if float(r[0]) - t0 <= 30.0]
    held = [r for r in rows if float(r[0]) - t0 > 30.0]
    paths = []
    for name, part in (("fit.csv", fit), ("held.csv", held)):
        p = tmp_path / name
        p.write_text(lines[0] + "\n" + "\n".join(",".join(r) for r in part) + "\n")
        paths.append(p)
    return paths


@pytest.fixture(scope="module")
def joint_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("calibrate")
    fit, held = _split_excerpt(tmp)
    out = tmp / "fitted.toml"
    argv = ["calibrate", str(fit), "--plant", "joint", "--preset", "laas-elbow", "--free", "inertia,viscous,friction_fs",
            "--starts", "1", "--max-evaluations", "6", "--out", str(out), "--json", "--no-progress"]
    return tmp, fit, held, out, argv


def test_calibrate_writes_a_model_file_and_a_figure(joint_run, capsys):
    tmp, fit, _held, out, argv = joint_run
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["free"] == ["inertia", "viscous", "friction_fs"]
    assert set(summary["parameters"]["inertia"]) >= {"value", "start", "ci95", "pinned", "unit"}
    assert summary["simulations"] > 0 and summary["out"] == str(out)
    joint = load_joint_file(out)  # the calibrated file is a joint file
    assert joint.joint.inertia == pytest.approx(summary["parameters"]["inertia"]["value"])
    assert Path(summary["figure"]).is_file() and Path(summary["figure"]).with_suffix(".csv").is_file()


def test_validate_prints_per_log_pooled_and_baseline(joint_run, capsys):
    _tmp, fit, held, out, argv = joint_run
    if not out.exists():
        assert main(argv) == 0
        capsys.readouterr()
    assert main(["validate", str(out), str(held), str(fit), "--json"]) == 0
    cap = capsys.readouterr()
    res = json.loads(cap.out)
    assert [r["log"] for r in res["logs"]] == ["held.csv", "fit.csv"]
    assert len(res["notes"]) == 1 and res["notes"][0].startswith("fit.csv has the name of a log")  # not held out
    assert cap.err.startswith("mckibben: note: fit.csv") and "held.csv" not in cap.err
    for part in (*res["logs"], res["pooled"]):
        assert part["rms_rad"] > 0 and part["max_abs"] >= part["rms_rad"]
        assert part["baseline"]["rms_rad"] > 0
    assert res["pooled"]["samples"] == sum(r["samples"] for r in res["logs"])
    assert main(["validate", str(out), str(held)]) == 0
    text = capsys.readouterr().out
    assert "pooled" in text and "baseline" in text


def test_calibrate_reads_the_projects_run_log(tmp_path, capsys):
    truth = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"load": 2.0, "converter_lag": 0.08})
    t = np.arange(800) * 0.01
    p = np.where(t < 1.0, 0.0, np.where(t < 4.0, 2.5, 1.2))
    blank = cal.CalibrationLog("b", "muscle", t, (p * BAR)[:, None], np.zeros(t.size), np.zeros((t.size, 1)),
                               "muscle-log")
    sim = cal.simulate_logs(truth, [blank])[0][0]
    path = tmp_path / "run.mlog"
    w = LogWriter(path, {"rig": "sim:rayon"})
    for k in range(t.size):
        w.put(LogRow(t[k], 1e9 + t[k], 0.05, float(sim["output"][k]), float(p[k]),
                     float(sim["pressures"][k, 0] / BAR), 0.0, 0.01, 0))
    w.close({"reason": "done"})
    out = tmp_path / "m.toml"
    assert main(["calibrate", str(path), "--preset", "rayon", "--load-kg", "2", "--free", "converter_lag",
                 "--starts", "1", "--max-evaluations", "6", "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["kind"] == "muscle"
    assert summary["parameters"]["converter_lag"]["value"] == pytest.approx(0.08, rel=0.02)
    assert load_file(out).pneumatics.converter.time_constant == pytest.approx(
        summary["parameters"]["converter_lag"]["value"])


@pytest.mark.parametrize("argv, match", [
    (["calibrate", "{tmp}/unsorted.csv", "--out", "{tmp}/o.toml"], "unsorted"),
    (["calibrate", "{tmp}/fit.csv", "--free", "inertia,bogus", "--out", "{tmp}/o.toml"], "unknown joint parameter"),
    (["calibrate", "{tmp}/fit.csv", "--plant", "muscle", "--out", "{tmp}/o.toml"], "must all record a muscle"),
    (["calibrate", "--out", "{tmp}/o.toml"], "`LOG` is required"),
    (["calibrate", "{tmp}/nothing.csv", "--out", "{tmp}/o.toml"], "cannot be read"),
    (["calibrate", "{tmp}/fit.csv", "--load-kg", "3", "--out", "{tmp}/o.toml"], "applies to a muscle"),
    (["validate", "{tmp}/nothing.toml", "{tmp}/fit.csv"], "cannot be read"),
])
def test_bad_input_is_one_line(tmp_path, capsys, argv, match):
    fit, _held = _split_excerpt(tmp_path)
    lines = fit.read_text().splitlines()
    (tmp_path / "unsorted.csv").write_text("\n".join([lines[0], *lines[1:40][::-1], *lines[40:]]) + "\n")
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def _short_csv(tmp_path, seconds=8.0):
    """The excerpt's first ``seconds`` as a CSV (a fast fit)."""
    lines = [ln for ln in EXCERPT.read_text().splitlines() if not ln.startswith("#")]
    t0 = float(lines[1].split(",")[0])
    keep = [ln for ln in lines[1:] if float(ln.split(",")[0]) - t0 <= seconds]
    path = tmp_path / "short.csv"
    path.write_text(lines[0] + "\n" + "\n".join(keep) + "\n")
    return path


def test_a_log_scale_parameter_at_zero_starts_at_its_bound(tmp_path, capsys):
    """viscous = 0 in the file: the log-scale search starts at its lower bound, and says so (no traceback)."""
    log = _short_csv(tmp_path)
    text = cal.ModelSpec.from_preset("laas-elbow", "joint").text.replace("viscous_Nms_per_rad = 0.537",
                                                                        "viscous_Nms_per_rad = 0.0")
    (tmp_path / "v0.toml").write_text(text)
    p = cal.PARAMETERS["joint"]["viscous"]
    assert main(["calibrate", str(log), "--file", str(tmp_path / "v0.toml"), "--free", "viscous", "--starts", "1",
                 "--max-evaluations", "2", "--out", str(tmp_path / "o.toml"), "--json", "--no-progress"]) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    assert summary["parameters"]["viscous"]["start"] == 0.0 and summary["parameters"]["viscous"]["value"] >= p.lo
    assert f"`viscous` is 0 N m s/rad in the file: a log-scale search cannot start there; it starts at its lower " \
           f"bound {p.lo:g}" in err and "Traceback" not in err


@pytest.mark.parametrize("args, match", [
    (["--out", "{tmp}/o.csv"], "`--out` '{tmp}/o.csv' would be overwritten by the figure's files"),
    (["--out", "{tmp}/o.png"], "`--out` '{tmp}/o.png' would be overwritten"),
    (["--out", "{tmp}/o.toml", "--figure", "{tmp}/f.svg"], "`--figure` must end in .png"),
    (["--out", "{tmp}/o.toml", "--figure", "{tmp}/short.png"], "would overwrite '{tmp}/short.csv'"),
    (["--out", "{tmp}/short.csv"], "is one of the logs"),
    (["--out", "{tmp}/afile/o.toml"], "`--out` cannot be written: folder '{tmp}/afile' cannot be created"),
    (["--out", "{tmp}/o.toml", "--seed", "-1"], "`seed` must be a whole number from 0 to 9007199254740991; got -1"),
    (["--out", "{tmp}/o.toml", "--starts", "1000000000"], "`starts` must be a whole number from 1 to 100; got 1000000000"),
    (["--out", "{tmp}/o.toml", "--max-evaluations", "100001"],
     "`max_evaluations` must be a whole number from 2 to 10000; got 100001"),
])
def test_output_paths_and_seed_are_refused_before_the_fit(tmp_path, capsys, monkeypatch, args, match):
    real = cal.calibrate

    def no_fit(*a, **k):  # the search's settings: checked by calibrate itself, before any replay
        if k.get("seed", 0) < 0 or k.get("starts", 3) > 100 or k.get("max_evaluations", 30) > 10_000:
            return real(*a, **k)
        raise AssertionError("the fit ran before the paths were checked")

    monkeypatch.setattr(cal, "calibrate", no_fit)
    log = _short_csv(tmp_path)
    (tmp_path / "afile").write_text("x")
    argv = ["calibrate", str(log), *[a.replace("{tmp}", str(tmp_path)) for a in args], "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match.replace("{tmp}", str(tmp_path)) in err and err.count("\n") == 1
    assert not (tmp_path / "short.png").exists() and log.read_text().startswith("t_s")


def test_validate_refuses_a_bad_calibration_table_and_figure(tmp_path, capsys):
    log = _short_csv(tmp_path)
    model = tmp_path / "m.toml"
    model.write_text(cal.ModelSpec.from_preset("laas-elbow", "joint").text + '\n[calibration]\ncommand_gain = "high"\n')
    assert main(["validate", str(model), str(log)]) == 2
    err = capsys.readouterr().err
    assert f"{model}: `[calibration] command_gain` must be a finite number > 0; got 'high'" in err
    assert err.count("\n") == 1
    model.write_text(cal.ModelSpec.from_preset("laas-elbow", "joint").text)
    assert main(["validate", str(model), str(log), "--figure", str(tmp_path / "short.png")]) == 2
    assert "would overwrite" in capsys.readouterr().err


def test_validate_names_a_bad_baseline_table_and_a_joint_file_without_its_joint_table(joint_run, tmp_path, capsys):
    """Hand-edited files: the error names the file and the table, in one line (exit 2)."""
    _tmp, fit, held, out, argv = joint_run
    if not out.exists():
        assert main(argv) == 0
        capsys.readouterr()
    text = out.read_text()
    cases = [
        (text.replace('input_names = ["p1_Pa", "p2_Pa"]', 'input_names = ["q"]'), "`[baseline]`: "),
        (text.replace("delay_s = ", "delay_s = 1e9 #"), "`[baseline] delay_s` must be shorter than each log; got 1e+09 s"),
        (text.replace("[joint]", "[joint_removed]"), "needs its [joint] table"),
    ]
    for i, (edited, match) in enumerate(cases):
        assert edited != text
        bad = tmp_path / f"bad{i}.toml"
        bad.write_text(edited)
        assert main(["validate", str(bad), str(held)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err and (i == 2 or str(bad) in err), err
