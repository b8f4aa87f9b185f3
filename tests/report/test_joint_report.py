"""The report's "Antagonistic joint" section: figures with their data, tables, markdown, the reproduce hook."""

import csv
import importlib
import math
import re

import numpy as np
import pytest

from mckibben.analysis.joint_stability import ki_max_closed_form
from mckibben.errors import ParameterError
from mckibben.experiments import joint as ej
from mckibben.report import joint as rj
from mckibben.report.paper import NO_DATA

rep = importlib.import_module("mckibben.report.reproduce")


@pytest.fixture(scope="module")
def section(tmp_path_factory):
    """The whole section, run once (under 10 s): its folder, lines, verdicts and the figures drawn."""
    out = tmp_path_factory.mktemp("joint")
    drawn = []
    real = rj._save_with_data

    def spy(fig, columns, path):
        drawn.append(fig)
        return real(fig, columns, path)

    mp = pytest.MonkeyPatch()
    mp.setattr(rj, "_save_with_data", spy)
    try:
        lines, verdicts = rj.joint_section(out)
    finally:
        mp.undo()
    return out, lines, verdicts, drawn


def _rows(path):
    with path.open() as fh:
        return list(csv.reader(fh))


def test_every_scenario_writes_a_figure_its_data_and_its_table(section):
    out = section[0]
    for stem in rj.JOINT_STEMS:
        assert (out / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
        for name in (f"{stem}.csv", f"{stem}_table.csv"):
            rows = _rows(out / name)
            assert len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows), name
    assert "theta_rad" in _rows(out / "joint_steps.csv")[0]
    assert _rows(out / "joint_stiffness_table.csv")[0][:6] == [
        "p0_bar", "rest_rad", "torque_max_Nm", "friction_torque_Nm", "closed_form_Nm_per_rad", "open_loop_Nm_per_rad"]
    assert len(_rows(out / "joint_stiffness_table.csv")) == 1 + len(ej.P0_FRACTIONS)
    steps = _rows(out / "joint_steps_table.csv")
    assert len(steps) == 1 + 2 * len(ej.STEP_SIZES_RAD) * len(ej.JOINT_LOADS) * len(ej.STEP_PRESETS)
    assert {r[0] for r in steps[1:]} == set(ej.STEP_PRESETS)
    assert len(_rows(out / "joint_sines_table.csv")) == 1 + len(ej.SINE_FREQUENCIES)
    assert len(_rows(out / "joint_stability_map.csv")) == 1 + len(ej.MAP_P0_FRACTIONS) * len(ej.MAP_LOADS_KG)
    assert len(_rows(out / "joint_stability_map_table.csv")) == 2


def test_every_figure_says_it_is_not_the_papers_and_labels_its_axes(section):
    drawn = section[3]
    assert len(drawn) == len(rj.JOINT_STEMS)
    for fig in drawn:
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        assert titles and all("not a figure of the paper" in t for t in titles)
        for ax in fig.axes:
            assert ax.get_ylabel()
            assert ax.get_xlabel() or any(o.get_xlabel() for o in fig.axes if o is not ax)


def test_the_stiffness_table_holds_the_measured_numbers_the_markdown_prints(section):
    out, lines, _, _ = section
    text = "\n".join(lines)
    rows = _rows(out / "joint_stiffness_table.csv")
    head = rows[0]
    for r in rows[1:]:
        closed = float(r[head.index("closed_form_Nm_per_rad")])
        opened = float(r[head.index("open_loop_Nm_per_rad")])
        assert abs(opened / closed - 1.0) < 0.05
        assert f"| {float(r[0]):g} | " in text and f"{opened:.3f}" in text


def _table(path) -> list[dict]:
    rows = _rows(path)
    return [dict(zip(rows[0], r)) for r in rows[1:]]


def test_the_map_holds_the_closed_form_bound_of_each_point_and_rises_with_p0(section):
    out = section[0]
    (nominal,) = _table(out / "joint_stability_map_table.csv")
    theta = float(nominal["theta_rad"])
    cells = _table(out / "joint_stability_map.csv")
    plant = ej.joint_twin()
    for cell in cells[:: max(1, len(cells) // 6)]:
        p = ej.joint_twin(float(cell["p0_bar"]), float(cell["load_kg"]))
        value = float(cell["ki_max_closed_form_bar_per_rad_s"])
        if math.isnan(value):  # not holdable there with unclipped pressures: the point must say so
            with pytest.raises(ParameterError):
                ki_max_closed_form(p, theta)
        else:
            assert value == pytest.approx(ki_max_closed_form(p, theta) / 1e5, rel=1e-7)
    # co-contraction stiffens the joint (S = 2 K2 P0 + ...), and the bound grows with the stiffness
    no_load = [float(c["ki_max_linear_bar_per_rad_s"]) for c in cells if float(c["load_kg"]) == 0.0]
    held = np.array([v for v in no_load if not math.isnan(v)])
    assert held.size >= 3 and np.all(np.diff(held) > 0.0)
    assert float(nominal["p0_bar"]) == pytest.approx(plant.p0 / 1e5)


def test_the_map_says_where_a_muscle_is_slack(section):
    out, lines, _, _ = section
    text = "\n".join(lines)
    (nominal,) = _table(out / "joint_stability_map_table.csv")
    theta = float(nominal["theta_rad"])
    cells = _table(out / "joint_stability_map.csv")
    slack = 0
    for cell in cells:
        p = ej.joint_twin(float(cell["p0_bar"]), float(cell["load_kg"]))
        try:
            _, u = p.equilibrium_start(theta)
            pressures = p.pressures(u)
        except ParameterError:
            pressures = (0.0, 0.0)
        both = all(p.joint.pressure_threshold < x < p.p_max for x in pressures)
        assert cell["both_pulling"] == str(both)
        slack += (not both) and not math.isnan(float(cell["ki_max_linear_bar_per_rad_s"]))
    assert (f"In {slack} cell(s) (marked x) one muscle is held below its threshold" in text) == (slack > 0)


def test_the_gain_in_use_lies_below_both_bounds_and_the_text_says_by_how_much(section):
    out, lines, _, _ = section
    text = "\n".join(lines)
    (row,) = _table(out / "joint_stability_map_table.csv")
    k, lin, closed = (float(row[c]) for c in ("k_bar_per_rad_s", "ki_max_linear_bar_per_rad_s",
                                              "ki_max_closed_form_bar_per_rad_s"))
    # its steps settle without overshoot (the steps table), so it must be a stable gain
    assert 0.0 < k < lin and k < closed
    assert float(row["margin_linear"]) == pytest.approx(lin / k, rel=1e-7)
    assert f"a margin of {lin / k:.2f}x" in text and f"linear bound {lin:.2f}" in text
    steps = _table(out / "joint_steps_table.csv")
    assert all(r["settled"] == "True" for r in steps if r["preset"] == ej.DEFAULT_PRESET)


def test_the_section_states_that_the_paper_has_no_joint_data(section):
    _, lines, verdicts, _ = section
    text = "\n".join(lines)
    assert text.startswith("## Antagonistic joint")
    assert "no joint experiment and no joint number" in text and "### What is modelled and what is assumed" in text
    for stem in rj.JOINT_STEMS:
        assert f"({stem}.png)" in text and f"`{stem}_table.csv`" in text
    k = re.search(r"k_I = ([0-9.]+) bar/\(rad s\)", text)
    assert k and float(k.group(1)) > 0.0
    assert len(verdicts) == 1 and verdicts[0].verdict == NO_DATA


def test_reproduce_adds_the_joint_section_then_the_comparison(tmp_path, monkeypatch):
    monkeypatch.setattr(rep, "_fig1_panels", lambda out, bar: [])
    monkeypatch.setattr(rep, "fig1_verdicts", lambda panels: [])
    monkeypatch.setattr(rep, "_stability_section", lambda out, bar: (["## Section 2.3", ""], True, None))
    monkeypatch.setattr(rep, "_twin_section", lambda out, bar: ["## Section 3 twin", ""])
    monkeypatch.setattr(rep, "experiments_section", lambda out, bar: (["## Section 3", ""], []))
    monkeypatch.setattr(rep, "static_verdicts", lambda numbers, claims: [])
    monkeypatch.setattr(rep, "joint_section", lambda out, bar: (["## Antagonistic joint", ""], [
        rj.Verdict("joint", "Conclusion", "announced", "ours", NO_DATA, "no data")]))
    # The real-data sections read shared/data when it is there (as on CI): stubbed, so the order is what is tested.
    monkeypatch.setattr(rep, "real_data_section", lambda out: (["## LAAS elbow logs", ""], []))
    monkeypatch.setattr(rep, "calibration_section", lambda out, **kw: (["## Calibrated on real data", ""], [
        rj.Verdict("calibrated", "Conclusion", "claimed", "ours", NO_DATA, "no data")]))
    monkeypatch.setattr(rep, "compare_section", lambda out, bar, **kw: (["## Controller comparison", ""], [
        rj.Verdict("integral", "Conclusion", "claimed", "ours", NO_DATA, "measured")]))
    text = rep.reproduce(tmp_path, progress=False).read_text()
    assert (text.index("## Section 3\n") < text.index("## Antagonistic joint") < text.index("## LAAS elbow logs")
            < text.index("## Calibrated on real data") < text.index("## Controller comparison"))
    rows = _rows(tmp_path / "paper_vs_ours.csv")
    assert [r[0] for r in rows[-3:]] == ["joint", "calibrated", "integral"] and rows[-3][4] == NO_DATA
    assert "joint" in rep._Progress.SECTIONS
