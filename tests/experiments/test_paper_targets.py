"""The twin fitted to the paper's figures: the targets are reproduce's measures, a known twin's figures are
recovered, contradictory figures are found inconsistent, and ``calibrate --targets paper`` writes a model file.

Small budgets (one start, a few evaluations, a subset of targets) on the rayon twin at the paper's loads.
"""

import dataclasses
import json
import math

import pytest

from mckibben.analysis.calibration import ModelSpec
from mckibben.cli import main
from mckibben.errors import ParameterError
from mckibben.experiments import paper_targets as pt
from mckibben.experiments import section3 as s3
from mckibben.experiments.twin import table1
from mckibben.models.presets import load_file, load_preset

RAYON = ModelSpec.from_preset("rayon", "muscle")


def _by_name(preset: str) -> dict:
    return {t.name: t for t in pt.PAPER_TARGETS[preset]}


def test_the_paper_s_figures_are_the_targets():
    rayon = _by_name("rayon")
    assert (rayon["t95_long_1kg"].value, rayon["t95_long_15kg"].value) == (1.0, 2.0)
    assert (rayon["t95_short_1kg"].value, rayon["t95_short_15kg"].value) == (1.0, 2.0)
    tracking = [t for t in rayon.values() if t.measure == "max_abs_error"]
    assert [t.loads[0] for t in tracking] == list(s3.fig9a.__kwdefaults__["loads"])
    assert all(0.008 <= t.value - t.tolerance and t.value + t.tolerance <= 0.01 for t in tracking)
    plastic = _by_name("plastic")
    assert (plastic["track_error_min"].value, plastic["track_error_max"].value) == (-0.007, 0.004)
    assert pt.PAPER_TRACKING_FACTOR["rayon"] == pytest.approx(2.0)


def test_the_preset_s_targets_are_reproduce_s_measures_and_its_residuals():
    """The batch's values equal reproduce's own runs through ``simulate``: t95 of Fig. 6a at 15 kg, the
    largest tracking error of Fig. 9a at 1 kg (at twice the step gain), Table 1's force."""
    names = ["t95_long_15kg", "track_error_1kg", "table1_f_max"]
    fit = pt.fit_targets("rayon", free=("converter_lag",), targets=names, starts=1, max_evaluations=2)
    pre = load_preset("rayon")
    t95 = s3.step_experiment(pre, step=(0.02, 0.09), loads=(15.0,)).runs[0].rise.t95_s
    err = s3.sine_experiment(pre, frequency=0.1, range_m=(0.02, 0.09), loads=(1.0,),
                             k_i=2.0 * pre.k_i).runs[0].max_abs_error_m
    f_max = table1()[0].f_max_daN * 10.0
    assert fit.start_model == pytest.approx({names[0]: t95, names[1]: err, names[2]: f_max}, rel=1e-12)
    rayon = _by_name("rayon")
    r = [(v - rayon[n].value) / rayon[n].tolerance for n, v in ((names[0], t95), (names[1], err), (names[2], f_max))]
    assert fit.start_cost == pytest.approx(0.5 * sum(x * x for x in r), rel=1e-9)
    assert fit.within(False) == {names[0]: abs(t95 - 2.0) <= 0.6, names[1]: abs(err - 0.009) <= 0.001,
                                 names[2]: abs(f_max - 1050.0) <= 105.0}


def test_a_known_twin_s_figures_are_recovered():
    """Targets set to a perturbed twin's t95 (from reproduce's step runs): the fit from the preset finds its
    parameters within their intervals and calls the set consistent."""
    truth = {"converter_lag": 0.08, "friction_fs": 45.0}
    known = RAYON.with_values(truth)
    ex = s3.step_experiment(known.preset(), step=(0.02, 0.09), loads=(1.0, 15.0))
    rayon = _by_name("rayon")
    targets = [dataclasses.replace(rayon[f"t95_long_{load:g}kg"], value=r.rise.t95_s, tolerance=0.01)
               for load, r in zip((1.0, 15.0), ex.runs)]
    fit = pt.fit_targets("rayon", free=tuple(truth), targets=targets, starts=1, max_evaluations=8)
    assert fit.consistent and fit.cost < 0.5
    for name, value in truth.items():
        lo, hi = fit.intervals[name]
        assert lo <= value <= hi, (name, value, fit.intervals[name], fit.values[name])
        assert fit.values[name] == pytest.approx(value, rel=0.15)
    assert {c["name"] for c in fit.changed} == set(truth)  # each moved by about 1.5 times
    assert [c["moved"] for c in fit.changed] == sorted((c["moved"] for c in fit.changed), reverse=True)
    assert fit.sentence().startswith("A consistent parameter set exists")


def test_contradictory_targets_are_found_inconsistent():
    """The same t95 asked to be 1 s and 3 s within 0.05 s: no parameter set meets both."""
    one = _by_name("rayon")["t95_long_1kg"]
    targets = [dataclasses.replace(one, tolerance=0.05),
               dataclasses.replace(one, name="t95_long_1kg_again", value=3.0, tolerance=0.05)]
    fit = pt.fit_targets("rayon", free=("converter_lag",), targets=targets, starts=1, max_evaluations=3)
    assert not fit.consistent
    assert sum(fit.within().values()) <= 1
    assert fit.sentence().startswith("No consistent parameter set was found")
    assert any("stays outside its tolerance" in n for n in fit.notes)


def test_bad_arguments_are_refused():
    with pytest.raises(ParameterError, match="`preset` must be one of"):
        pt.fit_targets("laas-elbow")
    with pytest.raises(ParameterError, match="unknown rayon target 'nope'"):
        pt.fit_targets("rayon", targets=["nope"])
    for starts in (0, 101):
        with pytest.raises(ParameterError, match=f"`starts` must be a whole number from 1 to 100; got {starts}"):
            pt.fit_targets("rayon", starts=starts)
    with pytest.raises(ParameterError, match="`max_evaluations` must be a whole number from 2 to 10000"):
        pt.fit_targets("rayon", max_evaluations=10 ** 6)
    with pytest.raises(ParameterError, match="`seed` must be a whole number from 0"):
        pt.fit_targets("rayon", seed=-3)
    with pytest.raises(ParameterError, match="`spec` must be a muscle ModelSpec"):
        pt.fit_targets("rayon", spec=ModelSpec.from_preset("laas-elbow", "joint"))
    with pytest.raises(ParameterError, match="`spec` must be a model of the rayon muscle"):
        pt.fit_targets("rayon", spec=ModelSpec.from_preset("metal", "muscle"))
    with pytest.raises(ParameterError, match="entry 'wrong' must read one of the rayon scenarios"):
        pt.fit_targets("rayon", targets=[dataclasses.replace(_by_name("rayon")["t95_long_1kg"], name="wrong",
                                                             loads=(3.0,))])


def test_cli_fits_to_the_paper_and_writes_a_model_file(tmp_path, capsys):
    out = tmp_path / "fitted.toml"
    assert main(["calibrate", "--targets", "paper", "--preset", "rayon", "--free", "friction_fs", "--starts", "1",
                 "--max-evaluations", "2", "--out", str(out), "--json", "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"targets", "parameters", "changed", "consistent", "sentence", "simulations", "batch_calls", "time_s",
            "notes", "out"} <= set(res)
    assert set(res["targets"]) == set(_by_name("rayon"))
    row = res["targets"]["t95_long_15kg"]
    assert row["paper"] == 2.0 and row["within"] == (abs(row["fitted_model"] - 2.0) <= 0.6)
    assert res["consistent"] == all(r["within"] for r in res["targets"].values())
    spec = ModelSpec.from_file(out)
    assert spec.table()["targets"] == "paper" and spec.table()["free"] == ["friction_fs"]
    assert spec.values(["friction_fs"])["friction_fs"] == res["parameters"]["friction_fs"]["fitted"]
    assert math.isclose(load_file(out).friction_law.f_s, res["parameters"]["friction_fs"]["fitted"])


@pytest.mark.parametrize("argv, msg", [
    (["run.csv"], "`LOG` cannot be given with `--targets paper`"),
    (["--preset", "laas-elbow"], "the paper reports no figures for a joint"),
    (["--plant", "joint"], "the paper reports no figures for a joint"),
])
def test_cli_refuses_logs_and_joints(argv, msg, tmp_path, capsys):
    assert main(["calibrate", "--targets", "paper", *argv, "--out", str(tmp_path / "f.toml")]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "f.toml").exists()
