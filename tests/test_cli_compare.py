"""`mckibben compare`: parses, calls the study with what was given, writes the report's files, prints the verdict.

The study itself (``mckibben.experiments.compare``) is replaced by a fake module that records its arguments and
returns the small synthetic study of ``tests/report/compare_fixture.py``: these tests are about the command only.
"""

import json
import sys
import types

import pytest

from mckibben.cli import main
from mckibben.errors import ParameterError
from mckibben.report.compare import verdict
from tests.report.compare_fixture import small_study


@pytest.fixture
def fake(monkeypatch):
    """The fake study module; ``calls`` holds the keyword arguments of each run_study call."""
    mod = types.ModuleType("mckibben.experiments.compare")
    mod.calls = []

    def run_study(**kwargs):
        mod.calls.append(kwargs)
        for name in kwargs.get("plants") or ():
            if name not in ("viscous", "textile", "rayon_1kg", "joint"):
                raise ParameterError(f"`plants` must be among 'viscous', 'textile', 'rayon_1kg', 'joint'; got {name!r}")
        if kwargs.get("progress") is not None:
            for done in range(3):
                kwargs["progress"](done + 1, 3, f"stage {done}")
        return small_study()

    mod.run_study = run_study
    monkeypatch.setitem(sys.modules, "mckibben.experiments.compare", mod)
    return mod


def test_every_flag_reaches_the_study_and_json_reports_the_run(fake, tmp_path, capsys):
    argv = ["compare", "--out", str(tmp_path / "cmp"), "--budget", "8", "--seed", "3", "--plants", "viscous, joint",
            "--contenders", "integral,pi", "--tasks", "steps", "--conditions", "nominal,noise", "--policy", "w.npz",
            "--quick", "--json", "--no-progress"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (call,) = fake.calls
    assert call == {"plants": ("viscous", "joint"), "contenders": ("integral", "pi"), "tasks": ("steps",),
                    "conditions": ("nominal", "noise"), "budget": 8, "seed": 3, "policy": "w.npz", "quick": True,
                    "progress": None}
    study = small_study()
    assert out == {"out": str(tmp_path / "cmp"), "simulations": study.meta["simulations"],
                   "elapsed_s": study.meta["elapsed_s"], "verdict": verdict(study)}
    for name in ("compare.md", "compare.csv", "gains.csv", "heatmap_score.png", "steps_joint.png"):
        assert (tmp_path / "cmp" / name).exists(), name


def test_flags_left_out_leave_the_studys_defaults(fake, tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path), "--no-progress"]) == 0
    (call,) = fake.calls
    assert call == {"plants": None, "contenders": None, "tasks": None, "conditions": None, "quick": False,
                    "progress": None}
    text = capsys.readouterr().out
    assert text.splitlines()[:-1] == verdict(small_study())
    assert text.splitlines()[-1].startswith(f"wrote {tmp_path / 'compare.md'}")


def test_progress_goes_to_stderr_unless_switched_off(fake, tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    assert "compare" in captured.err and "stage 2" in captured.err
    json.loads(captured.out)  # stdout is the JSON object alone
    assert main(["compare", "--out", str(tmp_path), "--json", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def test_a_name_the_study_refuses_is_one_line_and_exit_2(fake, tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path), "--plants", "viscous,granite", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "`plants` must be among" in err and "'granite'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "compare.md").exists()


def test_an_output_folder_that_is_a_file_is_refused(fake, tmp_path, capsys):
    afile = tmp_path / "afile.txt"
    afile.write_text("x")
    assert main(["compare", "--out", str(afile), "--no-progress"]) == 2
    assert "`out_dir` must be a folder" in capsys.readouterr().err


def test_out_is_required(capsys):
    assert main(["compare"]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_small_real_study_runs_end_to_end(tmp_path, capsys):
    """The real study (no fake): one plant, two contenders, the smallest budget; its files and JSON."""
    out = tmp_path / "cmp"
    rc = main(["compare", "--out", str(out), "--plants", "textile", "--contenders", "integral,pi", "--tasks",
               "steps", "--conditions", "nominal,noise", "--budget", "8", "--json", "--no-progress"])
    assert rc == 0
    got = json.loads(capsys.readouterr().out)
    assert got["simulations"] == 2 * 8 + 2 * 2 and got["verdict"]
    text = (out / "compare.md").read_text()
    assert "## Controller comparison" in text and "noise" in text
    assert (out / "compare.csv").read_text().count("\n") == 1 + 2 * 2
