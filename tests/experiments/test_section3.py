"""Figs. 6-10 on the twin: the trends the paper reports."""

import numpy as np
import pytest

from mckibben.experiments import section3 as s3


@pytest.fixture(scope="module")
def steps():
    long_, short = s3.fig6()
    return {"long": long_, "short": short, "plastic": s3.fig7(), "metal": s3.fig8()}


def test_every_load_settles_without_overshoot(steps):
    for ex in steps.values():
        assert ex.all_settled, ex.name
        for r in ex.runs:
            assert r.rise.overshoot_pct <= 2.0
            assert not r.result.diverged


def test_response_time_grows_with_load(steps):
    for key in ("long", "short", "plastic", "metal"):
        t95 = [r.rise.t95_s for r in steps[key].runs]
        assert all(np.diff(t95) > 0), key
    # Plastic and metal: about 1 s (Section 3.2).
    for key in ("plastic", "metal"):
        assert all(0.3 < r.rise.t95_s < 2.0 for r in steps[key].runs)


def test_metal_is_more_accurate_than_rayon(steps):
    worst_metal = max(r.accuracy_m for r in steps["metal"].runs)
    worst_rayon = max(r.accuracy_m for ex in (steps["long"], steps["short"]) for r in ex.runs)
    assert worst_metal < worst_rayon
    assert worst_rayon < 0.5e-3


def test_falling_edge_is_open_loop_then_recaptured(steps):
    light = steps["long"].runs[0]
    assert light.open_loop_s > 0.1  # command clipped at 0: single effect
    assert light.undershoot_m > 5e-3  # falls below the lower level, nothing brakes it
    for ex in steps.values():
        for r in ex.runs:
            assert r.recapture_s is not None and r.recapture_s < 5.0
            assert abs(r.result.x[-1] - ex.step[0]) < 1e-3


def test_window_slices_a_result(steps):
    res = steps["long"].runs[0].result
    w = s3.window(res, 8.0, 20.0)
    assert w.t[0] == pytest.approx(8.0) and w.t[-1] == pytest.approx(20.0)
    assert w.x.size == w.t.size == w.extras["p_muscle_bar"].size


def test_sine_tracking():
    ex = s3.fig9a(loads=(1.0, 5.0, 12.5))
    assert ex.gain_factor == 2.0  # the paper's retune factor holds on the rayon twin
    errs = [r.max_abs_error_m for r in ex.runs]
    assert errs[0] < 0.015
    assert all(np.diff(errs) > 0)  # ours grows with load (the paper's does not; see the report)
    for r in ex.runs:
        assert r.error_min_m < 0 < r.error_max_m
        assert 0.0 <= r.peak_lag_periods <= 0.5
    p, m = s3.fig10(loads=(0.5, 2.0))
    for e in (p, m):
        assert e.gain_factor in s3.SINE_GAIN_FACTORS
        for r in e.runs:
            assert r.max_abs_error_m < 0.015


def test_sine_retune_avoids_hunting_at_the_hold():
    ex = s3.sine_experiment("metal", frequency=0.2, range_m=(0.01, 0.05), loads=(1.0,), k_i=2.0 * 46.7)
    hunting = not s3._holds_still(ex.runs[0].result, 0.01, 0.05, 8.0)
    tuned = s3.sine_experiment("metal", frequency=0.2, range_m=(0.01, 0.05), loads=(1.0,))
    assert hunting  # twice the step gain makes the metal twin hunt at 1 cm
    assert s3._holds_still(tuned.runs[0].result, 0.01, 0.05, 8.0)


@pytest.mark.parametrize("preset, load, freq, rng", [
    ("rayon", 5.0, 0.1, (0.02, 0.09)),
    ("metal", 1.0, 0.2, (0.01, 0.05)),
])
def test_perturbation_is_rejected(preset, load, freq, rng):
    run = s3.perturbation_experiment(preset, load_kg=load, frequency=freq, range_m=rng)
    assert run.stable
    assert run.peak_after_release_m > 5e-3  # a real disturbance
    assert run.recovery_s is not None and run.recovery_s < 5.0
    before = run.disturbed.t < run.catch[0]
    np.testing.assert_array_equal(run.deviation[before], 0.0)


def test_every_step_run_is_cut_into_approach_rise_and_fall(steps):
    for ex in steps.values():
        t_up, t_down, _ = ex.times
        lo, hi = ex.step
        for r in ex.runs:
            segs = r.segments
            assert [s.t_start_s for s in segs] == pytest.approx([0.0, t_up, t_down])
            assert [s.x_to_m for s in segs] == pytest.approx([lo, hi, lo])
            # The rising step's numbers are segment 1's, the descent's are segment 2's.
            assert r.rise.t95_s == segs[1].t95_s and r.rise.settled == segs[1].settled
            assert r.rise.overshoot_pct == pytest.approx(segs[1].overshoot_pct)
            after = r.result.t >= t_down
            assert r.undershoot_m == pytest.approx(max(0.0, lo - r.result.x[after].min()))
            assert r.recapture_s == r.fall.t95_s


def test_recapture_after_the_descent_is_measured_for_ringing(steps):
    light = steps["long"].runs[0]
    lo = steps["long"].step[0]
    x = light.result.x[light.result.t >= steps["long"].times[1]]
    first_below = np.argmax(x <= lo)
    assert light.fall.rebound_m == pytest.approx(x[first_below:].max() - lo)
    # Whatever the numbers, the worst segment of the run is found and reported with its index.
    worst = max(light.segments.segments, key=lambda s: s.overshoot_pct)
    assert light.segments.summary.worst_overshoot_segment == worst.index


def test_sine_run_has_only_the_hold_as_a_step_segment():
    ex = s3.sine_experiment("metal", frequency=0.2, range_m=(0.01, 0.05), loads=(1.0,), k_i=46.7, periods=2)
    segs = ex.runs[0].segments
    assert len(segs) == 1 and segs[0].x_to_m == 0.01 and segs[0].t_end_s == pytest.approx(8.0, abs=2e-3)
    assert segs.summary.varying_s == pytest.approx(2 / 0.2, abs=2e-3)


def test_perturbation_counts_extra_rest_landings():
    run = s3.perturbation_experiment("metal", load_kg=1.0, frequency=0.2, range_m=(0.01, 0.05))
    c_d, c_n = run.disturbed.counters, run.nominal.counters
    assert run.extra_rest_landings == c_d["rest_landings"] - c_n["rest_landings"]
