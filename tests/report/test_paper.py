"""The paper-vs-ours verdicts are computed from measured numbers."""

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.reference import StepSequence
from mckibben.experiments import section3 as s3
from mckibben.report import paper
from mckibben.sim.engine import SimulationResult

LO, HI, T_UP, T_DOWN, T_END = 0.02, 0.09, 2.0, 6.0, 14.0


def _result(x, t):
    n = t.size
    ref = StepSequence((0.0, T_UP, T_DOWN), (LO, HI, LO))
    return SimulationResult(
        t=t, x=x, v=np.gradient(x, t), u=np.zeros(n), z=np.zeros(n), x_ref=ref.value(t),
        mode=np.zeros(n, dtype=np.int8),
        counters={"stick_slip_transitions": 0, "hard_stop_contacts": 0, "rest_landings": 0},
        plant=mk.MusclePlant.from_ratios(), controller=mk.IntegralController(k_i=10.0), method="hybrid",
        dt=float(t[1] - t[0]),
    )


def _experiment(ringing: bool):
    """Starts at the lower level, rises as a first-order lag, falls and is recaptured."""
    t = np.arange(0, int(T_END / 1e-3) + 1) * 1e-3
    x = np.full(t.size, LO)
    up = (t >= T_UP) & (t < T_DOWN)
    x[up] = HI + (LO - HI) * np.exp(-(t[up] - T_UP) / 0.3)
    down = t >= T_DOWN
    tau = t[down] - T_DOWN
    x_fall = x[up][-1]
    if ringing:  # dips below 2 cm, then comes back up to about 2.9 cm before settling
        x[down] = LO + (x_fall - LO) * np.exp(-0.8 * tau) * np.cos(2.2 * tau)
    else:
        x[down] = LO + (x_fall - LO) * np.exp(-tau / 0.3)
    run = s3.step_run(_result(x, t), load_kg=1.0, step=(LO, HI), times=(T_UP, T_DOWN))
    return s3.StepExperiment("synthetic", "rayon", (LO, HI), 10.0, (T_UP, T_DOWN, T_END), (run,)), x


def _row(rows, claim):
    return next(v for v in rows if v.claim.startswith(claim))


def test_ringing_recapture_is_not_reproduced():
    ex, x = _experiment(ringing=True)
    fall = ex.runs[0].fall
    peak = x[np.argmax(x[ex.runs[0].result.t >= T_DOWN] <= LO) + int(T_DOWN / 1e-3):].max()
    assert fall.rebound_m == pytest.approx(peak - LO)
    row = _row(paper.step_verdicts(ex, ex, ex, ex), "No or almost no overshoot")
    assert row.verdict != paper.REPRODUCED
    assert "recapture after the descent" in row.why
    assert f"peak {peak * 100:.2f} cm for a 2 cm target" in row.why
    assert "recapture after the descent: largest rebound" in row.ours


def test_clean_steps_are_reproduced():
    ex, _ = _experiment(ringing=False)
    rows = paper.step_verdicts(ex, ex, ex, ex)
    assert _row(rows, "No or almost no overshoot").verdict == paper.REPRODUCED
    assert _row(rows, "Stable at every load").verdict == paper.REPRODUCED
    # The same first-order rise everywhere: its t95 (0.3 ln 20 = 0.9 s) against "about 1 s" and "about 2 s".
    t95 = _row(rows, "Rayon 95 % response time")
    assert t95.verdict == paper.DIFFERS and "ours 0.899 s vs paper 2 s" in t95.why


def test_judge_value_names_both_numbers():
    assert paper.judge_value(2.1, 2.0) == (paper.REPRODUCED, "")
    v, why = paper.judge_value(4.15, 2.0, unit=" s", cause="slower twin")
    assert v == paper.DIFFERS and why == "ours 4.15 s vs paper 2 s: slower twin"
    v, why = paper.judge_value(None, 2.0, unit=" s", cause="c")
    assert v == paper.DIFFERS and "not measured" in why


def test_judge_values_trend():
    pairs = [("light", 1.1, 1.0), ("heavy", 4.1, 2.0)]
    v, why = paper.judge_values(pairs, unit=" s", cause="c", trend_holds=True)
    assert v == paper.TREND and why == "heavy: ours 4.1 s vs paper 2 s: c"
    assert paper.judge_values(pairs, unit=" s", cause="c")[0] == paper.DIFFERS
    assert paper._rises([1.0, 2.0]) and not paper._rises([2.0, 1.0]) and not paper._rises([1.0, None]) and not paper._rises([1.0])


def test_judge_range():
    assert paper.judge_range(-0.6, 0.35, -0.7, 0.4, tol=0.1, unit=" cm", cause="c")[0] == paper.REPRODUCED
    v, why = paper.judge_range(-1.4, 0.8, -0.7, 0.4, tol=0.1, unit=" cm", cause="lag")
    assert v == paper.DIFFERS and "[-1.40, +0.80] cm vs paper [-0.70, +0.40] cm (2.0x as wide): lag" == why[5:]


def test_every_verdict_row_has_a_reason_when_it_differs():
    ex, _ = _experiment(ringing=True)
    for row in paper.step_verdicts(ex, ex, ex, ex):
        assert row.verdict in (paper.REPRODUCED, paper.DIFFERS, paper.PARTLY, paper.TREND)
        assert (row.verdict == paper.REPRODUCED) == (row.why == "")


def _curve(label, *, settled, diverged=False, overshoot=1.0):
    from mckibben.analysis.metrics import StepMetrics
    from mckibben.experiments.fig1 import Curve

    t = np.linspace(0, 10, 11)
    m = StepMetrics(0.07, 0.07, overshoot, 1.0 if settled else None, -4e-3, 0.0, 0.07, False, False, settled, 0,
                    diverged)
    return Curve(label, "load_ratio", 0.0, _result(np.full(t.size, 0.07), t), m)


def test_fig1b_verdict_follows_the_measured_settling():
    from mckibben.experiments.fig1 import Figure1Panel

    ok = Figure1Panel("fig1b", "b", (_curve("r_M = 0.1", settled=True),))
    assert paper._fig1b_row(ok).verdict == paper.REPRODUCED
    ringing = Figure1Panel("fig1b", "b", (_curve("r_M = 0.01", settled=False, overshoot=32.0),
                                          _curve("r_M = 0.1", settled=True)))
    row = paper._fig1b_row(ringing)
    assert row.verdict == paper.PARTLY and row.why.startswith("r_M = 0.01: overshoot 32.0 %, error at the end -4.00 mm")
    assert "not settled in 10 s: r_M = 0.01" in row.ours
    bad = Figure1Panel("fig1b", "b", (_curve("r_M = 0.01", settled=False, diverged=True),))
    assert paper._fig1b_row(bad).verdict == paper.DIFFERS


def test_step_table_row_of_a_run_that_starts_at_its_lower_level():
    ex, x = _experiment(ringing=True)
    line, row = paper._step_row(ex, "fig6a", ex.runs[0])
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[4] == "-"  # no approach from rest: zero-size segment, no number invented
    assert float(cells[-1]) == pytest.approx(ex.runs[0].fall.rebound_m * 1e3, abs=0.05)
    assert np.isnan(row["approach_overshoot_pct"])


def _single_effect(runs):
    ex, _ = _experiment(ringing=True)
    long_ = s3.StepExperiment(ex.name, ex.preset, ex.step, ex.k_i, ex.times, tuple(runs(ex.runs[0])))
    return paper._single_effect_row(long_)


def test_single_effect_is_partly_reproduced_when_some_descents_are_not_open_loop():
    import dataclasses

    def light_and_heavy(run):
        assert run.open_loop_s > 0.0 and run.undershoot_m > 0.0 and run.fall.settled
        heavy = dataclasses.replace(run, load_kg=15.0, open_loop_s=0.0)
        return run, heavy

    row = _single_effect(light_and_heavy)
    assert row.verdict == paper.PARTLY
    assert row.ours.startswith("1 of 2 long-step runs")
    assert row.why.startswith("command never at 0 after the falling edge at 15 kg vs paper open-loop")
    assert _single_effect(lambda run: (run, run)).verdict == paper.REPRODUCED
    closed = _single_effect(lambda run: (dataclasses.replace(run, open_loop_s=0.0),))
    assert closed.verdict == paper.DIFFERS and "0 open-loop descents" in closed.why


def _sines(rayon_cm, plastic_cm, metal_cm):
    from types import SimpleNamespace as NS

    def ex(preset, errors_cm):
        return NS(preset=preset, runs=[NS(load_kg=float(i + 1), max_abs_error_m=e / 100) for i, e in
                                       enumerate(errors_cm)])

    return ex("rayon", rayon_cm), ex("plastic", plastic_cm), ex("metal", metal_cm)


def test_smaller_error_than_rayon_is_judged_on_every_run():
    row = paper._smaller_than_rayon_row(*_sines([1.05, 1.8], [0.6, 0.95], [0.5, 1.02]))
    assert row.verdict == paper.REPRODUCED and row.figure == "Fig. 10c"
    assert row.ours == "largest absolute error: plastic up to 0.95 cm, metal up to 1.02 cm; rayon at least 1.05 cm"
    row = paper._smaller_than_rayon_row(*_sines([1.05, 1.8], [0.6, 0.95], [0.5, 1.2]))
    assert row.verdict == paper.DIFFERS
    assert row.why.startswith("not smaller than rayon's best run: metal 2 kg 1.20 cm:")


def test_no_verdict_cell_breaks_the_markdown_table():
    ex, _ = _experiment(ringing=True)
    import dataclasses

    partly = _single_effect(lambda run: (run, dataclasses.replace(run, load_kg=15.0, open_loop_s=0.0)))
    assert partly.verdict == paper.PARTLY
    rows = [*paper.step_verdicts(ex, ex, ex, ex), partly, paper._smaller_than_rayon_row(*_sines([1.05], [0.6], [1.2]))]
    for row in rows:
        for cell in (row.claim, row.figure, row.paper, row.ours, row.verdict, row.why):
            assert "|" not in cell, cell
