"""Settled angles of the LAAS elbow's logs, the model beside them, and the figure.

Uses tests/data/laas_elbow_excerpt.csv (every 50th row of shared/data/laas-elbow/simwithinitpres4step1.csv,
its source named in its header) and synthetic logs whose plateaus are known by construction.
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from mckibben.errors import DataError, ParameterError
from mckibben.experiments.joint_data import (
    compare_static, data_dir, model_paths, read_log, settled_points,
)
from mckibben.models.joint_presets import load_joint_preset
from mckibben.models.mckibben import BAR
from mckibben.report.joint_data import figure_static_map

EXCERPT = Path(__file__).resolve().parents[1] / "data" / "laas_elbow_excerpt.csv"


def _synthetic(path, plateaus, *, dt=0.01, seconds=5.0, tau=0.3):
    """A log whose angle settles exponentially (time constant tau, s) to each plateau's target."""
    rows, t, th = [], 0.0, 0.0
    for p1, p2, target in plateaus:
        for _ in range(int(round(seconds / dt))):
            th += (target - th) * (1.0 - np.exp(-dt / tau))
            rows.append((t, p1, p2, th))
            t += dt
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "p1_bar", "p2_bar", "theta_rad"])
        w.writerows(rows)
    return path


def test_synthetic_plateaus_branches_and_settled_angles(tmp_path):
    plan = [(0.0, 0.0, -0.01), (1.0, 3.0, 0.3), (3.0, 1.0, 1.2), (2.0, 2.0, 0.8), (1.0, 3.0, 0.35), (0.0, 0.0, 0.0)]
    pts = settled_points(_synthetic(tmp_path / "s.csv", plan), settle_s=0.5)
    assert list(pts["branch"]) == ["vented", "up", "up", "down", "down", "vented"]
    assert np.allclose(pts["p1_bar"], [p[0] for p in plan]) and np.allclose(pts["p2_bar"], [p[1] for p in plan])
    # after 5 s = 16 time constants the angle is at its target to within 1e-6 of each step
    assert np.allclose(pts["theta_rad"], [p[2] for p in plan], atol=1e-5)
    assert set(pts["driver"]) == {"difference"} and np.allclose(pts["x_bar"], [0, -2, 2, 0, -2, 0])
    assert np.allclose(pts["t_start_s"], np.arange(6) * 5.0, atol=0.011)


def test_a_compliance_log_is_driven_by_p0(tmp_path):
    plan = [(0.0, 0.0, 0.0), (1.0, 2.0, 0.3), (2.5, 3.5, 0.8), (1.0, 2.0, 0.37)]
    pts = settled_points(_synthetic(tmp_path / "c.csv", plan))
    assert set(pts["driver"]) == {"p0"} and np.allclose(pts["x_bar"], [0.0, 1.5, 3.0, 1.5])
    assert list(pts["branch"]) == ["vented", "up", "up", "down"]


def test_the_excerpt_of_a_real_log():
    log = read_log(EXCERPT)
    assert log["t_s"].size <= 200
    pts = settled_points(EXCERPT, settle_s=1.0)
    assert list(pts["branch"]) == ["vented", "up", "up", "down", "vented"]
    assert np.allclose(pts["p1_bar"], [0.0, 1.1, 2.1, 1.1, 0.0], atol=0.05)
    assert np.allclose(pts["p2_bar"], [0.0, 3.1, 2.1, 3.1, 0.0], atol=0.05)
    # the settled angle: the mean of the plateau's samples in its last second, read here from the raw rows
    for i in range(5):
        a, b = pts["t_start_s"][i], pts["t_end_s"][i]
        sel = (log["t_s"] >= b - 1.0) & (log["t_s"] <= b) & (log["t_s"] >= a)
        assert pts["theta_rad"][i] == pytest.approx(np.mean(log["theta_rad"][sel]))
    # the README's static hysteresis: the way back settles 0.03-0.07 rad above the way up
    c = compare_static(pts, load_joint_preset("laas-elbow").joint)
    (h,) = c.hysteresis["up_minus_down_rad"]
    assert -0.07 <= h <= -0.03
    assert c.mean_abs_hysteresis_rad == pytest.approx(-h)


def test_compare_static_against_the_model():
    j = load_joint_preset("laas-elbow").joint
    pts = settled_points(EXCERPT, settle_s=1.0)
    c = compare_static(pts, j)
    on = pts["branch"] != "vented"
    # the preset is in the logs' frame with the recorded pressures: its equilibrium is compared as it is
    expected = np.array([j.equilibrium(p1 * BAR, p2 * BAR) for p1, p2 in zip(pts["p1_bar"], pts["p2_bar"])])
    assert np.allclose(c.points["model_theta_rad"], expected)
    assert np.allclose(c.points["error_rad"], pts["theta_rad"] - expected)
    up = on & (pts["branch"] == "up")
    assert c.rms_rad["up"] == pytest.approx(np.sqrt(np.mean(c.points["error_rad"][up] ** 2)))
    assert np.isnan(c.rms_rad["p0"])  # no compliance log in the excerpt
    # without stiction the equilibrium lies between the two branches: within the README's 0.03-0.07 rad
    # hysteresis of both, and the way up below it, the way back above it
    assert c.rms_rad["difference"] < 0.07
    assert np.all(c.points["error_rad"][up] < 0.0) and np.all(c.points["error_rad"][pts["branch"] == "down"] > 0.0)


def test_the_figure_and_its_csv(tmp_path):
    j = load_joint_preset("laas-elbow").joint
    c = compare_static(settled_points(EXCERPT), j)
    model = model_paths(c.points, j, n=10)
    assert model["theta_rad"].size == 2 * 10  # two legs between three pressurised plateaus
    assert np.allclose(model["theta_rad"][0], c.points["model_theta_rad"][1])
    png = figure_static_map(c.points, model, tmp_path / "map.png", note="test")
    assert png.stat().st_size > 1000
    with open(png.with_suffix(".csv")) as fh:
        rows = list(csv.DictReader(fh))
    series = {r["series"] for r in rows}
    assert series == {"model", "measured_up", "measured_down"}
    assert sum(r["series"] == "measured_up" for r in rows) == 2


def test_refusals(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,p\n0,1\n")
    with pytest.raises(DataError, match="columns"):
        read_log(bad)
    with pytest.raises(DataError, match="cannot be read"):
        read_log(tmp_path / "none.csv")
    with pytest.raises(DataError, match="path"):
        data_dir(tmp_path / "nowhere")
    with pytest.raises(ParameterError, match="settle_s"):
        settled_points(EXCERPT, settle_s=0.0)
    with pytest.raises(DataError, match="plateau"):
        settled_points(EXCERPT, min_plateau_s=1000.0)
    with pytest.raises(ParameterError, match="model_points"):
        figure_static_map(settled_points(EXCERPT), {}, tmp_path / "x.png")


def test_data_dir_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("MCKIBBEN_LAAS_ELBOW_DATA", str(tmp_path))
    assert data_dir() == tmp_path


# -- the static refit ------------------------------------------------------------------------------------------

from mckibben.experiments.joint_data import (  # noqa: E402
    FIT_LOGS, FIT_PARAMETERS, VALIDATION_LOGS, LOG_FILES, fit_static, fitted_joint, friction_cap,
    predict_points, quasi_static_path,
)

TRUE_X = (1.5, -0.02, 4.0, 0.3, 20.0)  # theta_s rad, theta_g rad, G N m, threshold bar, F_s N (logs' frame)


def _synthetic_points(joint, x, rest):
    """Plateaus of the logs' kind (vented, up, up, down, vented) whose angles the model itself gives."""
    plans = {"a.csv": [(0, 0), (0.8, 3.4), (2.8, 1.4), (0.8, 3.4), (0, 0)],
             "b.csv": [(0, 0), (1.4, 2.9), (2.4, 1.9), (1.4, 2.9), (0, 0)],
             "c.csv": [(0, 0), (1.0, 2.0), (2.5, 3.5), (1.0, 2.0), (0, 0)],
             "d.csv": [(0, 0), (1.5, 2.7), (2.5, 1.7), (1.5, 2.7), (0, 0)]}
    cols = {k: [] for k in ("file", "p1_bar", "p2_bar", "branch", "driver")}
    for name, plan in plans.items():
        for i, (p1, p2) in enumerate(plan):
            cols["file"].append(name), cols["p1_bar"].append(p1), cols["p2_bar"].append(p2)
            cols["branch"].append("vented" if p1 == p2 == 0 else ("down" if i == 3 else "up"))
            cols["driver"].append("p0" if name == "c.csv" else "difference")
    pts = {k: np.array(v) for k, v in cols.items()}
    pts["p1_bar"], pts["p2_bar"] = pts["p1_bar"].astype(float), pts["p2_bar"].astype(float)
    pts["theta_rad"] = np.zeros(pts["file"].size)
    pts["theta_rad"] = predict_points(pts, joint, x, rest)
    pts["theta_rad"][pts["branch"] == "vented"] = rest
    return pts


def test_the_fit_recovers_known_parameters_from_model_generated_points():
    joint = load_joint_preset("laas-elbow").joint
    pts = _synthetic_points(joint, TRUE_X, -0.01)
    fit = fit_static(pts, joint, fit_logs=("a.csv", "b.csv", "c.csv"), x0=(1.2, 0.1, 3.0, 0.1, 10.0))
    got = np.array([fit.x[k] for k in FIT_PARAMETERS])
    assert np.allclose(got, TRUE_X, rtol=0.03, atol=0.01), dict(zip(FIT_PARAMETERS, got))
    assert fit.rest_rad == pytest.approx(-0.01)
    # d.csv was not fitted: the validation set is the other log, and its model angles match the truth
    assert set(fit.points["set"][fit.points["file"] == "d.csv"]) == {"validation"}
    assert fit.rms_rad[("validation", "pooled")] == pytest.approx(fit.rms_rad[("validation", "d.csv")])
    assert fit.rms_rad[("validation", "pooled")] < 2e-3 and ("fit", "d.csv") not in fit.rms_rad
    # the fitted values are the joint's own parameters (the logs' frame, recorded pressures)
    j = fit.joint
    assert j.gravity_torque == pytest.approx(fit.x["gravity_torque_Nm"])
    assert j.gravity_zero == fit.x["gravity_zero_rad"] and j.symmetric_angle == fit.x["symmetric_angle_rad"]
    assert j.pressure_threshold == pytest.approx(fit.x["pressure_threshold_bar"] * BAR)
    assert j.theta_range[0] == pytest.approx(-0.01) and j.load_mass == 0.0


def test_validation_rms_is_computed_on_the_logs_left_out():
    joint = load_joint_preset("laas-elbow").joint
    pts = _synthetic_points(joint, TRUE_X, -0.01)
    pts["theta_rad"][pts["file"] == "d.csv"] += 0.05  # only the validation log is off by 0.05 rad
    fit = fit_static(pts, joint, fit_logs=("a.csv", "b.csv", "c.csv"), x0=TRUE_X)
    assert fit.rms_rad[("fit", "pooled")] < 2e-3
    on_d = (pts["file"] == "d.csv") & (pts["branch"] != "vented")
    assert fit.rms_rad[("validation", "pooled")] == pytest.approx(np.sqrt(np.mean(fit.points["error_rad"][on_d] ** 2)))
    assert fit.rms_rad[("validation", "pooled")] == pytest.approx(0.05, abs=3e-3)


def test_the_quasi_static_branches_are_the_roots_of_tau_equal_plus_minus_the_cap():
    joint = fitted_joint(load_joint_preset("laas-elbow").joint, TRUE_X, -0.01)
    p_lo, p_hi = np.array([1.0, 2.6]) * BAR, np.array([3.2, 1.6]) * BAR  # recorded: the joint has P_th
    up, top, down = quasi_static_path(joint, p_lo[[0, 1, 0]], p_hi[[0, 1, 0]], 20.0)
    cap = friction_cap(joint, p_lo[0], p_hi[0], 20.0)
    assert float(joint.torque(up, p_lo[0], p_hi[0])) == pytest.approx(cap, abs=2e-3 * cap)
    assert float(joint.torque(down, p_lo[0], p_hi[0])) == pytest.approx(-cap, abs=2e-3 * cap)
    eq = joint.equilibrium(p_lo[0], p_hi[0])
    assert up < eq < down and top > down  # stiction stops the way up short and the way back high
    # gap ~ 2 cap / S for a small cap
    assert down - up == pytest.approx(2.0 * cap / float(joint.stiffness(eq, p_lo[0], p_hi[0])), rel=0.1)
    # without friction both ways meet at the equilibrium
    up0, _, down0 = quasi_static_path(joint, p_lo[[0, 1, 0]], p_hi[[0, 1, 0]], 0.0)
    assert up0 == pytest.approx(eq, abs=1e-4) and down0 == pytest.approx(eq, abs=1e-4)


def test_the_split_is_a_partition_of_the_seven_logs():
    assert set(FIT_LOGS) | set(VALIDATION_LOGS) == set(LOG_FILES) and not set(FIT_LOGS) & set(VALIDATION_LOGS)
    assert any(f.startswith("compliance") for f in FIT_LOGS) and any(f.startswith("compliance") for f in VALIDATION_LOGS)


def test_fit_refusals():
    joint = load_joint_preset("laas-elbow").joint
    pts = _synthetic_points(joint, TRUE_X, -0.01)
    with pytest.raises(DataError, match="fit_logs"):
        fit_static(pts, joint, fit_logs=("nope.csv",))
    import dataclasses

    with pytest.raises(DataError, match="link_com"):
        fitted_joint(dataclasses.replace(joint, link_com=0.0), TRUE_X, -0.01)


# -- the dynamics against the logs --------------------------------------------------------------------------

import dataclasses  # noqa: E402

from mckibben.experiments.joint_data import (  # noqa: E402
    compare_dynamics, pressure_steps, replay_log, replay_plant, step_ringing,
)


def _log(p1, p2, theta0, dt=0.01):
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    return {"t_s": np.arange(p1.size) * dt, "p1_bar": p1, "p2_bar": p2, "theta_rad": np.full(p1.size, theta0)}


def test_a_frictionless_replay_settles_at_the_equilibrium_and_rings_at_the_linear_frequency():
    pre = load_joint_preset("laas-elbow")
    plant = replay_plant(dataclasses.replace(pre.plant(), friction=None))
    assert plant.lag == 0.0 and not plant.twin
    j = plant.joint
    a, b = (1.6, 2.6), (2.1, 2.1)
    n0, n1 = 200, 1800
    log = _log([a[0]] * n0 + [b[0]] * n1, [a[1]] * n0 + [b[1]] * n1, j.equilibrium(a[0] * BAR, a[1] * BAR))
    th = replay_log(log, plant)
    assert np.allclose(th[:n0], th[0], atol=1e-9)  # at rest at its equilibrium under the first pressures
    eq = j.equilibrium(b[0] * BAR, b[1] * BAR)
    assert th[-1] == pytest.approx(eq, abs=1e-4)
    # the damped frequency of the linearisation at the new equilibrium (closed-form stiffness)
    w = np.sqrt(float(j.stiffness(eq, b[0] * BAR, b[1] * BAR)) / j.total_inertia)
    zeta = j.viscous / (2.0 * w * j.total_inertia)
    steps = pressure_steps(dict(log, theta_rad=th))
    assert [k for k, _ in steps] == [n0] and steps[0][1] == 1.0
    ring = step_ringing(log["t_s"], th, n0, 1.0)
    assert ring["frequency_hz"] == pytest.approx(w * np.sqrt(1.0 - zeta**2) / (2.0 * np.pi), rel=0.04)


def test_the_replay_sticks_below_the_fits_friction_cap_and_moves_above_it():
    """The cap of the static fit (friction_cap, recorded pressures) is the kernel's: the fitted F_s is the plant's."""
    pre = load_joint_preset("laas-elbow")
    plant = replay_plant(pre.plant())
    j, f_s = plant.joint, pre.friction_law.f_s
    p2 = 2.1 * BAR
    th0 = j.equilibrium(2.1 * BAR, p2)
    for factor, moves in ((0.9, False), (1.1, True)):
        # the P1 whose static torque at th0 is factor x the cap
        from scipy.optimize import brentq

        p1 = brentq(lambda p: float(j.torque(th0, p, p2) - factor * friction_cap(j, p, p2, f_s)), 2.1 * BAR, 4 * BAR)
        th = replay_log(_log([2.1] * 10 + [p1 / BAR] * 100, [2.1] * 110, th0), plant)
        assert (abs(th[-1] - th0) > 1e-4) == moves, (factor, th[-1] - th0)


def test_step_ringing_of_a_damped_cosine():
    t = np.arange(400) * 0.01
    w, sig = 2.0 * np.pi * 1.3, 1.5
    k = 50
    th = np.where(t < t[k], 0.0, 1.0 - np.exp(-sig * (t - t[k])) * np.cos(w * (t - t[k])))
    r = step_ringing(t, th, k, 1.0)
    assert r["frequency_hz"] == pytest.approx(1.3, rel=0.03)
    # d/dt = 0 where tan(w t) = -sig / w: the first peak, and its height above the angle 2 s after the step
    tp = (np.pi - np.arctan(sig / w)) / w
    assert r["peak_s"] == pytest.approx(tp, abs=0.011)
    curve = lambda s: 1.0 - np.exp(-sig * s) * np.cos(w * s)  # noqa: E731
    assert r["overshoot_rad"] == pytest.approx(curve(tp) - curve(2.0), abs=0.02)
    # a falling step is read in its own direction
    assert step_ringing(t, -th, k, -1.0)["frequency_hz"] == pytest.approx(r["frequency_hz"])


def test_compare_dynamics_rms_per_log_and_set(tmp_path):
    pre = load_joint_preset("laas-elbow")
    plant = replay_plant(pre.plant())
    names = ("a.csv", "b.csv")
    for i, name in enumerate(names):
        log = _log([0.0] * 100 + [1.5] * 300 + [2.5 + 0.2 * i] * 300, [0.0] * 100 + [2.7] * 300 + [1.7] * 300, -0.01)
        log["theta_rad"] = replay_log(log, plant) + (0.02 if name == "b.csv" else 0.0)
        with open(tmp_path / name, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "p1_bar", "p2_bar", "theta_rad"])
            w.writerows(zip(*(log[c] for c in ("t_s", "p1_bar", "p2_bar", "theta_rad"))))
    d = compare_dynamics(pre.plant(), tmp_path, files=names, fit_logs=("a.csv",))
    assert d.lag_s == 0.0 and d.sets == {"a.csv": "fit", "b.csv": "validation"}
    assert d.rms_rad[("fit", "a.csv")] < 1e-6  # the log is the model's own replay (written at 6 digits)
    # b's angle is its replay + 0.02 rad but starts at rest 0.02 rad higher on the stop: compare its samples
    b = d.traces["b.csv"]
    assert d.rms_rad[("validation", "b.csv")] == pytest.approx(np.sqrt(np.mean((b["model_theta_rad"] - b["theta_rad"]) ** 2)))
    assert d.rms_rad[("validation", "pooled")] == d.rms_rad[("validation", "b.csv")]
    assert ("fit", "b.csv") not in d.rms_rad
    assert list(d.ringing["file"]) == ["a.csv", "b.csv"]  # one step between pressurised plateaus each
    assert d.ringing["measured_frequency_hz"][0] == pytest.approx(d.ringing["model_frequency_hz"][0])
    with pytest.raises(ParameterError, match="lag"):
        replay_plant(pre.plant(), lag=-1.0)
