import json

import pytest

from mckibben.cli import main

REQUIRED = {"final_x_m", "max_x_m", "overshoot_pct", "t95_s", "steady_state_error_m",
            "saturated", "limit_contact", "stick_slip_transitions"}


def test_simulate_json(capsys):
    assert main(["simulate", "--friction", "textile", "--ki", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert REQUIRED <= set(out)
    assert abs(out["final_x_m"] - 0.07) < 2e-4
    assert out["stick_slip_transitions"] >= 1


def test_simulate_every_flag(tmp_path, capsys):
    argv = ["simulate", "--friction", "textile", "--ki", "8", "--xd", "0.06", "--xmax", "0.1",
            "--load-ratio", "0.12", "--mass-ratio", "0.04",
            "--fs-ratio", "0.05", "--fk-ratio", "0.5", "--vk", "0.1", "--lag", "0.02",
            "--lag-on", "reference", "--t-end", "4", "--dt", "0.002", "--json",
            "--csv", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "r.png")]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert REQUIRED <= set(out)
    assert (tmp_path / "r.csv").stat().st_size > 1000
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


BAD_MODEL_INPUT = [
    (["--xd", "0.12"], "`x_d` must lie in (0, 0.1) m; got 0.12"),
    (["--ki", "-1"], "`k_i` must be > 0"),
    (["--lag", "-0.1"], "`lag` must be >= 0 s; got -0.1"),
    (["--mass-ratio", "nan"], "`mass_ratio` must be a finite real number; got nan"),
]


def _one_line_exit_2(argv, msg, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv, msg",
    BAD_MODEL_INPUT + [
        (["--dt", "20"], "`dt` must be <= t_end = 10 s; got 20"),
        (["--reference", "wobble"], "`reference` must look like"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, msg, capsys):
    _one_line_exit_2(["simulate", *argv], msg, capsys)


def test_argparse_rejects_non_numbers_with_exit_2(capsys):
    _one_line_exit_2(["simulate", "--ki", "abc"], "argument --ki: invalid float value: 'abc'", capsys)


def test_reproduce_writes_figures_and_report(tmp_path, capsys, monkeypatch, quick_study):
    # `--compare quick` asks for the quick study; the session's (tests/conftest.py) stands in for a second one.
    # The calibration on the LAAS logs costs ~20 s even quick: its own tests cover the section.
    asked = []
    monkeypatch.setattr("mckibben.experiments.compare.run_study", lambda **kw: asked.append(kw) or quick_study)
    assert main(["reproduce", "--out", str(tmp_path), "--no-progress", "--compare", "quick",
                 "--calibration", "none"]) == 0
    assert len(asked) == 1 and asked[0]["quick"] is True and callable(asked[0]["progress"])
    assert set(asked[0]) == {"quick", "progress"}  # the quick study's own plants, contenders, tasks, conditions
    for name in ("fig1a", "fig1b", "fig1c", "fig1d"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (tmp_path / f"{name}.csv").stat().st_size > 100
    report = (tmp_path / "report.md").read_text()
    assert report.count("| curve |") == 3
    assert "k_I = 10" in report
    assert "stability_map.png" in report and "Section 2.3" in report
    assert "## Controller comparison" in report and "A quick study" in report
    assert (tmp_path / "compare" / "compare.csv").stat().st_size > 1000
    from mckibben.report.figures import PAPER_FIGURES

    # every figure is one of the table's, named after the paper's figure, with its data beside it; the
    # real-data figures of the joint come only where the LAAS elbow's logs are found
    from mckibben.errors import DataError
    from mckibben.experiments.joint_data import data_dir
    from mckibben.report.joint_data import DYNAMICS_FIGURE, STATIC_MAP_FIGURE

    try:
        data_dir()
        data_figures = [STATIC_MAP_FIGURE.stem, DYNAMICS_FIGURE.stem]
    except DataError:
        data_figures = []
    assert sorted(p.stem for p in tmp_path.glob("*.png")) == sorted([f.stem for f in PAPER_FIGURES] + data_figures)
    for f in PAPER_FIGURES:
        assert (tmp_path / f"{f.stem}.png").read_bytes()[:4] == b"\x89PNG"
        assert (tmp_path / f"{f.stem}.csv").stat().st_size > 100
    assert "## Paper vs ours" in report and report.count("| reproduced |") >= 8
    header = None  # every row of a markdown table has its header's cells: no stray '|' inside a cell
    for line in report.splitlines():
        header = (header or line.count("|")) if line.startswith("|") else None
        assert header is None or line.count("|") == header, line
    html = (tmp_path / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and "<table>" in html
    assert html.count('src="data:image/png;base64,') >= 20 and 'src="fig' not in html
    rows = (tmp_path / "stability_map.csv").read_text().splitlines()
    assert rows[0].startswith("friction,sweep,load_ratio,x_d_m")
    assert len(rows) > 40


STABILITY_KEYS = {"ki_max_eq17", "ki_lim_eq18", "ki_max_linear", "ki_max_simulated", "poles"}


def test_stability_json(capsys):
    assert main(["stability", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert STABILITY_KEYS <= set(out)
    assert round(out["ki_max_eq17"]) == 363 and round(out["ki_lim_eq18"], 1) == 24.5
    assert "ki_max_eq21" not in out and "ki_lim_eq22" not in out  # textile bounds: not for viscous damping
    assert out["ki_max_simulated"] is None
    assert out["ki_max_linear_no_lag"] == pytest.approx(out["ki_max_eq17"], rel=1e-9)
    assert out["ki_max_linear"] < 0.7 * out["ki_max_eq17"]  # the lag T = 0.05 s
    assert len(out["poles"]) == 4 and all(len(p) == 2 and p[0] < 0 for p in out["poles"])


def test_stability_simulate_textile_sampled(capsys):
    argv = ["stability", "--friction", "textile", "--lag", "0", "--period", "0.01", "--dt", "0.01",
            "--ki", "20", "--t-end", "30", "--simulate", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["poles_domain"] == "z" and len(out["poles"]) == 3
    assert all(abs(complex(*p)) < 1 for p in out["poles"])
    assert 0 < out["ki_max_simulated"] < out["ki_max_linear"]
    assert out["simulated"]["first_failure"]["settled"] is False


def test_stability_text_output(capsys):
    assert main(["stability", "--ki", "400", "--lag", "0"]) == 0
    text = capsys.readouterr().out
    assert "stable_linear                False" in text


@pytest.mark.parametrize(
    "argv, msg",
    BAD_MODEL_INPUT + [
        (["--xd", "0.095"], "cannot be held with 0 < u < 1"),
        (["--reference", "step:0.05"], "unrecognized arguments: --reference step:0.05"),
        (["--simulate", "--band", "0"], "`band` must lie in (0, 1); got 0"),
        (["--simulate", "--band", "2"], "`band` must lie in (0, 1); got 2"),
    ],
)
def test_stability_bad_input_is_one_line_exit_2(argv, msg, capsys):
    _one_line_exit_2(["stability", *argv], msg, capsys)


def test_muscle_json(capsys):
    assert main(["muscle", "--preset", "rayon", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["f_max_5bar_N"] / 1050 - 1) < 0.1
    assert 0.3 <= out["max_contraction"] <= 0.4
    assert out["k_i_bar_per_m_s"] > 0


def test_muscle_file_errors_are_one_line(tmp_path, capsys):
    f = tmp_path / "m.toml"
    f.write_text("[muscle]\nlength_m = 0.3\nradius_m = -0.01\nbraid_angle_deg = 20\n"
                 "[friction]\nfs_5bar_N = 1\nfk_over_fs = 3\nvk_m_per_s = 0.1\n")
    _one_line_exit_2(["muscle", "--file", str(f)], "`[muscle] radius_m` must be > 0 m", capsys)
    f.write_text(f.read_text().replace("-0.01", "0.01"))
    assert main(["muscle", "--file", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "m"


def test_simulate_twin(capsys):
    argv = ["simulate", "--plant", "twin", "--preset", "rayon", "--load-kg", "5",
            "--reference", "step:0.02:0.09:8", "--t-end", "20", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plant"] == "twin" and out["preset"] == "rayon" and out["settled"]
    assert abs(out["final_x_m"] - 0.09) < 5e-4
    assert out["overshoot_pct"] < 2 and 0.5 < out["t95_s"] < 5  # measured from the step at 8 s
    assert 0 < out["final_pressure_bar"] < 5


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--preset", "rayon"], "`--preset` needs --plant twin or joint; got --plant phenomenological"),
        (["--plant", "twin", "--friction", "textile"], "`--friction` does not apply to --plant twin"),
        (["--plant", "twin", "--load-kg", "-2"], "`load_mass` must lie in [0, 500] kg; got -2"),
    ],
)
def test_simulate_twin_bad_input(argv, msg, capsys):
    _one_line_exit_2(["simulate", *argv], msg, capsys)


def test_identify_friction_cli(tmp_path, capsys):
    from mckibben.experiments import identification as ei

    f = ei.write_csv(ei.synth_friction_record().columns(), tmp_path / "fr.csv")
    png = tmp_path / "fr.png"
    assert main(["identify", "friction", str(f), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("fs_N", "fk_N", "vk_mps", "fs_N_ci95", "fk_N_ci95", "vk_mps_ci95"):
        assert k in out
    assert abs(out["vk_mps"] / 0.12 - 1) < 0.05
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_identify_static_cli(tmp_path, capsys):
    from mckibben.experiments import identification as ei

    f = ei.write_csv(ei.synth_static_data(force_noise_N=5.0).columns(), tmp_path / "st.csv")
    assert main(["identify", "static", str(f), "--length", "0.36", "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert {"r0_m", "alpha0_deg", "k"} <= set(out)
    assert "strongly correlated" in cap.err
    assert main(["identify", "static", str(f), "--length", "0.36", "--fix", "r0_m=0.008", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["r0_m"] == 0.008 and abs(out["alpha0_deg"] / 23 - 1) < 0.05


def test_identify_bad_csv_is_one_line(tmp_path, capsys):
    f = tmp_path / "bad.csv"
    f.write_text("t,x\n1,2\n")
    _one_line_exit_2(["identify", "friction", str(f)], "missing column(s) 'force_N'", capsys)


@pytest.mark.parametrize(
    "friction, present, absent",
    [
        ("viscous", {"ki_max_eq17", "ki_lim_eq18"}, {"ki_max_eq21", "ki_lim_eq22"}),
        ("textile", {"ki_max_eq21", "ki_lim_eq22"}, {"ki_max_eq17", "ki_lim_eq18"}),
        ("coulomb", {"ki_max_eq21", "ki_lim_eq22"}, {"ki_max_eq17", "ki_lim_eq18"}),
        ("none", set(), {"ki_max_eq17", "ki_lim_eq18", "ki_max_eq21", "ki_lim_eq22"}),
    ],
)
def test_stability_reports_only_the_bounds_of_its_law(friction, present, absent, capsys):
    assert main(["stability", "--friction", friction, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert present <= set(out) and not absent & set(out)
    assert "Eq. (" in out["paper_bounds"]
    if friction == "textile":
        assert round(out["ki_lim_eq22"], 2) == 9.81  # Section 2.3: 9.81 for the textile defaults


def test_stability_help_offers_only_what_applies(capsys):
    assert main(["stability", "--help"]) == 0
    text = capsys.readouterr().out
    assert "--reference" not in text and "--plant {muscle,joint}" in text
    assert "--simulate" in text and "--band" in text


def test_version_comes_from_the_package_metadata(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"mckibben {version('mckibben')}"


def test_simulate_plot_without_ki_uses_the_default_gain(tmp_path, capsys):
    png = tmp_path / "run.png"
    assert main(["simulate", "--t-end", "1", "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    png2 = tmp_path / "twin.png"
    assert main(["simulate", "--plant", "twin", "--t-end", "1", "--plot", str(png2)]) == 0
    assert png2.read_bytes()[:4] == b"\x89PNG"


def test_run_json_measures_every_step_segment_as_simulate_does(capsys):
    ref = "steps:0=0.02,2=0.07,4=0.03"
    assert main(["run", "--rig", "sim:rayon", "--reference", ref, "--duration", "6", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    segs = out["segments"]
    assert [s["x_to_m"] for s in segs] == [0.02, 0.07, 0.03]
    assert [s["index"] for s in segs] == [0, 1, 2] and out["step_segment"] == 2
    assert out["overshoot_pct"] == segs[-1]["overshoot_pct"] and out["t95_s"] == segs[-1]["t95_s"]
    for s in segs:  # each overshoot relative to its own step, never the whole run's span
        assert 0.0 <= s["overshoot_m"] <= abs(s["step_m"]) and s["overshoot_pct"] < 100.0
    assert out["segment_summary"]["worst_overshoot_pct"] == max(s["overshoot_pct"] for s in segs)


def test_run_refuses_a_reference_change_past_its_duration_as_simulate_does(capsys):
    assert main(["simulate", "--reference", "step:0.02:0.05:20", "--t-end", "10"]) == 2
    sim_err = capsys.readouterr().err
    assert main(["run", "--rig", "sim:rayon", "--reference", "step:0.02:0.05:20", "--duration", "10"]) == 2
    run_err = capsys.readouterr().err
    assert "at or after t_end = 10 s" in sim_err and "at or after duration = 10 s" in run_err
    assert run_err.replace("duration", "t_end") == sim_err


def test_no_top_level_name_of_the_cli_is_defined_twice():
    """A second definition silently replaces the first (two command set-ups once shared a name)."""
    import ast
    import collections
    from pathlib import Path

    import mckibben.cli as cli

    names = []
    for node in ast.parse(Path(cli.__file__).read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [t.id for t in node.targets if isinstance(t, ast.Name)]
    twice = [name for name, n in collections.Counter(names).items() if n > 1]
    assert twice == []


def test_top_level_help_lists_every_command(capsys):
    # argparse formats every subcommand's help with %: a bare "95 % intervals" made `mckibben --help` a traceback
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for cmd in ("simulate", "stability", "sweep", "identify", "calibrate", "validate", "run", "reproduce", "compare",
                "tune"):
        assert cmd in out
        assert main([cmd, "--help"]) == 0
        capsys.readouterr()
