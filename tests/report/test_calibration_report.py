"""The report's "calibrated on real data" section: its files, its numbers recomputed from what it wrote, its
sentences following the numbers, and the one-line note without the logs.

The calibration is the quick one on short synthetic logs from a known twin (tests/laas_logs.py).
"""

import csv
import dataclasses

import numpy as np
import pytest

from mckibben.analysis.calibration import ModelSpec
from mckibben.experiments import calibration_data as ecd
from mckibben.experiments import joint_data as jd
from mckibben.report import calibration as rc
from mckibben.report.paper import NO_DATA
from tests import laas_logs


def _rows(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _rms(e) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


@pytest.fixture(scope="module")
def result():
    return laas_logs.quick_result()


@pytest.fixture(scope="module")
def section(result, tmp_path_factory):
    out = tmp_path_factory.mktemp("calibration-section")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ecd, "calibrate_laas", lambda path, quick: result)
        lines, rows = rc.calibration_section(out, laas_logs.logs_folder(), quick=True)
    return out, lines, rows


def test_without_the_logs_the_section_is_one_note_and_no_row(tmp_path):
    lines, rows = rc.calibration_section(tmp_path, tmp_path / "missing")
    assert rows == [] and lines[0] == rc.SECTION_TITLE
    body = [ln for ln in lines[1:] if ln]
    assert len(body) == 1 and "not found" in body[0] and jd.DATA_ENV in body[0]
    assert list(tmp_path.iterdir()) == []


def test_the_files_and_the_fitted_model(section, result):
    out, lines, rows = section
    for stem in (rc.VALIDATION_FIGURE.stem, rc.HYSTERESIS_FIGURE.stem):
        assert (out / f"{stem}.png").read_bytes()[:4] == b"\x89PNG" and (out / f"{stem}.csv").stat().st_size > 100
    spec = ModelSpec.from_file(out / "laas-elbow-calibrated.toml")
    assert spec.values(result.calibration.free) == pytest.approx(result.calibration.values, rel=1e-12)
    assert spec.table("baseline")  # the linear baseline travels with the file
    assert len(rows) == 1 and rows[0].verdict == NO_DATA and "linear black box" in rows[0].claim
    header = None  # every markdown table row has its header's cells
    for line in lines:
        header = (header or line.count("|")) if line.startswith("|") else None
        assert header is None or line.count("|") == header, line


def test_errors_equal_a_recomputation_from_the_held_out_traces(section):
    out, lines, rows = section
    traces = _rows(out / f"{rc.VALIDATION_FIGURE.stem}.csv")
    table = {(r["set"], r["log"]): r for r in _rows(out / "calibration.csv")}
    assert {lg for s, lg in table if s == "held-out"} == {*jd.VALIDATION_LOGS, "pooled"}
    assert {lg for s, lg in table if s == "fit"} == {*jd.FIT_LOGS, "pooled"}
    err = {"model": {}, "baseline": {}}
    for name in jd.VALIDATION_LOGS:
        mine = [r for r in traces if r["log"] == name]
        meas = np.array([float(r["measured"]) for r in mine])
        for series in err:
            err[series][name] = np.array([float(r[series]) for r in mine]) - meas
            row = table[("held-out", name)]
            assert float(row[f"{series}_rms_rad"]) == pytest.approx(_rms(err[series][name]), rel=1e-6)
            assert float(row[f"{series}_max_rad"]) == pytest.approx(np.max(np.abs(err[series][name])), rel=1e-6)
        assert f"| {name} | held-out | {_rms(err['model'][name]):.4f} |" in "\n".join(lines)
    pooled = {s: _rms(np.concatenate(list(err[s].values()))) for s in err}
    for series in err:
        assert float(table[("held-out", "pooled")][f"{series}_rms_rad"]) == pytest.approx(pooled[series], rel=1e-6)
    m, b = pooled["model"], pooled["baseline"]
    ratio = max(m, b) / min(m, b)
    phrase = f"{ratio:.{2 if ratio < 2 else 1}f} times {'below' if m < b else 'above'}"
    text = "\n".join(lines)
    assert f"the calibrated model's rms is {m:.4f} rad, {phrase} the linear baseline's {b:.4f} rad" in text
    assert f"held-out rms {m:.4f} rad, {phrase}" in rows[0].ours


def test_hysteresis_csv_equals_the_gaps_of_the_held_out_traces(section):
    out, lines, rows = section
    traces = _rows(out / f"{rc.VALIDATION_FIGURE.stem}.csv")
    pairs = {r["file"]: r for r in _rows(out / f"{rc.HYSTERESIS_FIGURE.stem}.csv")}
    assert set(pairs) == set(jd.LOG_FILES)
    for name in jd.VALIDATION_LOGS:
        mine = [r for r in traces if r["log"] == name]
        t = np.array([float(r["t_s"]) for r in mine])
        up, down = (laas_logs.plateau_rows(jd.LOG_FILES.index(name))[i] for i in (1, 3))
        for series in ecd.SERIES:
            y = np.array([float(r[series]) for r in mine])
            settled = [np.mean(y[a:b][t[a:b] >= t[b - 1] - 1.0]) for a, b in (up, down)]
            assert float(pairs[name][f"{series}_gap_rad"]) == pytest.approx(settled[1] - settled[0], abs=1e-8)
        assert pairs[name]["set"] == "held-out"
    gaps = np.array([float(p["measured_gap_rad"]) for p in pairs.values()])
    assert f"is {gaps.min():.3f} to {gaps.max():.3f} rad over {gaps.size} pairs" in "\n".join(lines)


def _swap_pooled(v):
    pooled = dict(v.pooled)
    pooled["rms_rad"], pooled["baseline"] = v.pooled["baseline"]["rms_rad"], dict(v.pooled["baseline"],
                                                                                   rms_rad=v.pooled["rms_rad"])
    return dataclasses.replace(v, pooled=pooled)


def test_the_sentences_follow_the_numbers(result):
    text = "\n".join(rc.calibration_lines(result))
    held = result.held_out.pooled
    first = "below" if held["rms_rad"] < held["baseline"]["rms_rad"] else "above"
    flipped = dataclasses.replace(result, held_out=_swap_pooled(result.held_out))
    other = "\n".join(rc.calibration_lines(flipped))
    second = {"below": "above", "above": "below"}[first]
    assert f"times {first} the linear baseline's" in text and f"times {second} the linear baseline's" in other
    assert f"times {second} the linear" in rc._verdict(flipped).ours
    # hysteresis: the model's gaps set to the measured ones reproduce it, set to zero they do not
    same = dataclasses.replace(result, pairs=dict(result.pairs, model_gap_rad=result.pairs["measured_gap_rad"]))
    none = dataclasses.replace(result, pairs=dict(result.pairs, model_gap_rad=0.0 * result.pairs["measured_gap_rad"]))
    assert "so it reproduces the static hysteresis" in "\n".join(rc.calibration_lines(same))
    assert "so it does not reproduce the static hysteresis" in "\n".join(rc.calibration_lines(none))
    # ringing: the model's overshoot above or below the measured one
    r = result.ringing
    loud = dict(r, model_overshoot_rad=r["measured_overshoot_rad"] + 0.1)
    quiet = dict(r, model_overshoot_rad=0.0 * r["measured_overshoot_rad"])
    assert "rings more than the real arm" in rc._ringing_sentence(loud)
    assert "rings less than the real arm" in rc._ringing_sentence(quiet) and "the model on none" in \
        rc._ringing_sentence(quiet)
    assert "the model at " in rc._ringing_sentence(loud)
    q = laas_logs.QUICK
    assert f"from {q['starts']} start(s) with at most {q['max_evaluations']} evaluations each" in text
    assert rc.DOCS_QUICK_NOTE in text  # a quick calibration says so
    assert rc.DOCS_QUICK_NOTE not in "\n".join(rc.calibration_lines(dataclasses.replace(result, quick=False)))


def test_compare_sentence():
    assert rc.compare_sentence(0.01, 0.03) == "3.0 times below"
    assert rc.compare_sentence(0.03, 0.02) == "1.50 times above"
    assert rc.compare_sentence(0.02, 0.02) == "equal to"
    assert rc.compare_sentence(float("inf"), 0.02) == "not comparable with"


def test_reproduce_and_its_cli_refuse_an_unknown_calibration(tmp_path, capsys):
    from mckibben.cli import main
    from mckibben.errors import ParameterError
    from mckibben.report import reproduce

    with pytest.raises(ParameterError, match="calibration"):
        reproduce(tmp_path / "out", calibration="fast")
    assert not (tmp_path / "out").exists()
    assert main(["reproduce", "--out", str(tmp_path / "cli"), "--calibration", "fast"]) != 0
    assert "argument --calibration: invalid choice: 'fast'" in capsys.readouterr().err
    assert not (tmp_path / "cli").exists()


def test_static_map_of_the_held_out_logs(result, tmp_path):
    from mckibben.analysis.calibration import read_csv_log

    logs = [read_csv_log(laas_logs.logs_folder() / f) for f in result.validation_logs]
    png = rc.figure_static_map(logs, result.held_out, tmp_path / "static.png")
    rows = _rows(png.with_suffix(".csv"))
    expect = sum(jd.settled_points_of(ecd.log_arrays(lg), name=lg.name)["file"].size for lg in logs)
    assert png.is_file() and len(rows) == expect
    for lg in logs:  # the model's settled angles are those of its own trace, cut on the log's plateaus
        model = jd.settled_points_of(ecd.log_arrays(lg, result.held_out.traces[lg.name]["model"]), name=lg.name)
        got = [float(r["model_rad"]) for r in rows if r["file"] == lg.name]
        assert got == pytest.approx(model["theta_rad"], abs=1e-8)  # as written to the CSV
    muscle = dataclasses.replace(logs[0], kind="muscle")
    assert rc.figure_static_map([muscle], result.held_out, tmp_path / "none.png") is None
