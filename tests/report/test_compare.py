"""The controller comparison's report: its files, heat maps, markdown and a verdict read off the tables."""

import csv
import re
import struct

import numpy as np
import pyarrow.parquet as pq
import pytest

from mckibben.errors import ParameterError
from mckibben.report import compare as rc

from .compare_fixture import CONDITIONS, CONTENDERS, PLANTS, TASKS, fixture_study, small_study, with_values


@pytest.fixture(scope="module")
def study():
    return fixture_study()


@pytest.fixture(scope="module")
def written(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    return rc.write_compare(study, out), study


def _csv(path) -> dict:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return {k: [r[k] for r in rows] for k in rows[0]}


def _same_column(name, got, want) -> None:
    want = np.asarray(want)
    if want.dtype == bool:
        assert list(got) == [str(bool(v)) for v in want], name
    elif want.dtype.kind in "OU":
        assert list(got) == [str(v) for v in want], name
    elif want.dtype.kind == "i":
        assert [int(v) for v in got] == want.tolist(), name
    else:
        np.testing.assert_array_equal(np.array([float(v) for v in got]), want, err_msg=name)


def _verdict_text(study) -> str:
    return " ".join(rc.verdict(study))


def test_the_results_csv_round_trips_to_the_table(written):
    md, study = written
    got = _csv(md.parent / "compare.csv")
    assert list(got) == list(study.results)
    for name, want in study.results.items():
        _same_column(name, got[name], want)


def test_the_gains_csv_round_trips_to_the_table(written):
    md, study = written
    got = _csv(md.parent / "gains.csv")
    assert list(got) == list(study.gains)
    for name, want in study.gains.items():
        _same_column(name, got[name], want)


def test_the_parquet_file_holds_the_same_table_and_the_meta(written):
    md, study = written
    table = pq.read_table(md.parent / "compare.parquet")
    got = table.to_pydict()
    assert list(got) == list(study.results)
    for name, want in study.results.items():
        want = np.asarray(want)
        if want.dtype.kind in "OU" or want.dtype == bool:
            assert got[name] == want.tolist(), name
        else:
            np.testing.assert_array_equal(np.asarray(got[name], dtype=want.dtype), want, err_msg=name)
    assert b"study" in table.schema.metadata and b'"budget": 96' in table.schema.metadata[b"study"]


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def test_every_heat_map_and_step_overlay_is_a_png_of_plausible_size(written):
    md, study = written
    names = [f"heatmap_{m}" for m in rc.HEATMAP_MEASURES] + [f"steps_{p}" for p, _, _ in PLANTS]
    for stem in names:
        png = md.parent / f"{stem}.png"
        width, height = _png_size(png)
        assert 400 < width < 4000 and 200 < height < 3000, (stem, width, height)
        assert png.stat().st_size > 10_000, stem
        assert (md.parent / f"{stem}.csv").stat().st_size > 100, stem


def test_a_step_overlay_csv_holds_each_contenders_trace_in_si(written):
    md, study = written
    got = _csv(md.parent / "steps_joint.csv")
    for c in CONTENDERS:
        t, x, ref = study.overlays["joint"][c]
        mine = [i for i, name in enumerate(got["contender"]) if name == c]
        assert len(mine) == t.size
        np.testing.assert_allclose([float(got["x_rad"][i]) for i in mine], x, rtol=1e-8)
        np.testing.assert_allclose([float(got["x_ref_rad"][i]) for i in mine], ref, rtol=1e-8)
    assert "x_m" in _csv(md.parent / "steps_viscous.csv")


def test_the_markdown_names_every_contender_condition_and_plant_and_links_files_that_exist(written):
    md, study = written
    text = md.read_text()
    assert text.startswith("## Controller comparison")
    for name in (*CONTENDERS, *CONDITIONS, *(p for p, _, _ in PLANTS)):
        assert name in text, name
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert len(links) == len(rc.HEATMAP_MEASURES) + len(PLANTS)
    assert all((md.parent / link).exists() for link in links)
    assert " ".join(rc.verdict(study)) in text
    assert "no sleeve friction on the viscous plant" in text


def test_compare_lines_puts_the_prefix_before_each_figure(study):
    lines = rc.compare_lines(study, "compare/")
    figures = [ln for ln in lines if ln.startswith("![")]
    assert figures and all("](compare/" in ln for ln in figures)


def test_without_pyarrow_no_parquet_and_the_markdown_says_how_to_get_it(tmp_path, monkeypatch):
    monkeypatch.setattr(rc, "_has_pyarrow", lambda: False)
    md = rc.write_compare(small_study(), tmp_path)
    assert not (tmp_path / "compare.parquet").exists()
    assert "pip install 'mckibben[parquet]'" in md.read_text()
    assert (tmp_path / "compare.csv").exists()


# -- relative values and heat maps ----------------------------------------------------------------------------
def test_the_best_run_of_each_plant_task_and_condition_is_1_and_the_rest_its_ratio(study):
    rel = rc.relative_to_best(study, "score")
    r = study.results
    for p, _, _ in PLANTS:
        for task in ("steps", "load"):
            sel = (r["plant"] == p) & (r["task"] == task) & (r["condition"] == "nominal")
            scores = np.asarray(r["score"][sel], float)
            np.testing.assert_allclose(rel[sel], scores / scores.min(), rtol=1e-12)
    diverged = np.asarray(r["diverged"], bool)
    assert diverged.any() and np.all(np.isinf(rel[diverged]))
    assert np.all(np.isnan(rel[~np.asarray(r["applicable"], bool)]))


def test_a_contender_best_everywhere_has_a_heat_map_row_of_ones(study):
    best = with_values(study, "score", 1e-3, contender="smc")
    hm = rc.heatmap(best, "score")
    row = hm.values[hm.contenders.index("smc")]
    np.testing.assert_array_equal(row, np.ones(len(CONDITIONS)))
    others = np.delete(hm.values, hm.contenders.index("smc"), axis=0)
    assert np.all(others[np.isfinite(others)] > 100.0)


def test_a_best_of_zero_still_divides_and_a_measure_no_run_has_is_not_compared(study):
    zero = with_values(study, "steady_error", 0.0, contender="integral", task="steps")
    rel = rc.relative_to_best(zero, "steady_error")
    r = zero.results
    sel = (r["task"] == "steps") & (r["plant"] == "textile") & (r["condition"] == "nominal")
    mine = sel & (r["contender"] == "integral")
    assert rel[mine][0] == 1.0
    others = rel[sel & ~mine]
    assert np.all(np.isfinite(others)) and np.all(others > 1.0)
    tracking = sel  # a step task has no tracking error: nothing to compare
    assert np.all(np.isnan(rc.relative_to_best(zero, "tracking_rms")[tracking]))


def test_cells_where_no_run_applies_are_nan_grey_n_a_everywhere(study, tmp_path):
    none = with_values(study, "applicable", False, condition="noise")
    hm = rc.heatmap(none, "score")
    k = hm.conditions.index("noise")
    assert np.all(np.isnan(hm.values[:, k])) and np.all(hm.runs[:, k] == 0)
    air = rc.heatmap(study, "air_g")  # no pneumatic volume on the phenomenological plants
    assert np.all(air.runs <= sum(k != "muscle" for _, k, _ in PLANTS) * len(TASKS))
    md = rc.write_compare(with_values(none, "air_g", np.nan), tmp_path)
    robustness = md.read_text().split("### Robustness")[1].split("###")[0]
    rows = [ln.split(" | ") for ln in robustness.splitlines() if ln.startswith("| integral")]
    assert rows[0][1 + k] == "n/a"
    assert _csv(tmp_path / "heatmap_air_g.csv")["value"] == ["nan"] * len(CONTENDERS) * len(CONDITIONS)


def test_overshoot_is_a_raw_median_and_hunting_a_count(study):
    r = study.results
    hm = rc.heatmap(study, "overshoot_pct")
    i, k = hm.contenders.index("pi"), hm.conditions.index("nominal")
    sel = (r["contender"] == "pi") & (r["condition"] == "nominal") & np.asarray(r["applicable"], bool)
    assert hm.values[i, k] == np.nanmedian(np.asarray(r["overshoot_pct"][sel], float))
    hunt = rc.heatmap(study, "hunting_cycles")
    k = hunt.conditions.index("friction_x2")
    for i, c in enumerate(hunt.contenders):
        sel = (r["contender"] == c) & (r["condition"] == "friction_x2") & np.asarray(r["applicable"], bool)
        assert hunt.values[i, k] == np.sum(np.asarray(r["hunting"], bool)[sel])


def test_an_unknown_measure_or_a_missing_column_is_refused_by_name(study):
    with pytest.raises(ParameterError, match="`measure` must be one of"):
        rc.heatmap(study, "speed")
    broken = type(study)({k: v for k, v in study.results.items() if k != "iae"}, study.gains, study.overlays,
                         study.meta)
    with pytest.raises(ParameterError, match="missing iae"):
        rc.compare_lines(broken)


# -- the verdict ----------------------------------------------------------------------------------------------
def _nominal_ratio(study, plant: str) -> tuple[str, float]:
    """The best other contender on ``plant`` and the integral's ratio to it, computed here from the scores:
    the median over the plant's tasks of each contender's score over the task's best."""
    r = study.results
    nom = (r["plant"] == plant) & (r["condition"] == "nominal") & np.asarray(r["applicable"], bool)
    tasks = list(dict.fromkeys(r["task"][nom]))
    rel = {c: [] for c in CONTENDERS}
    for task in tasks:
        here = nom & (r["task"] == task)
        best = np.min(np.asarray(r["score"][here], float))
        for c in CONTENDERS:
            rel[c].append(float(r["score"][here & (r["contender"] == c)][0]) / best)
    med = {c: np.median(v) for c, v in rel.items()}
    other = min((c for c in CONTENDERS if c != "integral"), key=med.get)
    return other, med["integral"] / med[other]


def _losing_plants(text: str) -> set[str]:
    """The plants the nominal sentence names as the ends of the integral's losses."""
    return set(re.findall(r"\((\S+), behind \w+\)", text))


def test_the_verdict_names_where_the_integral_wins_and_loses_and_by_how_much(study):
    text = _verdict_text(study)
    good, bad = [], []
    for p, _, _ in PLANTS:
        other, ratio = _nominal_ratio(study, p)
        if ratio > 1.0 + rc.TOLERANCE:
            bad.append((ratio, p, other))
        else:
            good.append(p)
            assert f"{p} ({ratio:.2f}x {other})" in text
    assert f"on {len(good)} of {len(PLANTS)} plants" in text
    assert bad
    for ratio, p, other in (min(bad), max(bad)):
        assert f"{ratio:.2f}x ({(ratio - 1) * 100:+.0f} %) ({p}, behind {other})" in text
    assert _losing_plants(text) == {min(bad)[1], max(bad)[1]}


def test_changing_the_table_changes_the_verdict(study):
    before = _verdict_text(study)
    assert "textile" in _losing_plants(before) and "viscous" not in _losing_plants(before)
    r = study.results
    nominal_textile = (r["plant"] == "textile") & (r["condition"] == "nominal") & (r["contender"] == "integral")
    fixed = with_values(study, "score", np.asarray(r["score"], float)[nominal_textile] * 0.5,
                        plant="textile", condition="nominal", contender="integral")
    worse = with_values(fixed, "score", 50.0, plant="viscous", condition="nominal", contender="integral")
    after = _verdict_text(worse)
    assert after != before
    assert _losing_plants(after) == {"viscous"}
    other, ratio = _nominal_ratio(worse, "viscous")
    assert f"{ratio:.2f}x ({(ratio - 1) * 100:+.0f} %) (viscous, behind {other})" in after


def test_the_hunting_sentence_counts_the_runs_of_the_p_and_d_contenders(study):
    text = _verdict_text(study)
    r = study.results
    ok = np.asarray(r["applicable"], bool)
    hunt = np.asarray(r["hunting"], bool) & ok
    for c in CONTENDERS:
        assert f"{c} {int(np.sum(hunt & (r['contender'] == c)))} of {int(np.sum(ok & (r['contender'] == c)))}" in text
    n = {c: int(np.sum(hunt & (r["contender"] == c) & (r["condition"] == "friction_x2"))) for c in ("pi", "pid")}
    assert min(n.values()) > 0 and f"under friction_x2 (pi {n['pi']}, pid {n['pid']}" in text
    calm = with_values(study, "hunting", False)
    assert "No run hunted" in _verdict_text(calm) and "friction_x2 (pi" not in _verdict_text(calm)
    own = with_values(calm, "hunting", True, contender="integral", condition="noise", task="steps")
    k = int(np.sum(np.asarray(own.results["hunting"], bool) & ok))
    assert f"integral {k} of" in _verdict_text(own) and "hunt most" not in _verdict_text(own)


def test_the_divergence_and_tracking_sentences_follow_the_table(study):
    r = study.results
    n = int(np.sum(np.asarray(r["diverged"], bool)))
    assert f"Runs diverged: pid in {n} (period_100ms: {n}); the integral action in none." in _verdict_text(study)
    assert "it grows with the frequency" in _verdict_text(study)
    steady = with_values(with_values(study, "diverged", False), "score", 1.0, condition="period_100ms")
    flat = with_values(steady, "tracking_rms", 1e-3, task=("sine_0.1Hz", "sine_0.2Hz", "sine_0.5Hz", "sine_1Hz"))
    text = _verdict_text(flat)
    assert "No run diverged." in text
    assert "within 10 % at every frequency" in text and "grows with the frequency" not in text


def test_without_the_integral_contender_the_verdict_says_so(study):
    keep = study.results["contender"] != "integral"
    other = type(study)({k: np.asarray(v)[keep] for k, v in study.results.items()}, study.gains, study.overlays,
                        {**study.meta, "contenders": CONTENDERS[1:]})
    assert rc.verdict(other) == ["No contender is the integral action ('integral'): the study says nothing about it."]


def test_the_method_states_the_budget_and_the_tunings_that_did_not_spend_it(study):
    lines = rc.compare_lines(study)
    assert any("budget of 96 simulations (seed 0)" in ln for ln in lines)
    assert any("every contender used its full budget" in ln for ln in lines)
    gains = {k: np.array(v, copy=True) for k, v in study.gains.items()}
    gains["simulations"][0] = 40
    gains["note"][0] = "stopped: no admissible gain left"
    short = type(study)(study.results, gains, study.overlays, study.meta)
    text = "\n".join(rc.compare_lines(short))
    assert f"{gains['contender'][0]} on {gains['plant'][0]}: 40 of 96 (stopped: no admissible gain left)" in text


def test_the_csv_keeps_the_studys_column_order_and_extra_columns(tmp_path):
    study = small_study()
    names = list(study.results)[::-1]
    res = {n: study.results[n] for n in names}
    res["seed_offset"] = np.arange(study.results["plant"].size)
    other = type(study)(res, study.gains, study.overlays, study.meta)
    rc.write_compare(other, tmp_path)
    got = _csv(tmp_path / "compare.csv")
    assert list(got) == [*names, "seed_offset"]
    _same_column("seed_offset", got["seed_offset"], res["seed_offset"])


def test_the_paper_vs_ours_row_follows_the_nominal_scores(study):
    row = rc.claim_row(study)
    within = [p for p, _, _ in PLANTS if _nominal_ratio(study, p)[1] <= 1.0 + rc.TOLERANCE]
    assert f"on {len(within)}," in row.ours and row.figure.startswith("Section 2.3")
    r = study.results
    n = int(np.sum(np.asarray(r["hunting"], bool) & np.asarray(r["applicable"], bool) & (r["contender"] == "pi")))
    assert f"pi {n}/" in row.ours
    worse = with_values(study, "score", 1e3, condition="nominal", contender="integral")
    assert "on 0," in rc.claim_row(worse).ours and rc.claim_row(worse).verdict == "differs"
    counts = [int(n) for n in re.findall(r"on (\d+) plant\(s\)", rc.claim_row(worse).why)]
    assert sum(counts) == len(PLANTS)  # every plant has a contender ahead of the integral action


def test_compare_section_writes_the_files_under_compare(tmp_path, monkeypatch):
    import mckibben.experiments.compare as ec

    study = small_study()
    seen = {}

    def fake(progress=None, **settings):
        seen.update(settings)
        progress(1, 1, "done")
        return study

    monkeypatch.setattr(ec, "run_study", fake)
    lines, rows = rc.compare_section(tmp_path, None, budget=8)
    assert seen == {"budget": 8} and lines[0] == "## Controller comparison" and len(rows) == 1
    assert (tmp_path / "compare" / "compare.md").exists() and (tmp_path / "compare" / "heatmap_score.png").exists()
    assert any("](compare/heatmap_score.png)" in line for line in lines)


def test_the_robustness_sentence_measures_against_the_nominal_standing(study):
    """Making the integral action 3x worse under one condition makes that condition the sentence's upper end."""
    text = _verdict_text(study)
    assert "Against its nominal standing on the same plants" in text
    r = study.results
    sel = (r["condition"] == "noise") & (r["contender"] == "integral")
    worse = with_values(study, "score", np.asarray(r["score"], float)[sel] * 3.0, condition="noise",
                        contender="integral")
    after = _verdict_text(worse)
    m = re.search(r"to ([0-9.]+)x \((\w+), against", after)
    assert m and m.group(2) == "noise" and float(m.group(1)) > 2.0
