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

    monkeypatch.setattr(rep, "_stability_section", stability)
    monkeypatch.setattr(rep, "_twin_section", twin)
    monkeypatch.setattr(rep, "experiments_section", experiments)
    monkeypatch.setattr(rep, "static_verdicts", lambda numbers, claims: [])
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
