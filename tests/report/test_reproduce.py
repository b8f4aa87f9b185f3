"""``reproduce``: its progress bar ends at its total, whatever the sections report."""

import csv
import importlib
import re

import pytest

rep = importlib.import_module("mckibben.report.reproduce")  # the module (the package exports the function)


def test_progress_ends_at_the_total_when_sections_under_and_over_report():
    bar = rep._Progress(enabled=False)
    seen = []
    for name, reported in zip(bar.SECTIONS, (0, 7, 1, 2)):  # none, too many, too few, too few at the end
        bar.section(name)
        seen.append(bar.n)
        for _ in range(reported):
            bar.update()
            seen.append(bar.n)
    bar.close()
    seen.append(bar.n)
    assert bar.n == bar.total == sum(bar.SECTIONS.values())
    assert seen == sorted(seen)  # never backwards
    # a section never runs into the next one's share
    assert max(seen[:9]) == bar.SECTIONS["fig1"] + bar.SECTIONS["stability"]


def test_reproduce_bar_reaches_100_percent(tmp_path, monkeypatch, capsys):
    """The sections are replaced by stand-ins that report fewer steps than their share, as the real
    ones did when the bar stopped at 13/14."""

    def stability(out, bar):
        bar.update()
        return ["## Section 2.3", ""], True, None

    def twin(out, bar):
        return ["## Section 3 twin", ""]

    def experiments(out, bar):
        bar.update()
        bar.update()
        return ["## Section 3", ""], []

    def joint(out, bar):
        bar.update()
        return ["## The antagonistic joint", ""], []

    monkeypatch.setattr(rep, "_stability_section", stability)
    monkeypatch.setattr(rep, "_twin_section", twin)
    monkeypatch.setattr(rep, "experiments_section", experiments)
    monkeypatch.setattr(rep, "joint_section", joint)  # the real sections: tests/test_cli.py's reproduce
    monkeypatch.setattr(rep, "real_data_section", lambda out: ([], []))
    monkeypatch.setattr(rep, "static_verdicts", lambda numbers, claims: [])
    monkeypatch.setattr(rep, "compare_section", lambda out, bar, **kw: (["## Controller comparison", ""], []))
    monkeypatch.setattr(rep, "calibration_section", lambda out, **kw: (["## Calibrated on real data", ""], []))
    report = rep.reproduce(tmp_path, progress=True)
    assert report.read_text().startswith("# mckibben reproduction report")
    err = capsys.readouterr().err
    total = sum(rep._Progress.SECTIONS.values())
    final = re.findall(r"(\d+)/(\d+)", err)[-1]
    assert final == (str(total), str(total)) and "100%" in err


@pytest.mark.parametrize("name", ["fig1a", "fig1b", "fig1c", "fig1d"])
def test_every_fig1_panel_gets_its_csv(tmp_path, name):
    from mckibben.experiments import fig1

    panel = getattr(fig1, name)(**({} if name == "fig1c" else {"t_end": 0.5}))
    rep._write_panel_csv(panel, tmp_path / f"{name}.csv")
    with (tmp_path / f"{name}.csv").open(newline="") as fh:
        head = next(csv.reader(fh))
    if name == "fig1c":
        assert head == ["speed_mps", "friction_over_fmax"]
    else:
        assert head == ["t_s"] + [f"x_m[{c.label}]" for c in panel.curves]


def _step_metrics(**kw):
    from mckibben.analysis.metrics import StepMetrics

    base = dict(final_x_m=0.0698, max_x_m=0.071, overshoot_pct=1.234, t95_s=None, steady_state_error_m=2e-4,
                tracking_error_min_m=0.0, tracking_error_max_m=0.07, saturated=True, limit_contact=False,
                settled=False, stick_slip_transitions=3, diverged=False)
    return StepMetrics(**(base | kw))


def test_metrics_table_row_per_curve():
    from types import SimpleNamespace as NS

    panel = NS(curves=[NS(label="k_I = 10", metrics=_step_metrics()),
                       NS(label="k_I = 20", metrics=_step_metrics(t95_s=1.5, saturated=False))])
    lines = rep._metrics_table(panel)
    assert len(lines) == 4
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    assert cells[0] == ["k_I = 10", "6.980", "1.23", "not settled", "0.200", "yes", "no", "3"]
    assert cells[1][3] == "1.500" and cells[1][5] == "no"


def _bound_row(load_ratio, *, sim=None, paper=363.0, lin=300.0):
    from mckibben.experiments.stability import BoundRow

    return BoundRow("viscous", load_ratio, 0.07, paper, paper, lin, sim)


def test_bound_table_lines_pair_the_lag_and_no_lag_rows():
    from types import SimpleNamespace as NS

    fail = NS(reason="diverged", max_x_m=0.0995, stick_slip_transitions=0)
    lag = [_bound_row(0.1, sim=NS(ki_max=330.0, first_failure=fail)),
           _bound_row(0.2, sim=NS(ki_max=270.0, first_failure=None))]
    nolag = [_bound_row(0.1, sim=NS(ki_max=360.0), lin=363.0), _bound_row(0.2, lin=400.0)]
    lines = rep._bound_table_lines(lag, nolag, "17")
    assert lines[0].startswith("| r_M | paper Eq. (17) |") and len(lines) == 4
    first = [c.strip() for c in lines[2].strip("|").split("|")]
    assert first == ["0.1", "363.0", "363.0", "360.0", "300.0", "330.0", "+10.0 %",
                     "diverged; max x 9.95 cm; 0 stick-slip switches"]
    second = [c.strip() for c in lines[3].strip("|").split("|")]
    assert second[3] == "-" and second[6] == f"{(270.0 / 300.0 - 1) * 100:+.1f} %" and second[7] == "-"


def test_map_and_verdict_csvs(tmp_path):
    from types import SimpleNamespace as NS

    from mckibben.report.paper import Verdict

    sim = NS(ki_max=12.5, non_monotone=True)
    m = NS(friction="textile", lag=0.05, versus_load=[_bound_row(0.1, sim=sim)], versus_xd=[_bound_row(0.3)])
    rep._write_map_csv([m], tmp_path / "map.csv")
    with (tmp_path / "map.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["sweep"], r["load_ratio"]) for r in rows] == [("load", "0.1"), ("x_d", "0.3")]
    assert rows[0]["ki_simulated_per_m_s"] == "12.5" and rows[0]["simulated_non_monotone"] == "1"
    assert rows[1]["ki_simulated_per_m_s"] == "" and rows[1]["friction"] == "textile" and rows[1]["lag_s"] == "0.05"
    verdicts = [Verdict("c", "Fig. 1a", "p", "o", "differs", "why"), Verdict("d", "Fig. 2", "p", "o", "reproduced")]
    rep._write_verdicts_csv(verdicts, tmp_path / "verdicts.csv")
    with (tmp_path / "verdicts.csv").open(newline="") as fh:
        back = list(csv.DictReader(fh))
    assert [tuple(r.values()) for r in back] == [("c", "Fig. 1a", "p", "o", "differs", "why"),
                                                 ("d", "Fig. 2", "p", "o", "reproduced", "")]
