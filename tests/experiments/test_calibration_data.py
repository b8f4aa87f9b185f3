"""The laas-elbow joint calibrated on LAAS-layout logs: the split, the plateaus, the up/down pairs, the ringing.

The logs are short synthetic ones from a known twin (tests/laas_logs.py) under the real logs' file names; the
expectations are recomputed here from the CSV files and the known plateau rows, not taken from the module.
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from mckibben.experiments import calibration_data as ecd
from mckibben.experiments import joint_data as jd
from mckibben.models.mckibben import BAR
from tests import laas_logs

EXCERPT = Path(__file__).resolve().parents[1] / "data" / "laas_elbow_steps_excerpt.csv"


def _columns(name: str) -> dict:
    with open(laas_logs.logs_folder() / name, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _theta(name: str) -> tuple[np.ndarray, np.ndarray]:
    c = _columns(name)
    return c["t_s"], c["theta_rad"]


def _settled(t, theta, rows) -> float:
    """Mean over the last second of the sample range ``rows``."""
    a, b = rows
    sel = np.arange(a, b)[t[a:b] >= t[b - 1] - 1.0]
    return float(np.mean(theta[sel]))


def test_without_the_folder_or_a_log_the_result_says_why(tmp_path):
    res = ecd.calibrate_laas(tmp_path / "missing")
    assert not res.found and res.calibration is None and "must be a folder" in res.message
    (tmp_path / jd.FIT_LOGS[0]).write_text("t_s,p1_bar,p2_bar,theta_rad\n")
    res = ecd.calibrate_laas(tmp_path, quick=True)
    assert not res.found and jd.FIT_LOGS[1] in res.message and jd.FIT_LOGS[0] not in res.message


def test_settled_points_of_arrays_is_settled_points_of_the_file():
    by_file = jd.settled_points(EXCERPT)
    log = jd.read_log(EXCERPT)
    by_arrays = jd.settled_points_of(log, name=EXCERPT.name)
    assert by_arrays.keys() == by_file.keys()
    for k in by_file:
        np.testing.assert_array_equal(by_arrays[k], by_file[k])
    # another angle on the same pressures: the same plateaus, that angle's settled values
    shifted = jd.settled_points_of(dict(log, theta_rad=log["theta_rad"] + 0.25), name="x")
    np.testing.assert_array_equal(shifted["t_end_s"], by_file["t_end_s"])
    np.testing.assert_allclose(shifted["theta_rad"], by_file["theta_rad"] + 0.25, rtol=0, atol=1e-12)
    with pytest.raises(jd.DataError, match="theta_rad"):
        jd.settled_points_of({k: v for k, v in log.items() if k != "theta_rad"})


def test_pair_table_gaps_are_down_minus_up_of_each_series():
    table = {"file": np.array(["a", "a", "a", "b", "b"]), "set": np.array(["fit"] * 3 + ["held-out"] * 2),
             "p1_bar": np.array([1.0, 2.0, 1.05, 1.0, 1.0]), "p2_bar": np.array([3.0, 2.0, 3.0, 3.0, 3.0]),
             "branch": np.array(["up", "up", "down", "up", "vented"]),
             "measured_rad": np.array([0.30, 0.9, 0.36, 0.2, 0.0]), "model_rad": np.array([0.31, 0.9, 0.33, 0.2, 0.0]),
             "baseline_rad": np.array([0.32, 0.9, 0.32, 0.2, 0.0])}
    pairs = ecd.pair_table(table)
    assert list(pairs["file"]) == ["a"] and list(pairs["set"]) == ["fit"]  # b has no way back
    assert pairs["measured_gap_rad"] == pytest.approx([0.06]) and pairs["model_gap_rad"] == pytest.approx([0.02])
    assert pairs["baseline_gap_rad"] == pytest.approx([0.0])
    assert ecd.pair_table(table, tol_bar=0.01)["file"].size == 0  # 1.05 bar is not 1.0 within 0.01


def test_ringing_summary_reads_the_frequency_of_ringing_steps_only():
    r = {"measured_overshoot_rad": np.array([0.1, 0.002, np.nan]), "measured_frequency_hz": np.array([1.2, 40.0, 1.0])}
    s = ecd.ringing_summary(r, "measured")
    assert s == {"steps": 3, "ringing": 1, "overshoot_rad": pytest.approx(0.051), "frequency_hz": 1.2}
    r["measured_overshoot_rad"] = np.zeros(3)
    assert np.isnan(ecd.ringing_summary(r, "measured")["frequency_hz"])


@pytest.fixture(scope="module")
def result():
    return laas_logs.quick_result()


def test_split_and_the_calibration_lowers_the_fit_error(result):
    assert result.found and result.quick and result.search == laas_logs.QUICK
    assert result.calibration.starts == laas_logs.QUICK["starts"]
    assert [r["log"] for r in result.held_out.logs] == list(jd.VALIDATION_LOGS)
    assert [r["log"] for r in result.fit.logs] == list(jd.FIT_LOGS) == list(result.calibration.logs)
    assert {result.set_of(f) for f in jd.VALIDATION_LOGS} == {"held-out"}
    # one weight for every sample: the least-squares cost is the pooled fit error, which cannot rise from the start
    assert result.fit.pooled["rms_rad"] <= result.preset_fit.pooled["rms_rad"]
    # the baseline judged is the one fitted on the fit logs
    name = jd.VALIDATION_LOGS[0]
    tr = result.held_out.traces[name]
    c = _columns(name)
    p = np.column_stack((c["p1_bar"], c["p2_bar"])) * BAR
    k = next((i for i in range(1, 10) if np.any(p[i] != p[0])), 10)  # the first samples while the commands hold
    expect = result.calibration.baseline.simulate(c["t_s"], p, y0=float(np.mean(c["theta_rad"][:k])))
    np.testing.assert_allclose(tr["baseline"], expect, rtol=0, atol=1e-9)


def test_plateaus_and_pairs_equal_a_recomputation_from_the_files(result):
    traces = {**result.fit.traces, **result.held_out.traces}
    for k, name in enumerate(jd.LOG_FILES):
        t, theta = _theta(name)
        rows = laas_logs.plateau_rows(k)
        mine = result.plateaus["file"] == name
        assert list(result.plateaus["branch"][mine]) == ["vented", "up", "up", "down", "vented"]
        assert set(result.plateaus["set"][mine]) == {"fit" if name in jd.FIT_LOGS else "held-out"}
        for series, angle in (("measured", theta), ("model", traces[name]["model"]),
                              ("baseline", traces[name]["baseline"])):
            want = [_settled(t, angle, r) for r in rows]
            np.testing.assert_allclose(result.plateaus[f"{series}_rad"][mine], want, rtol=0, atol=1e-12)
            pair = result.pairs["file"] == name
            assert np.count_nonzero(pair) == 1  # plateau A on the way up (segment 1) and back (segment 3)
            assert result.pairs[f"{series}_gap_rad"][pair][0] == pytest.approx(want[3] - want[1], abs=1e-12)
    # the known twin's stiction leaves a gap the size of the data's, well above the noise
    assert np.all(np.abs(result.pairs["measured_gap_rad"]) > 5 * laas_logs.NOISE_RAD)


def test_ringing_table_has_every_step_between_pressurised_plateaus(result):
    r = result.ringing
    assert r["file"].size == 2 * len(jd.LOG_FILES)  # A -> B and B -> A in each log
    starts = [laas_logs.plateau_rows(0)[i][0] * laas_logs.DT for i in (2, 3)]
    assert r["t_step_s"][r["file"] == jd.LOG_FILES[0]] == pytest.approx(starts)
    assert list(r["direction"][r["file"] == jd.LOG_FILES[0]]) == [1.0, -1.0]
