"""Calibration from logs: reading and refusing logs, named parameters in the model file, the fit, the
parameter recovery from synthetic logs of known twins, and validation.

Real data: tests/data/laas_elbow_steps_excerpt.csv (42 s at 100 Hz of shared/data/laas-elbow/
simwithinitpres6step1.csv, its source named in its header).
"""

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mckibben.analysis.calibration as cal
from mckibben.analysis.calibration.parameters import set_key
from mckibben.errors import DataError, ParameterError, PresetError
from mckibben.models.mckibben import BAR

EXCERPT = Path(__file__).resolve().parents[1] / "data" / "laas_elbow_steps_excerpt.csv"
Q_ENCODER = 6.3e-6  # the rayon preset's encoder quantum, m


def _staircase(seed: int, seconds: float = 20.0, dt: float = 0.01, lo: float = 0.8, hi: float = 4.5):
    """A rest at 0 bar for 1 s, then ten random pressure levels (bar) held alike: what an ordinary run commands."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds / dt))) * dt
    levels = rng.uniform(lo, hi, 10)
    p = levels[np.minimum((t / (seconds / 10)).astype(int), 9)]
    p[t < 1.0] = 0.0
    return t, p


def _synthetic_muscle_logs(truth, seeds, noise_m=2e-5, noise_pa=300.0, seed=7):
    rng = np.random.default_rng(seed)
    logs = []
    for s in seeds:
        t, p = _staircase(s)
        cmd = (p * BAR)[:, None]
        blank = cal.CalibrationLog(f"syn{s}", "muscle", t, cmd, np.zeros(t.size), np.zeros((t.size, 1)), "muscle-log")
        sim = cal.simulate_logs(truth, [blank])[0][0]
        x = np.round((sim["output"] + noise_m * rng.standard_normal(t.size)) / Q_ENCODER) * Q_ENCODER
        pm = sim["pressures"] + noise_pa * rng.standard_normal(sim["pressures"].shape)
        logs.append(cal.CalibrationLog(f"syn{s}", "muscle", t, cmd, x, pm, "muscle-log"))
    return logs


TRUE_MUSCLE = {"converter_lag": 0.07, "orifice_conductance": 3e-9, "bladder_stiffness": 900.0, "friction_fs": 22.0,
               "friction_fk_ratio": 3.0, "k": 1.1}


@pytest.fixture(scope="module")
def muscle_recovery():
    nominal = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"load": 5.0})
    truth = nominal.with_values(TRUE_MUSCLE)
    logs = _synthetic_muscle_logs(truth, (1, 2))
    return nominal, truth, logs, cal.calibrate(logs, nominal, starts=1, max_evaluations=30, baseline=False)


def test_recovery_every_pinned_parameter_within_its_interval(muscle_recovery):
    nominal, _truth, _logs, fit = muscle_recovery
    assert fit.free == cal.DEFAULT_FREE["muscle"]
    start = nominal.values(fit.free)
    pinned = [n for n in fit.free if fit.pinned[n]]
    assert len(pinned) >= 5, fit.notes
    for n in pinned:
        lo, hi = fit.intervals[n]
        assert lo <= TRUE_MUSCLE[n] <= hi, (n, fit.values[n], fit.intervals[n])
        assert not lo <= start[n] <= hi, n  # the start was perturbed beyond the interval: the fit moved it


def test_recovery_residuals_are_the_noise(muscle_recovery):
    _nominal, _truth, logs, fit = muscle_recovery
    n = sum(2 * lg.t.size for lg in logs)  # position and pressure of every sample
    assert 0.5 < 2.0 * fit.cost / n < 1.5  # weighted by the noise estimated from the data: unit variance
    for lg in logs:
        assert fit.rms[lg.name] < 4e-5


def test_recovery_counts_and_written_file(muscle_recovery):
    nominal, _truth, logs, fit = muscle_recovery
    assert fit.simulations % len(logs) == 0 and fit.batch_calls >= 2
    assert fit.simulations >= fit.batch_calls * len(logs)
    doc = tomllib.loads(fit.spec.text)
    assert doc["pneumatics"]["converter_time_constant_s"] == pytest.approx(fit.values["converter_lag"])
    assert doc["calibration"]["free"] == list(fit.free)
    assert doc["calibration"]["load_kg"] == 5.0
    again = cal.ModelSpec("muscle", fit.spec.text, "again")
    assert again.values(fit.free) == pytest.approx(fit.values, rel=1e-12)
    assert "[CAL]" in fit.spec.text and "# Rayon-yarn" in fit.spec.text  # the start's comments kept


def test_recovery_of_a_joint():
    nominal = cal.ModelSpec.from_preset("laas-elbow", "joint")
    true = {"inertia": 0.12, "viscous": 0.7, "friction_fs": 20.0, "mounting_offset": 1.79, "converter_lag": 0.08,
            "pressure_threshold": 0.3}
    truth = nominal.with_values(true)
    rng = np.random.default_rng(3)
    t = np.arange(2500) * 0.01
    dp = np.where(t < 1.0, 0.0, rng.choice([-1.0, -0.5, 0.5, 1.0], 1 + t.size // 300)[(t // 3).astype(int)])
    cmd = np.column_stack([2.1 + dp, 2.1 - dp]) * BAR
    cmd[t < 1.0] = 2.1 * BAR
    blank = cal.CalibrationLog("j", "joint", t, cmd, np.full(t.size, 0.86), None, "joint-csv")
    sim = cal.simulate_logs(truth, [blank], pressures=False)[0][0]["output"]
    theta = sim + 8e-4 * rng.standard_normal(t.size)
    log = cal.CalibrationLog("j", "joint", t, cmd, theta, None, "joint-csv")
    fit = cal.calibrate([log], nominal, starts=1, max_evaluations=30, baseline=False)
    pinned = [n for n in fit.free if fit.pinned[n]]
    assert len(pinned) >= 4, fit.notes
    for n in pinned:
        lo, hi = fit.intervals[n]
        assert lo <= true[n] <= hi, (n, fit.values[n], fit.intervals[n])


# -- logs ------------------------------------------------------------------------------------------------------


def _columns(n=200, **over):
    t = np.arange(n) * 0.01
    cols = {"t_s": t, "p1_bar": np.where(t > 1.0, 3.0, 2.0), "p2_bar": np.full(n, 2.0),
            "theta_rad": np.linspace(0.0, 0.1, n)}
    cols.update(over)
    return cols


def test_log_layouts_are_mapped():
    lg = cal.log_from_columns(_columns(), name="a")
    assert lg.kind == "joint" and lg.layout == "joint-csv" and lg.pressures is None
    assert lg.commands[-1, 0] == pytest.approx(3.0 * BAR)
    n = 100
    t = np.arange(n) * 0.01 + 5.0
    run = {"t_s": t, "x_m": np.zeros(n), "p_cmd_bar": np.linspace(0, 2, n), "p_meas_bar": np.linspace(0, 1.9, n),
           "x_ref_m": np.zeros(n), "fault": [""] * n}
    lg = cal.log_from_columns(run, name="run.mlog")
    assert lg.kind == "muscle" and lg.t[0] == 0.0 and lg.pressures[-1, 0] == pytest.approx(1.9 * BAR)
    with pytest.raises(DataError, match=r"`x_m` holds 12 at row 3 \(t = 5\.03 s\), outside -1 to 1 m"):
        cal.log_from_columns(dict(run, x_m=np.where(np.arange(n) == 3, 12.0, 0.0)), name="mm.mlog")


@pytest.mark.parametrize("change, match", [
    (lambda c: c.update(t_s=c["t_s"][::-1].copy()), "unsorted"),
    (lambda c: c["t_s"].__setitem__(5, c["t_s"][4]), "repeated"),
    (lambda c: c["t_s"].__setitem__(slice(50, None), c["t_s"][50:] + 1.0), "gap"),
    (lambda c: c["theta_rad"].__setitem__(7, np.nan), "non-finite value at row 7 "),
    (lambda c: c["theta_rad"].__setitem__(9, 1e12), r"`theta_rad` holds 1e\+12 at row 9 \(t = 0\.09 s\).*wrong unit"),
    (lambda c: c.update(theta_rad=np.degrees(c["theta_rad"]) + 90.0), r"`theta_rad` holds .* outside -6\.283 to 6\.283"),
    (lambda c: c.update(p1_bar=np.full(c["t_s"].size, 2.0)), "too little excitation"),
    (lambda c: c.pop("theta_rad"), "cannot be mapped"),
    (lambda c: c.update(fault=[""] * 100 + ["jump: x"] + [""] * 99), "faulted"),
])
def test_bad_logs_are_refused_with_a_reason(change, match):
    cols = _columns()
    change(cols)
    with pytest.raises(DataError, match=match):
        cal.log_from_columns(cols, name="bad.csv")


def test_short_log_and_faults_argument_refused():
    with pytest.raises(DataError, match="samples"):
        cal.log_from_columns(_columns(n=5))
    with pytest.raises(DataError, match="faulted"):
        cal.log_from_columns(_columns(), faults=[(1.0, "watchdog: late")])


def test_csv_with_comment_header_is_read():
    lg = cal.read_csv_log(EXCERPT)
    assert lg.kind == "joint" and lg.t.size > 4000 and lg.t[0] == 0.0
    assert np.all(np.diff(lg.t) > 0)


def test_noise_level_of_white_and_quantised_noise():
    rng = np.random.default_rng(0)
    t = np.arange(20000) * 0.01
    y = np.sin(0.5 * t) + 0.002 * rng.standard_normal(t.size)
    assert cal.noise_level(y) == pytest.approx(0.002, rel=0.05)
    assert cal.noise_level(np.round(y / 1e-3) * 1e-3) == pytest.approx(0.002, rel=0.1)
    steps = np.where(t > 100, 1.0, 0.0) + 0.002 * rng.standard_normal(t.size)
    assert cal.noise_level(steps) == pytest.approx(0.002, rel=0.1)  # a step does not count as noise


# -- parameters ------------------------------------------------------------------------------------------------


def test_set_key_replaces_adds_and_creates():
    text = "# head\n[a]\nx = 1.0  # note\ny = 2\n\n[b]\nz = 3\n"
    out = set_key(text, "a", "x", 5.5, "fitted")
    assert tomllib.loads(out)["a"] == {"x": 5.5, "y": 2} and "# head" in out and "fitted" in out
    out = set_key(out, "b", "w", [1.0, 2.0])
    assert tomllib.loads(out)["b"] == {"z": 3, "w": [1.0, 2.0]}
    out = set_key(out, "c", "name", 'say "hi"')
    assert tomllib.loads(out)["c"]["name"] == 'say "hi"'


def test_free_names_are_checked():
    with pytest.raises(ParameterError, match="unknown joint parameter 'bogus'"):
        cal.check_free("joint", "inertia,bogus")
    with pytest.raises(ParameterError, match="twice"):
        cal.check_free("muscle", ["k", "k"])
    with pytest.raises(ParameterError, match="at least one"):
        cal.check_free("muscle", "")
    assert cal.check_free("joint", " inertia , viscous ") == ("inertia", "viscous")
    for kind in ("muscle", "joint"):
        spec = cal.ModelSpec.from_preset("rayon" if kind == "muscle" else "laas-elbow", kind)
        values = spec.values(cal.parameter_names(kind))
        for name, p in cal.PARAMETERS[kind].items():
            if name != "pressure_lag":
                assert p.lo <= values[name] <= p.hi, (kind, name, values[name])


def test_with_values_builds_the_plant_it_says():
    spec = cal.ModelSpec.from_preset("laas-elbow", "joint").with_values(
        {"inertia": 0.2, "pressure_threshold": 0.5, "friction_fs": 11.0})
    plant = spec.plant()
    assert plant.joint.inertia == 0.2 and plant.joint.pressure_threshold == pytest.approx(0.5 * BAR)
    assert plant.friction.f_s == pytest.approx(11.0)
    assert plant.friction.f_k == pytest.approx(11.0 * 1.0)  # fk_over_fs kept


def test_calibrate_refuses_bad_arguments():
    spec = cal.ModelSpec.from_preset("rayon", "muscle")
    lg = cal.log_from_columns(_columns())
    with pytest.raises(DataError, match="joint log cannot calibrate a muscle"):
        cal.calibrate([lg], spec)
    with pytest.raises(DataError, match="at least one log"):
        cal.calibrate([], spec)
    joint = cal.ModelSpec.from_preset("laas-elbow", "joint")
    with pytest.raises(ParameterError, match="`starts`"):
        cal.calibrate([lg], joint, starts=0)
    with pytest.raises(ParameterError, match="`max_evaluations`"):
        cal.calibrate([lg], joint, max_evaluations=1)


# -- real data -------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_fit():
    lg = cal.read_csv_log(EXCERPT)
    fit_part, held = lg.excerpt(0.0, 30.0), lg.excerpt(30.0, 42.0)
    spec = cal.ModelSpec.from_preset("laas-elbow", "joint")
    return spec, fit_part, held, cal.calibrate([fit_part], spec, starts=1, max_evaluations=12, baseline=False)


def test_real_excerpt_fit_improves_on_the_preset(real_fit):
    spec, fit_part, held, fit = real_fit
    before = cal.validate(spec, [fit_part], baseline=None).pooled["rms_rad"]
    assert fit.rms[fit_part.name] < before
    assert fit.rms[fit_part.name] == pytest.approx(cal.validate(fit.spec, [fit_part], baseline=None).pooled["rms_rad"],
                                                   rel=1e-9)


def test_validation_pools_every_sample(real_fit):
    _spec, fit_part, held, fit = real_fit
    v = cal.validate(fit.spec, [fit_part, held], baseline=None)
    errs = np.concatenate([v.traces[k]["model"] - v.traces[k]["measured"] for k in v.traces])
    assert v.pooled["rms_rad"] == pytest.approx(np.sqrt(np.mean(errs ** 2)), rel=1e-12)
    assert v.pooled["max_abs"] == pytest.approx(max(r["max_abs"] for r in v.logs))
    assert v.pooled["samples"] == fit_part.t.size + held.t.size
    assert set(v.to_dict()) == {"unit", "logs", "pooled", "notes"}


def test_a_friction_laws_own_field_can_be_freed():
    base = cal.ModelSpec.from_preset("laas-elbow", "joint")
    text = base.text[:base.text.index("[friction]")] + (
        '[friction]\nlaw = "lugre"\nfs_5bar_N = 20.0\nfk_5bar_N = 15.0\nvk_m_per_s = 0.01\nsigma0 = 1.0e5\n')
    spec = cal.ModelSpec("joint", text, "lugre")
    p = spec.parameter("friction.sigma0")
    assert (p.table, p.key, p.log) == ("friction", "sigma0", True) and p.lo == pytest.approx(1e3)
    assert spec.with_values({"friction.sigma0": 3e5}).plant().friction.sigma0 == pytest.approx(3e5)
    assert cal.check_free("joint", "inertia,friction.sigma1", spec) == ("inertia", "friction.sigma1")
    with pytest.raises(ParameterError, match="friction_fs"):
        spec.parameter("friction.f_s")
    with pytest.raises(ParameterError, match="not a field of the friction law LuGre"):
        spec.parameter("friction.bogus")
    with pytest.raises(ParameterError, match="friction.FIELD"):
        cal.check_free("joint", "friction.sigma0")  # no model to read the law from


def test_a_lag_joint_frees_its_pressure_lag():
    from mckibben.analysis.calibration.fit import _default_free

    base = cal.ModelSpec.from_preset("laas-elbow", "joint")
    lag = cal.ModelSpec("joint", set_key(base.text, "pressure", "model", "lag"), "lag")
    assert "converter_lag" in _default_free(base) and "pressure_lag" not in _default_free(base)
    assert "pressure_lag" in _default_free(lag) and "converter_lag" not in _default_free(lag)


# -- the reviewer's findings (issue 15) --------------------------------------------------------------------------


def _problem(spec, logs, free, use_pressures=False):
    from mckibben.analysis.calibration.fit import _Problem, _sigmas

    s_out, s_p = _sigmas(logs, use_pressures, "rad" if spec.kind == "joint" else "m")
    return _Problem(spec, tuple(logs), tuple(free), s_out, s_p, use_pressures)


def test_a_candidate_the_file_refuses_gets_the_penalty_not_a_crash(real_fit):
    """A mounting at -1 rad puts the symmetric angle outside the stops: the preset parser refuses it. In a batch
    it gets the diverged replay's residual (finite, large) and the other candidates are replayed as usual."""
    from mckibben.analysis.calibration.fit import PENALTY, _Counter, _evaluate, to_z
    from mckibben.errors import PresetError

    spec, fit_part, _held, _fit = real_fit
    short = fit_part.excerpt(0.0, 5.0)
    prob = _problem(spec, [short], ["mounting_offset"])
    with pytest.raises(PresetError, match="symmetric angle"):
        prob.spec_at([to_z(prob.params[0], -1.0)]).plant()
    good, bad = [to_z(prob.params[0], 1.808)], [to_z(prob.params[0], -1.0)]
    built = []
    r_good, r_bad = _evaluate(prob, [good, bad], _Counter(), built)
    assert built == [True, False] and r_good.shape == r_bad.shape == (short.t.size,)
    assert np.all(r_bad == PENALTY) and np.all(np.abs(r_good) < PENALTY)
    direct = cal.simulate_logs(prob.spec_at(good), [short], pressures=False)[0][0]["output"]
    assert r_good == pytest.approx((direct - short.output) / prob.sigma_out[0])


def test_the_tuning_step_does_not_stop_a_stiffer_muscle_and_leaves_a_fitted_file_it_no_longer_fits():
    """k = 1.6 shortens the rayon muscle's stroke below its [control] tuning_step_m (9 cm): the plant is still built
    (a tuning setting is not physics), and the fitted file comments the step out, with a note, so that it parses."""
    spec = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"k": 1.6})
    with pytest.raises(ParameterError, match="tuning_step_m"):
        spec.preset()
    assert spec.plant().muscle.k == 1.6 and spec.values(["k"]) == {"k": 1.6}
    held, note = spec.with_tuning_step_held()
    assert note and "tuning_step_m" in note and f"{spec.plant().muscle.x_max:.4g}" in note
    assert held.preset().tuning_step is None and held.preset().muscle.k == 1.6
    assert "# tuning_step_m = [0.02, 0.09]" in held.text
    same, none = cal.ModelSpec.from_preset("rayon", "muscle").with_tuning_step_held()
    assert none is None and same.preset().tuning_step == (0.02, 0.09)


def test_a_log_scale_parameter_at_zero_starts_at_its_lower_bound_with_a_note():
    from mckibben.analysis.calibration.fit import start_notes, start_points, to_z

    spec = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"bladder_stiffness": 0.0})
    assert spec.values(["bladder_stiffness"]) == {"bladder_stiffness": 0.0}  # the file's 0, not a floor
    p = spec.parameter("bladder_stiffness")
    z = start_points([p], [0.0], np.array([to_z(p, p.lo)]), np.array([to_z(p, p.hi)]), 1, 0)
    assert z[0][0] == pytest.approx(math.log(p.lo))
    (note,) = start_notes([p], [0.0])
    assert "`bladder_stiffness` is 0 N/m" in note and f"lower bound {p.lo:g}" in note


@pytest.mark.parametrize("line, match", [
    ('command_gain = "high"', "`[calibration] command_gain` must be a finite number > 0; got 'high'"),
    ("command_gain = [1]", "`[calibration] command_gain` must be a finite number > 0; got [1]"),
    ("command_gain = -1", "`[calibration] command_gain` must be a finite number > 0; got -1"),
    ("command_gain = nan", "`[calibration] command_gain` must be a finite number > 0; got nan"),
    ('offset_m = "x"', "`[calibration] offset_m` must be a finite number (m)"),
    ("load_kg = -2.0", "`[calibration] load_kg` must be a finite number >= 0 (kg); got -2.0"),
])
def test_the_calibration_table_is_checked_when_the_file_is_read(tmp_path, line, match):
    from mckibben.errors import PresetError

    path = tmp_path / "m.toml"
    text = cal.ModelSpec.from_preset("rayon", "muscle").text + f"\n[calibration]\n{line}\n"
    path.write_text(text)
    with pytest.raises(PresetError, match=re.escape(f"{path}: {match}")):
        cal.ModelSpec.from_file(path)
    spec = cal.ModelSpec("muscle", text, "built")
    for get in (lambda: spec.command_gain, lambda: spec.offset, spec.plant):
        with pytest.raises(PresetError, match=re.escape(f"built: {match}")):
            get()


def test_a_pressure_model_parameter_of_the_other_model_is_refused():
    base = cal.ModelSpec.from_preset("laas-elbow", "joint")
    lag = cal.ModelSpec("joint", set_key(base.text, "pressure", "model", "lag"), "lag")
    with pytest.raises(ParameterError, match="'pressure_lag', which acts in the joint's pressure model 'lag' only"):
        cal.check_free("joint", "inertia,pressure_lag", base)
    for name in ("converter_lag", "orifice_conductance"):
        with pytest.raises(ParameterError, match=f"'{name}', which acts in the joint's pressure model 'twin'"):
            cal.check_free("joint", ["inertia", name], lag)
    assert cal.check_free("joint", "pressure_lag", lag) == ("pressure_lag",)
    assert cal.check_free("joint", "pressure_lag") == ("pressure_lag",)  # no model given: names only


def test_a_zero_jacobian_column_is_dropped_from_the_covariance():
    """A parameter without effect is not determined (inf); the others keep the covariance of the problem without
    it; two identical columns fall back to the pseudo-inverse (finite, flagged singular)."""
    from mckibben.analysis.calibration.fit import _covariance

    rng = np.random.default_rng(0)
    a = rng.standard_normal((50, 2))
    jac = np.column_stack([a[:, 0], np.zeros(50), a[:, 1]])
    cov, determined, singular = _covariance(jac, 2.0)
    assert list(determined) == [True, False, True] and not singular
    assert np.isinf(cov[1, 1])
    assert cov[np.ix_([0, 2], [0, 2])] == pytest.approx(2.0 * np.linalg.inv(a.T @ a))
    cov, determined, singular = _covariance(np.column_stack([a[:, 0], a[:, 0]]), 1.0)
    assert singular and determined.all() and np.all(np.isfinite(cov))


def test_a_free_parameter_without_effect_leaves_the_others_their_intervals(real_fit):
    """gravity_zero does nothing without a link mass: its column is zero; before, every interval became inf."""
    spec, fit_part, _held, _fit = real_fit
    massless = cal.ModelSpec("joint", set_key(spec.text, "joint", "link_mass_kg", 0.0), "massless")
    fit = cal.calibrate([fit_part.excerpt(0.0, 8.0)], massless, free=["viscous", "gravity_zero"], starts=1,
                        max_evaluations=3, baseline=False)
    assert np.isinf(fit.intervals["gravity_zero"][1] - fit.intervals["gravity_zero"][0])
    lo, hi = fit.intervals["viscous"]
    assert 0.0 < lo < fit.values["viscous"] < hi < np.inf
    assert not fit.pinned["gravity_zero"] and any("`gravity_zero` has no effect" in n for n in fit.notes)


def test_the_autocorrelation_is_taken_per_signal_and_pooled():
    """Each pressure channel is one contiguous series of the residual vector (not interleaved with the other), and
    the effective sample size sums each series' n (1 - rho) / (1 + rho)."""
    from mckibben.analysis.calibration.fit import _residual, _series, effective_samples

    n = 200
    t = np.arange(n) * 0.01
    cmd = np.column_stack([np.where(t > 1.0, 3.0, 2.0), np.full(n, 2.0)]) * BAR
    lg = cal.CalibrationLog("j", "joint", t, cmd, np.zeros(n), np.full((n, 2), 2.0 * BAR), "joint-log")
    prob = _problem(cal.ModelSpec.from_preset("laas-elbow", "joint"), [lg], ["inertia"], use_pressures=True)
    assert _series(prob) == [n, n, n]
    sim = {"output": np.zeros(n), "pressures": np.column_stack([np.full(n, 2.1), np.full(n, 1.9)]) * BAR}
    r = _residual(prob, [sim])
    assert np.all(r[n:2 * n] > 0) and np.all(r[2 * n:] < 0)
    rng = np.random.default_rng(1)
    m, rho = 40000, 0.8
    ar = np.zeros(m)
    e = rng.standard_normal(m)
    for k in range(1, m):
        ar[k] = rho * ar[k - 1] + e[k]
    white = rng.standard_normal(m)
    expected = m * (1 - rho) / (1 + rho) + m
    assert effective_samples(np.concatenate([ar, white]), [m, m]) == pytest.approx(expected, rel=0.03)


def test_a_linear_parameter_is_pinned_by_its_own_absolute_tolerance():
    """mounting_offset 1.79 rad +- 0.3 rad was 'pinned' against 25 % of its value; against 0.02 rad it is not.
    An interval crossing the search's bound is said (not clipped)."""
    from mckibben.analysis.calibration.fit import pinning, to_z

    params = [cal.PARAMETERS["joint"]["mounting_offset"], cal.PARAMETERS["joint"]["pressure_threshold"]]
    assert params[0].pin_tol == 0.02 and params[1].pin_tol == 0.05
    values = {"mounting_offset": 1.79, "pressure_threshold": 0.02}
    intervals = {"mounting_offset": (1.49, 2.09), "pressure_threshold": (-0.01, 0.05)}
    x = np.array([to_z(p, values[p.name]) for p in params])
    lo = np.array([to_z(p, p.lo) for p in params])
    hi = np.array([to_z(p, p.hi) for p in params])
    pinned, notes = pinning(params, x, lo, hi, values, intervals, np.eye(2))
    assert pinned == {"mounting_offset": False, "pressure_threshold": True}
    assert any("`mounting_offset` is not pinned" in n and "+-0.02 rad" in n for n in notes)
    assert any("`pressure_threshold`: its 95 % interval -0.01 to 0.05 bar crosses" in n for n in notes)
    for kind in ("muscle", "joint"):
        assert all(p.pin_tol is not None and p.pin_tol > 0 for p in cal.PARAMETERS[kind].values() if not p.log)


def _write(path, text, encoding="utf-8"):
    path.write_text(text, encoding=encoding)
    return path


def test_csv_header_faults_and_bom(tmp_path):
    rows = [f"{0.01 * k:.2f},{2.0 if k < 50 else 3.0},2.0,{0.001 * k:.4f}" for k in range(100)]
    ok = "t_s,p1_bar,p2_bar,theta_rad\n" + "\n".join(rows) + "\n"
    lg = cal.read_csv_log(_write(tmp_path / "bom.csv", ok, "utf-8-sig"))
    assert lg.kind == "joint" and lg.t.size == 100
    with pytest.raises(DataError, match="names column `theta_rad` twice"):
        cal.read_csv_log(_write(tmp_path / "dup.csv", ok.replace("theta_rad\n", "theta_rad,theta_rad\n", 1)
                                .replace("\n0.", ",0\n0.")))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DataError, match="a header and no data rows"):
            cal.read_csv_log(_write(tmp_path / "head.csv", "t_s,p1_bar,p2_bar,theta_rad\n"))
    run = ["t_s,unix_s,x_ref_m,x_m,p_cmd_bar,p_meas_bar,lateness_s,overruns,fault"]
    run += [f"{0.01 * k:.2f},{1e9 + k},0.05,{0.0002 * k:.5f},{1.0 if k < 50 else 2.0},{1.0 if k < 50 else 1.9},"
            f"{'' if k % 7 else 'None'},0," for k in range(100)]
    lg = cal.read_csv_log(_write(tmp_path / "run.csv", "\n".join(run) + "\n"))
    assert lg.kind == "muscle" and lg.pressures[-1, 0] == pytest.approx(1.9 * BAR)
    run[60] = run[60] + "jump: x"
    with pytest.raises(DataError, match=r"faulted \(jump: x\)"):
        cal.read_csv_log(_write(tmp_path / "fault.csv", "\n".join(run) + "\n"))


def test_pressures_in_pa_are_refused_as_a_wrong_unit():
    with pytest.raises(DataError, match=r"`p1_bar` holds 300000 at row 101.*wrong unit\?"):
        cal.log_from_columns(_columns(p1_bar=np.where(np.arange(200) > 100, 3e5, 2.0)), name="pa.csv")


def test_friction_keys_of_a_file_that_gives_fk_in_newtons():
    """A file with fk_5bar_N: freeing the ratio writes fk_5bar_N = ratio * fs (no fk_over_fs beside it); moving
    F_s keeps F_k / F_s (fk_5bar_N scaled too)."""
    base = cal.ModelSpec.from_preset("rayon", "muscle")
    text = base.text.replace("fk_over_fs = 3.7", "fk_5bar_N = 111.0  # [S31] kinetic")
    spec = cal.ModelSpec("muscle", text, "fk")
    assert spec.values(["friction_fs", "friction_fk_ratio"]) == pytest.approx({"friction_fs": 30.0,
                                                                               "friction_fk_ratio": 3.7})
    for values, expect in (({"friction_fk_ratio": 2.0}, (30.0, 60.0)), ({"friction_fs": 60.0}, (60.0, 222.0)),
                           ({"friction_fs": 10.0, "friction_fk_ratio": 5.0}, (10.0, 50.0))):
        new = spec.with_values(values, {n: "[CAL] fitted" for n in values})
        fr = new.preset().friction
        assert (fr.f_s, fr.f_k) == pytest.approx(expect)
        assert "fk_over_fs" not in tomllib.loads(new.text)["friction"]
        assert "[S31] kinetic" in new.text


@pytest.mark.parametrize("header", ["[ muscle ]", '["muscle"]', "['muscle']"])
def test_set_key_finds_spaced_and_quoted_tables_and_keys_and_keeps_the_old_comment(header):
    text = (f"# head\n{header}  # m\n\"radius_m\" = 0.008   # [T1] initial radius\nk = 1.0\n\n"
            "[friction]\nfs_5bar_N = 1.0\n")
    out = set_key(text, "muscle", "radius_m", 0.009, "[CAL] fitted")
    doc = tomllib.loads(out)
    assert doc["muscle"] == {"radius_m": 0.009, "k": 1.0} and out.count("radius_m") == 1
    assert "radius_m = 0.009  # [CAL] fitted  # [T1] initial radius" in out
    again = set_key(out, "muscle", "radius_m", 0.01, "[CAL] refitted")
    assert "# [CAL] refitted  # [T1] initial radius" in again and "[CAL] fitted" not in again
    assert set_key(text, "muscle", "k", 1.2).splitlines()[3] == "k = 1.2"


def test_calibrate_refuses_a_negative_seed():
    lg = cal.log_from_columns(_columns())
    joint = cal.ModelSpec.from_preset("laas-elbow", "joint")
    for seed in (-1, 1.5, True):
        with pytest.raises(ParameterError, match="`seed` must be a whole number from 0 to"):
            cal.calibrate([lg], joint, seed=seed)
    for starts in (0, 10 ** 9):
        with pytest.raises(ParameterError, match=f"`starts` must be a whole number from 1 to 100; got {starts}"):
            cal.calibrate([lg], joint, starts=starts)


def test_a_diverged_replay_of_the_fitted_model_has_an_infinite_rms(real_fit, monkeypatch):
    from mckibben.analysis.calibration import fit as F

    spec, fit_part, _held, _fit = real_fit
    prob = _problem(spec, [fit_part], ["inertia"])
    real = F.simulate_logs(spec, [fit_part], pressures=False)
    broken = [[dict(real[0][0], output=np.where(fit_part.t > 20.0, np.nan, real[0][0]["output"]))]]
    monkeypatch.setattr(F, "simulate_logs", lambda *a, **k: broken)
    rms, notes = F._fitted_rms(prob, spec)
    assert rms[fit_part.name] == np.inf and "diverged" in notes[0]


def test_the_baseline_starts_where_the_model_does(real_fit):
    """Both from the mean of the first samples while the commands hold, not from a single noisy sample."""
    from mckibben.analysis.baseline import LinearBaseline
    from mckibben.analysis.calibration.fit import initial_state_of

    spec, _fit_part, held, _fit = real_fit
    bl = LinearBaseline(den=(10.73, 84.23, 366.0), num=((0.0, 0.0, 207.1e-5), (0.0, 0.0, -207.1e-5)), delay_s=0.0,
                        input_offsets=(2e5, 2e5), output_offset=0.5, input_names=("p1_Pa", "p2_Pa"),
                        output_name="theta_rad")
    noisy = cal.CalibrationLog(held.name, "joint", held.t, held.commands,
                               held.output + np.where(np.arange(held.t.size) == 0, 0.05, 0.0), None, held.layout)
    v = cal.validate(spec, [noisy], baseline=bl)
    x0, _p0 = initial_state_of(spec.plant(), noisy, 1.0, 0.0)
    assert x0 != pytest.approx(noisy.output[0], abs=1e-3)
    assert v.traces[noisy.name]["baseline"][0] == pytest.approx(x0, abs=1e-12)


def test_the_api_refuses_wrong_types_and_shapes_by_name():
    """What a notebook user may pass by mistake: one log without a list, a preset name for a spec, columns of
    another length, no faults sequence, a baseline that is not one."""
    joint = cal.ModelSpec.from_preset("laas-elbow", "joint")
    lg = cal.log_from_columns(_columns())
    one, listed = cal.validate(joint, lg, baseline=None), cal.validate(joint, [lg], baseline=None)
    assert one.pooled == listed.pooled and one.logs == listed.logs  # a single log is a list of one
    for bad, match in (("laas-elbow", "`spec` must be a ModelSpec"), (None, "`spec` must be a ModelSpec")):
        with pytest.raises(ParameterError, match=match):
            cal.validate(bad, [lg])
        with pytest.raises(ParameterError, match=match):
            cal.calibrate([lg], bad)
    with pytest.raises(ParameterError, match="`baseline` must be 'stored', a LinearBaseline or None"):
        cal.validate(joint, [lg], baseline="foo")
    with pytest.raises(DataError, match="`logs` must be a sequence of CalibrationLog"):
        cal.simulate_logs(joint, None)
    with pytest.raises(ParameterError, match="`specs` must be a ModelSpec or a non-empty sequence"):
        cal.simulate_logs([], [lg])
    with pytest.raises(DataError, match="joint log cannot calibrate a muscle"):
        cal.simulate_logs(cal.ModelSpec.from_preset("rayon", "muscle"), [lg])
    with pytest.raises(DataError, match=r"column `theta_rad` must hold one number per sample of `t_s` \(200\); got 195"):
        cal.log_from_columns(_columns(theta_rad=np.zeros(195)))
    with pytest.raises(DataError, match=r"column `theta_rad` must be a 1-D sequence of numbers; got shape \(200, 2\)"):
        cal.log_from_columns(_columns(theta_rad=np.zeros((200, 2))))
    with pytest.raises(DataError, match="`faults` must be a sequence"):
        cal.log_from_columns(_columns(), faults=None)


def test_with_values_checks_names_numbers_and_one_line_comments():
    spec = cal.ModelSpec.from_preset("rayon", "muscle")
    for values, match in (({"k": "abc"}, r"`values\['k'\]` must be a finite number"),
                          ({"k": None}, r"`values\['k'\]` must be a finite number"),
                          ({"foo": 1.0}, "`values` names an unknown muscle parameter 'foo'"),
                          (None, "`values` must be a dict")):
        with pytest.raises(ParameterError, match=match):
            spec.with_values(values)
    with pytest.raises(ParameterError, match="one line of text"):
        spec.with_values({"k": 1.2}, comments={"k": "a\n[evil]\nx=1"})
    assert "[evil]" not in spec.with_values({"k": 1.2}, comments={"k": "fitted"}).text


def test_paths_free_names_flags_and_signals_of_the_wrong_type_are_refused(tmp_path):
    joint = cal.ModelSpec.from_preset("laas-elbow", "joint")
    lg = cal.log_from_columns(_columns())
    with pytest.raises(DataError, match="`path` of a log must be a file path"):
        cal.read_csv_log(None)
    with pytest.raises(PresetError, match="must be a file path"):
        cal.ModelSpec.from_file(3)
    for free in (None, 5, [1, 2]):
        with pytest.raises(ParameterError, match="`free` must be parameter names"):
            cal.check_free("joint", free)
    with pytest.raises(ParameterError, match="`use_pressures` must be True or False"):
        cal.calibrate([lg], joint, use_pressures="no")
    with pytest.raises(ParameterError, match="`progress` must be a callable"):
        cal.calibrate([lg], joint, progress=5)
    for y in (np.ones((10, 10)), "abc", None):
        with pytest.raises(DataError, match="`y` must be a 1-D sequence"):
            cal.noise_level(y)
    big = tmp_path / "big.csv"
    big.write_text("t_s,p1_bar,p2_bar,theta_rad\n" + "0," * 3 + "x" * 200_000 + "\n")
    with pytest.raises(DataError, match="not a CSV the reader can parse"):
        cal.read_csv_log(big)
