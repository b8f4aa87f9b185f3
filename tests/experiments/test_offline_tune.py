"""Offline tuning on a twin (issue 15, section 4): the constraint, the margin, the objectives, the gains file."""

from __future__ import annotations

import math
import shutil
from importlib import resources

import numpy as np
import pytest

from mckibben import simulate
from mckibben.analysis.hunting import detect_hunting
from mckibben.control.reference import parse_reference
from mckibben.errors import ParameterError, PresetError
from mckibben.experiments import compare as C
from mckibben.experiments import offline_tune as T
from mckibben.models.joint_presets import JointPreset
from mckibben.models.presets import RigPreset

REF = "steps:0=0.02,3=0.06,7=0.02"  # m: from rest to 2 cm, up to 6 cm, back down (short: the suite is timed)
T_END = 11.0
BUDGET = 24
MAX_OVERSHOOT = 0.01


@pytest.fixture(scope="module")
def rayon5():
    return T.tune_plant(T.load_spec(preset="rayon"), 5.0)


@pytest.fixture(scope="module")
def tuned(rayon5):
    return {obj: T.tune_offline(rayon5, controller="pi", objective=obj, budget=BUDGET, seed=3, reference=REF,
                                t_end=T_END, max_overshoot=MAX_OVERSHOOT)
            for obj in T.OBJECTIVES}


def _steps(t, ref):
    """(first sample, last sample, level before, level) of each change of ``ref`` (the first from rest, 0 m)."""
    times, levels = ref.times, ref.levels
    out, before = [], 0.0
    for i, (t0, level) in enumerate(zip(times, levels)):
        k0 = int(round(t0 / C.DT))
        k1 = int(round(times[i + 1] / C.DT)) if i + 1 < len(times) else t.size - 1
        out.append((k0, k1, before, level))
        before = level
    return out


def test_tuned_gains_meet_the_constraint_and_the_margin_on_an_independent_run(rayon5, tuned):
    """Re-run through `simulate`: every step overshoots by at most 1 %, the objective is the sum of IAE/|step|
    computed here by trapezoids, and the loop gains x 1.5 neither diverge nor hunt."""
    t = tuned["iae"]
    assert t.gains is not None and set(t.gains) == {"k_p", "k_i"} and t.simulations == BUDGET
    ref = parse_reference(REF)
    ctl = T.tuned_controller(rayon5, "pi", t.gains)
    assert ctl.anti_windup and ctl.lag == 0.0 and ctl.period == rayon5.plant.default_period
    res = simulate(rayon5.plant, ctl, ref, t_end=T_END, dt=C.DT)
    total = 0.0
    for (k0, k1, x_from, x_to), seg in zip(_steps(res.t, ref), t.segments):
        x = res.x[k0:k1 + 1]
        sgn = 1.0 if x_to > x_from else -1.0
        assert max(0.0, np.max((x - x_to) * sgn)) <= MAX_OVERSHOOT * abs(x_to - x_from) + 1e-12
        area = np.sum(0.5 * (np.abs(x[1:] - x_to) + np.abs(x[:-1] - x_to)) * np.diff(res.t[k0:k1 + 1]))
        assert seg["iae"] == pytest.approx(area, rel=1e-9)
        assert (seg["x_from"], seg["x_to"]) == pytest.approx((x_from, x_to))
        total += area / abs(x_to - x_from)
    assert len(t.segments) == 3 and t.objective_value == pytest.approx(total, rel=1e-9)
    big = T.tuned_controller(rayon5, "pi", t.gains, margin=t.margin)
    assert (big.k_p, big.k_i) == pytest.approx((1.5 * t.gains["k_p"], 1.5 * t.gains["k_i"]))
    res = simulate(rayon5.plant, big, ref, t_end=T_END, dt=C.DT)
    assert not res.diverged and not detect_hunting(res.t, res.x, ref.value(res.t)).hunting
    assert t.bound is None and "no exact linear bound" in t.bound_note  # the twin has no linearisation


def test_each_objective_is_optimal_among_its_candidates(tuned):
    """Both searches draw the same first Latin hypercube (the seed does not depend on the objective); each
    pick is the best admissible candidate of its own search for its own objective, so no worse than any
    shared first-stage candidate; the t95 objective is the slowest segment's t95."""
    a, b = tuned["iae"].tried, tuned["t95"].tried
    first = C._stage_sizes(BUDGET)[0]
    assert [r["gains"] for r in a[:first]] == [r["gains"] for r in b[:first]]
    for obj, t in tuned.items():
        key = f"{obj}_s"
        ok = [r for r in t.tried if not r["refused"] and math.isfinite(r[key])]
        assert ok and t.admissible == len(ok)
        best = min(ok, key=lambda r: r[key])
        assert best["gains"] == t.gains and best[key] == t.objective_value
        assert all(t.objective_value <= r[key] for r in a[:first] if not r["refused"] and math.isfinite(r[key]))
        for r in ok:  # every admissible candidate meets the constraints on every segment
            assert all(s["overshoot_pct"] <= 100 * MAX_OVERSHOOT and s["t95_s"] is not None for s in r["segments"])
    slowest = max(s["t95_s"] for s in tuned["t95"].segments)
    assert tuned["t95"].objective_value == slowest
    refused = [r for r in a if r["refused"]]
    assert all(r["refused"].startswith(("its run", "its margin run", "overshoot", "segment")) for r in refused)
    late = [r for r in a if r["refused"].startswith("segment")]
    assert all(any(s["t95_s"] is None for s in r["segments"]) for r in late)


def test_the_joint_margin_is_the_exact_linear_bound():
    """On the joint the integral law's k_i x 1.5 stays under the exact linear bound at every level, which is
    a bound: the linearisation is stable just under it and unstable just over it."""
    from mckibben.analysis.joint_stability import linearise_joint

    tp = T.tune_plant(T.load_spec(preset="laas-elbow"))
    t = T.tune_offline(tp, controller="integral", budget=12, reference="steps:0=0.6,3=1.0", t_end=6.0)
    assert t.gains is not None and t.bound is not None and t.unit == "rad"
    assert 1.5 * t.gains["k_i"] <= t.bound["value"] and t.bound["ratio"] <= 1 / 1.5
    ctl = T.tuned_controller(tp, "integral", t.gains)
    for theta, bound in t.bound["per_level"]:
        assert bound >= t.bound["value"]
        for k, stable in ((0.99 * bound, True), (1.01 * bound, False)):
            lin = linearise_joint(tp.plant, theta, k_i=tp.plant.joint_gain(k), controller=ctl)
            assert lin.stable == stable, (theta, k)


def test_a_file_is_a_joint_if_it_has_a_joint_table(tmp_path):
    presets = resources.files("mckibben.models.presets")
    for src, kind in (("rayon.toml", RigPreset), ("joints/laas-elbow.toml", JointPreset)):
        dst = tmp_path / src.replace("/", "-")
        with resources.as_file(presets.joinpath(src)) as path:
            shutil.copy(path, dst)
        assert isinstance(T.load_spec(file=dst), kind)
    (tmp_path / "bad.toml").write_text("[muscle\n")
    with pytest.raises(PresetError, match="not valid TOML"):
        T.load_spec(file=tmp_path / "bad.toml")
    with pytest.raises(ParameterError, match="exactly one"):
        T.load_spec(preset="rayon", file=tmp_path / "bad.toml")


@pytest.mark.parametrize("kwargs, match", [
    ({"controller": "smc"}, "`controller`"),
    ({"objective": "rms"}, "`objective`"),
    ({"max_overshoot": 1.5}, "`max_overshoot`"),
    ({"budget": 9}, "`budget`"),
    ({"margin": 0.9}, "`margin` must be >= 1"),
    ({"reference": "sine:0.05:0.01:0.5"}, "step or a sequence of steps"),
    ({"reference": "step:0"}, "no step"),
    ({"reference": "steps:0=0.02,9=0.05", "t_end": 8.0}, "at or after t_end"),
], ids=lambda v: str(v)[:30])
def test_bad_settings_are_refused_by_name(rayon5, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        T.tune_offline(rayon5, **{"budget": 8, **kwargs})


def test_the_gains_file_round_trips_to_the_tuned_controller(rayon5, tuned, tmp_path):
    t = tuned["iae"]
    path = T.write_gains(t, tmp_path / "gains.toml", date="2024-01-01 00:00:00 UTC")
    text = path.read_text()
    assert "preset:rayon" in text and "2024-01-01" in text and "# 1/(m s)" in text and "iae =" in text
    g = T.read_gains(path)
    assert (g.name, g.plant, g.period) == ("pi", "muscle", rayon5.plant.default_period)
    assert g.controller(g.period) == T.tuned_controller(rayon5, "pi", t.gains)  # the same gains, bit for bit
    empty = T.OfflineTuning(**{**t.__dict__, "gains": None, "note": "no admissible gains within the budget"})
    with pytest.raises(ParameterError, match="no gains to write"):
        T.gains_toml(empty)


def _calibrated_file(tmp_path, preset: str, table: str):
    from mckibben.analysis.calibration import ModelSpec

    kind = "joint" if preset in ("laas-elbow", "rayon-joint") else "muscle"
    path = tmp_path / f"{preset}-cal.toml"
    path.write_text(ModelSpec.from_preset(preset, kind).text + f"\n[calibration]\n{table}\n")
    return path


def test_a_calibrated_muscle_file_is_tuned_on_the_plant_its_calibration_describes(tmp_path):
    """command_gain folded into the twin: a command delivers g times the commanded pressure, as the calibration's
    replay says (the same trace, open loop); the [calibration] load is the default load; the offset is ignored."""
    from mckibben.analysis.calibration import ModelSpec, simulate_logs
    from mckibben.analysis.calibration.logs import CalibrationLog
    from mckibben.sim.replay import ReplayRun, replay_batch

    path = _calibrated_file(tmp_path, "rayon", "command_gain = 0.8\nload_kg = 3.0\noffset_m = 0.002")
    spec = T.load_spec(file=path)
    assert isinstance(spec, RigPreset) and spec.calibration == T.FileCalibration(0.8, 3.0, 0.002)
    tp = T.tune_plant(spec)
    base = T.load_spec(preset="rayon").plant(3.0)
    assert tp.load_kg == 3.0 and tp.plant.load_mass == 3.0
    assert tp.plant.p_max == pytest.approx(0.8 * base.p_max) and tp.plant.friction == base.friction
    assert "command_gain 0.8 folded in" in tp.calibration and "[calibration] load_kg" in tp.calibration
    assert "offset_m 0.002 m ignored" in tp.calibration
    assert T.tune_plant(spec, 1.0).load_kg == 1.0 and "load_kg" not in T.tune_plant(spec, 1.0).calibration
    t = np.arange(300) * 0.01
    u = np.where(t < 0.5, 0.2, 0.6)  # the controller's command: commanded pressure u p_max (nominal)
    log = CalibrationLog("u", "muscle", t, (u * base.p_max)[:, None], np.zeros(t.size), None, "muscle-log")
    model = simulate_logs(ModelSpec.from_file(path), [log], pressures=False)[0][0]["output"] - 0.002
    folded = replay_batch([ReplayRun(plant=tp.plant, t=t, commands=u[:, None], x0=0.0,
                                     pressures0=np.array([0.8 * 0.2 * base.p_max]))]).outputs["x"][0]
    # the same plant up to the integration (the smaller full scale may take fewer RK4 substeps: fastest_rate)
    assert folded == pytest.approx(model, abs=1e-6) and np.ptp(model) > 0.05
    assert T.tune_plant(T.load_spec(file=_calibrated_file(tmp_path, "metal", "command_gain = 1.0"))).calibration == ""


def test_a_calibrated_joint_file_scales_its_two_pressure_commands(tmp_path, tuned):
    from mckibben.models.mckibben import BAR

    spec = T.load_spec(file=_calibrated_file(tmp_path, "laas-elbow", "command_gain = 0.9"))
    assert isinstance(spec, JointPreset)
    tp, base = T.tune_plant(spec), T.load_spec(preset="laas-elbow").plant()
    assert tp.plant.p0 == pytest.approx(0.9 * base.p0) and tp.plant.dp_span == pytest.approx(0.9 * base.dp_span)
    assert tp.plant.pressures(0.7) == pytest.approx(tuple(0.9 * p for p in base.pressures(0.7)))
    assert tp.start == pytest.approx(tp.plant.joint.equilibrium(0.9 * base.p0, 0.9 * base.p0))
    assert "P0 2.1 -> 1.89 bar" in tp.calibration and base.p0 == pytest.approx(2.1 * BAR)
    with pytest.raises(PresetError, match=r"command_gain` 2.5 delivers P0 = 5.25 bar, beyond max_bar 5 bar"):
        T.tune_plant(T.load_spec(file=_calibrated_file(tmp_path, "laas-elbow", "command_gain = 2.5")))
    with pytest.raises(PresetError, match=r"`\[calibration\] command_gain` must be a finite number > 0"):
        T.load_spec(file=_calibrated_file(tmp_path, "laas-elbow", "command_gain = -1"))
    said = T.OfflineTuning(**{**tuned["iae"].__dict__, "calibration": tp.calibration})
    assert f"# The file's calibration: {tp.calibration}." in T.gains_toml(said, date="2024-01-01")
    assert said.as_dict()["calibration"] == tp.calibration



def test_a_model_spec_tunes_as_its_file_does(tmp_path):
    """calibrate hands back a ModelSpec: tune_plant reads it as load_spec reads the same text from a file."""
    from mckibben.analysis.calibration import ModelSpec

    for name, kind, values in (("rayon", "muscle", {"converter_gain": 0.9}), ("laas-elbow", "joint", {"inertia": 0.2})):
        spec = ModelSpec.from_preset(name, kind).with_values(values)
        path = tmp_path / f"{name}.toml"
        path.write_text(spec.text)
        a, b = T.tune_plant(spec), T.tune_plant(T.load_spec(file=path))
        assert (a.kind, a.unit, a.load_kg, a.levels, a.start, a.calibration) == \
            (b.kind, b.unit, b.load_kg, b.levels, b.start, b.calibration)
        assert repr(a.plant) == repr(b.plant) and (kind == "joint" or "0.9" in a.calibration)
