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
    argv = ["simulate", "--friction", "coulomb", "--ki", "8", "--xd", "0.06", "--xmax", "0.1",
            "--load-ratio", "0.12", "--mass-ratio", "0.04", "--viscous-ratio", "0.4",
            "--fs-ratio", "0.05", "--fk-ratio", "0.5", "--vk", "0.1", "--lag", "0.02",
            "--lag-on", "reference", "--t-end", "4", "--dt", "0.002", "--json",
            "--csv", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "r.png")]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert REQUIRED <= set(out)
    assert (tmp_path / "r.csv").stat().st_size > 1000
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--xd", "0.12"], "`x_d` must lie in (0, 0.1) m; got 0.12"),
        (["--ki", "-1"], "`k_i` must be > 0"),
        (["--lag", "-0.1"], "`lag` must be >= 0 s; got -0.1"),
        (["--dt", "20"], "`dt` must be <= t_end = 10 s; got 20"),
        (["--mass-ratio", "nan"], "`mass_ratio` must be a finite real number; got nan"),
        (["--reference", "wobble"], "`reference` must look like"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, msg, capsys):
    assert main(["simulate", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_argparse_rejects_non_numbers_with_exit_2():
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--ki", "abc"])
    assert exc.value.code == 2


def test_reproduce_writes_figures_and_report(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--no-progress"]) == 0
    for name in ("fig1a", "fig1b", "fig1c", "fig1d"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (tmp_path / f"{name}.csv").stat().st_size > 100
    report = (tmp_path / "report.md").read_text()
    assert report.count("| curve |") == 3
    assert "k_I = 10" in report
