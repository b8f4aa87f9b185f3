"""The controller comparison (issue 17): equal tuning budgets, the objective, the matrix, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mckibben.sim.batch as batch_mod
from mckibben import simulate
from mckibben.errors import ParameterError
from mckibben.experiments import compare as C


def _counting(monkeypatch):
    """Count the runs of every batch call, by controller class."""
    calls: list[tuple[str, int]] = []
    real = batch_mod.simulate_batch

    def counted(plants, controllers, *args, **kwargs):
        calls.append((type(list(controllers)[0]).__name__, len(list(plants))))
        return real(plants, controllers, *args, **kwargs)

    monkeypatch.setattr(batch_mod, "simulate_batch", counted)
    return calls


def test_every_contender_gets_the_same_budget(monkeypatch):
    calls = _counting(monkeypatch)
    sp = C.study_plant("textile")
    used = {}
    for c in ("integral", "pi", "pid", "smc"):
        before = len(calls)
        tr = C.tune(sp, c, budget=12, seed=1)
        used[c] = sum(n for _, n in calls[before:])
        assert tr.simulations == used[c]
        assert tr.gains is not None and math.isfinite(tr.objective)
    assert set(used.values()) == {12}


def test_the_conditions_change_what_they_say():
    """Load scales the masses (and the joint's inertia) and the hand's force; 10 ms on a 10 ms plant is the
    nominal run, so it does not apply there."""
    joint = C.study_plant("joint")
    a, b = joint.plant(), joint.plant(load=1.5)
    assert b.joint.inertia == pytest.approx(1.5 * a.joint.inertia)
    assert b.joint.gravity_torque == pytest.approx(1.5 * a.joint.gravity_torque)
    twin = C.study_plant("rayon-5kg")
    assert twin.plant(load=0.5).load_mass == pytest.approx(2.5)
    f = C._force(twin, C.LOAD_END, 0.5)
    assert f.max() == pytest.approx(0.5 * twin.catch) and twin.catch == pytest.approx(twin.plant().weight)
    assert twin.plant(friction=2.0).friction.f_s == pytest.approx(2 * twin.plant().friction.f_s)
    assert C._not_applicable(twin, "steps", "pi", "period_10ms", {"pi": C.Tuned("", "pi", {}, 0, 0, 0, 0)}, 0.01)
    textile = C.study_plant("textile")
    assert not C._not_applicable(textile, "steps", "pi", "period_10ms", {"pi": C.Tuned("", "pi", {}, 0, 0, 0, 0)}, 0.01)
    slow = C.condition_setup(textile, "period_100ms")
    assert slow.period == pytest.approx(0.1) and (slow.load, slow.friction, slow.sensor) == (1.0, 1.0, None)
    assert C.condition_setup(textile, "delay_20ms").sensor.delay == pytest.approx(0.02)
    heavy = C.condition_setup(twin, "load_x1.5")
    assert (heavy.load, heavy.friction, heavy.period) == (1.5, 1.0, twin.period)
    assert C.condition_setup(twin, "friction_x2").friction == 2.0
    setup = C.task_setup(twin, "load")
    assert setup.t_end == C.LOAD_END and setup.x0 == twin.start and setup.reference.value(0.0) == twin.hold
    box = C.search_space("smc", twin)
    assert box.names[0] == "u_0" and not box.log[0] and box.log[1:].all() and box.lo.shape == box.hi.shape == (5,)


def test_tuning_is_reproducible_and_its_gains_hold_on_an_independent_run():
    sp = C.study_plant("textile")
    a = C.tune(sp, "pi", budget=12, seed=3)
    assert C.tune(sp, "pi", budget=12, seed=3).gains == a.gains
    assert C.tune(sp, "pi", budget=12, seed=4).gains != a.gains
    ref, t_end, x0 = C.task_setup(sp, "steps")
    for gains in (a.gains, C._margin_gains("pi", a.gains)):
        res = simulate(sp.plant(), C.make_contender("pi", gains, sp), ref, t_end=t_end, dt=C.DT, x0=x0)
        assert not res.diverged
    res = simulate(sp.plant(), C.make_contender("pi", a.gains, sp), ref, t_end=t_end, dt=C.DT, x0=x0)
    assert C.objective(res.t, res.x, ref.value(res.t)) == pytest.approx(a.objective, rel=1e-12)
    with pytest.raises(ParameterError, match="budget"):
        C.tune(sp, "pi", budget=10.0)


def test_the_richer_boxes_contain_the_integral_law():
    """PI and PID reach gains small enough to act as the integral law alone (k_p, k_d down to 1e-3 of a
    stroke's natural scale), with the same k_i box."""
    sp = C.study_plant("rayon-5kg")
    _, lo_i, hi_i, _ = C.search_space("integral", sp)
    for c in ("pi", "pid"):
        names, lo, hi, log = C.search_space(c, sp)
        k = names.index("k_i")
        assert lo[k] == lo_i[0] and hi[k] == hi_i[0]
        assert all(log)
        assert lo[names.index("k_p")] * sp.stroke <= 1e-3 * (1 + 1e-12)  # 0.1 % of the command over the stroke


def test_objective_of_a_first_order_response_is_its_time_constant():
    """IAE / |step| of x = x_to - step exp(-t/tau) is tau (no overshoot): J = sum of the taus."""
    dt, tau = 1e-3, 0.3
    t = np.arange(0, 12.0 + dt / 2, dt)
    x_ref = np.where(t < 6.0, 0.05, 0.02)
    x = np.where(t < 6.0, 0.05 * (1 - np.exp(-t / tau)), 0.02 + 0.03 * np.exp(-(t - 6.0) / tau))
    x_ref[0] = 0.0
    x[0] = 0.0
    assert C.objective(t, x, x_ref) == pytest.approx(2 * tau, rel=2e-3)
    bump = x + np.where(t >= 6.0, -0.003 * np.exp(-((t - 8.0) ** 2)), 0.0)  # 10 % undershoot on the way down
    assert C.objective(t, bump, x_ref) > 2 * tau + C.OVERSHOOT_WEIGHT_S * 9.0
    assert C.objective(t, np.where(t > 3, np.nan, x), x_ref) == math.inf


@pytest.fixture(scope="module")
def quick(quick_study):
    """The quick study with the integral, PI and policy contenders, nominal, 20 ms delay and 100 ms period
    (tests/conftest.py: computed once for the session)."""
    assert tuple(quick_study.meta["contenders"]) == ("integral", "pi", "policy")
    assert tuple(quick_study.meta["conditions"]) == ("nominal", "delay_20ms", "period_100ms")
    return quick_study


def test_the_quick_matrix_is_complete_and_typed(quick):
    r = quick.results
    keys = list(zip(r["plant"], r["contender"], r["task"], r["condition"]))
    assert len(keys) == len(set(keys)) == len(quick)
    for sp_name in C.QUICK["plants"]:
        sp = C.study_plant(sp_name)
        for task in set(C.QUICK["tasks"]) & set(sp.tasks):
            for c in ("integral", "pi", "policy"):
                for cond in ("nominal", "delay_20ms", "period_100ms"):
                    assert (sp_name, c, task, cond) in keys
    assert r["applicable"].dtype == bool and r["hunting_cycles"].dtype == np.int64
    na = ~r["applicable"]
    assert np.all([len(n) > 0 for n in r["note"][na]])
    assert np.all(np.isnan(r["score"][na]))
    # the policy runs on the rayon twin at its own period only, and says why elsewhere
    pol = r["contender"] == "policy"
    assert np.all(r["applicable"][pol] == ((r["plant"][pol] == "rayon-5kg") & (r["condition"][pol] != "period_100ms")))
    # no load to catch on the phenomenological plant
    assert not np.any(r["applicable"][(r["plant"] == "textile") & (r["task"] == "load")])
    assert quick.meta["simulations"] == quick.meta["tuning_simulations"] + int(r["applicable"].sum())
    assert set(quick.gains["simulations"][quick.gains["contender"] != "policy"]) == {C.QUICK["budget"]}
    # hunting is measured on the steps and load runs only
    measured = r["hunting_cycles"] >= 0
    assert not np.any(measured & np.char.startswith(r["task"].astype(str), "sine"))
    assert np.all(measured[r["applicable"] & ~r["diverged"] & (r["task"] == "steps")])


def test_the_quick_matrix_measures_what_it_says(quick):
    r = quick.results
    ok = r["applicable"] & ~r["diverged"]
    steps = ok & (r["task"] == "steps")
    assert np.all(np.isfinite(r["score"][steps])) and np.all(r["overshoot_pct"][steps] >= 0)
    sine = ok & (r["task"] == "sine_0.2Hz")
    assert np.all(r["tracking_max"][sine] >= r["tracking_rms"][sine]) and np.all(r["tracking_rms"][sine] > 0)
    load = ok & (r["task"] == "load")
    assert np.all(r["perturbation_peak"][load] > 0)
    twin = ok & (r["plant_kind"] == "twin")
    assert np.all(r["air_g"][twin] > 0)
    assert np.all(np.isnan(r["air_g"][ok & (r["plant_kind"] == "muscle")]))
    # the nominal row of the steps task is the tuning run: its score is the tuned objective
    for k in np.flatnonzero(steps & (r["condition"] == "nominal") & (r["contender"] != "policy")):
        g = (quick.gains["plant"] == r["plant"][k]) & (quick.gains["contender"] == r["contender"][k])
        assert r["score"][k] == pytest.approx(float(quick.gains["objective"][g][0]), rel=1e-12)
    assert set(quick.overlays) == set(C.QUICK["plants"])


@pytest.mark.parametrize("kwargs, word", [
    (dict(plants="textile,nope"), "plant"),
    (dict(contenders=("pi", "pi")), "contenders"),
    (dict(contenders=("policy",)), "policy"),
    (dict(tasks=("steps", "sine_3Hz")), "task"),
    (dict(conditions=("windy",)), "condition"),
    (dict(budget=7), "budget"),
    (dict(budget=0), "budget"),
    (dict(budget=9.5), "budget"),
    (dict(seed=-1), "seed"),
    (dict(seed=1.5), "seed"),
    (dict(plants="textile", tasks="sine_1Hz"), "tasks"),
])
def test_bad_settings_are_refused_by_name(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        C.run_study(quick=True, **kwargs)


def test_the_box_search_keeps_every_candidate_by_name_and_returns_the_best_admissible():
    """On a known objective (no simulation): J = |log10 k - log10 2|, admissible where k < 5."""
    def score(gains):
        k = np.array([g["k"] for g in gains])
        return np.abs(np.log10(k) - np.log10(2.0)), k < 5.0

    found = C.search_box(("k",), np.array([0.01]), np.array([100.0]), np.array([True]), score, budget=40,
                         rng=np.random.default_rng(1))
    assert len(found.candidates) == sum(C._stage_sizes(40)) and found.simulations == 2 * len(found.candidates)
    ok = [c for c in found.candidates if c.admissible]
    assert all(c.gains["k"] < 5.0 for c in ok) and found.admissible == len(ok)
    best = min(ok, key=lambda c: c.objective)
    assert found.gains == pytest.approx(best.gains) and found.objective == best.objective
    assert abs(found.gains["k"] / 2.0 - 1.0) < 0.1
