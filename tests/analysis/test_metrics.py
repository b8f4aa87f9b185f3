import numpy as np
import pytest

import mckibben as mk
from mckibben.analysis import step_metrics
from mckibben.sim.engine import SimulationResult
from tests.helpers import section22


def _fake(x, t, x_ref=0.07, k_i=10.0, z=None):
    n = t.size
    return SimulationResult(
        t=t, x=x, v=np.gradient(x, t), u=np.zeros(n), z=np.zeros(n) if z is None else z,
        x_ref=np.full(n, x_ref), mode=np.zeros(n, dtype=np.int8),
        counters={"stick_slip_transitions": 0, "hard_stop_contacts": 0, "rest_landings": 0},
        plant=section22(), controller=mk.IntegralController(k_i=k_i), method="hybrid", dt=t[1] - t[0],
    )


def test_first_order_response_t95_analytic():
    t = np.linspace(0, 10, 100001)
    tau = 0.5
    x = 0.07 * (1 - np.exp(-t / tau))
    m = step_metrics(_fake(x, t), x_target=0.07)
    assert m.t95_s == pytest.approx(-tau * np.log(0.05), abs=2e-4)
    assert m.overshoot_pct == 0.0
    assert m.steady_state_error_m == pytest.approx(0.07 * np.exp(-20), abs=1e-12)
    assert m.settled and not m.saturated


def test_overshoot_and_error_range():
    t = np.linspace(0, 10, 10001)
    x = 0.07 * (1 - np.exp(-t) * np.cos(3 * t))
    m = step_metrics(_fake(x, t), x_target=0.07)
    peak = (x.max() - 0.07) / 0.07 * 100
    assert m.overshoot_pct == pytest.approx(peak)
    assert m.tracking_error_max_m == pytest.approx(0.07)
    assert m.tracking_error_min_m == pytest.approx(0.07 - x.max())


def test_not_settled_flag():
    t = np.linspace(0, 10, 1001)
    x = 0.07 + 0.01 * np.sin(2 * t)
    m = step_metrics(_fake(x, t), x_target=0.07, x_start=0.0)
    assert m.t95_s is None and m.not_settled


def test_same_start_and_target_is_refused():
    t = np.linspace(0, 1, 11)
    with pytest.raises(mk.ParameterError, match="`x_target` must differ from `x_start`"):
        step_metrics(_fake(np.zeros(11), t), x_target=0.0)


# ---- segments -----------------------------------------------------------------------------

from mckibben.analysis.metrics import LEVEL_TOLERANCE_M, SETTLING_BAND, segment_metrics  # noqa: E402
from mckibben.control.reference import Sinusoid, StepSequence  # noqa: E402


def _run(t, x, ref, mode=None):
    r = _fake(x, t)
    r = r.__class__(**{**r.__dict__, "x_ref": np.asarray(ref.value(t), dtype=float)})
    if mode is not None:
        r = r.__class__(**{**r.__dict__, "mode": mode})
    return r


def _first_order(t, levels, times, tau, x0=0.0):
    """Exact first-order response to a staircase (each segment starts where the last ended)."""
    x = np.empty_like(t)
    start = x0
    edges = list(times) + [np.inf]
    for i, lvl in enumerate(levels):
        sel = (t >= edges[i]) & (t < edges[i + 1])
        x[sel] = lvl + (start - lvl) * np.exp(-(t[sel] - edges[i]) / tau)
        start = x[sel][-1] if sel.any() else start
    return x


def test_each_segment_measured_from_its_own_start_and_step():
    t = np.linspace(0, 30, 30001)
    ref = StepSequence((0.0, 8.0, 20.0), (0.02, 0.09, 0.02))
    tau = 0.4
    x = _first_order(t, ref.levels, ref.times, tau)
    segs = segment_metrics(_run(t, x, ref))
    assert len(segs) == 3
    assert [s.t_start_s for s in segs] == [0.0, 8.0, 20.0]
    assert [s.t_end_s for s in segs] == [8.0, 20.0, 30.0]
    assert segs[0].x_from_m == 0.0 and segs[1].x_from_m == 0.02 and segs[2].x_from_m == 0.09
    assert segs[2].step_m == pytest.approx(-0.07)
    for s in segs:
        # t95 of a first-order lag is tau ln 20 whatever the step size, counted from the step.
        assert s.t95_s == pytest.approx(-tau * np.log(SETTLING_BAND), abs=2e-3)
        assert s.overshoot_pct == 0.0 and s.rebound_m == 0.0 and s.settled
    assert segs.summary.worst_overshoot_pct == 0.0  # not (0.09 - 0.02) / 0.02 = 350 %
    assert segs.summary.settled and segs.summary.unsettled_segments == ()


def test_falling_step_overshoot_is_measured_below_the_lower_level():
    t = np.linspace(0, 20, 20001)
    ref = StepSequence((0.0, 10.0), (0.09, 0.02))
    x = np.where(t < 10, 0.09, 0.02 + 0.07 * np.exp(-(t - 10)) * np.cos(3 * (t - 10)))
    x[0] = 0.09  # starts at its level: segment 0 has no step
    segs = segment_metrics(_run(t, x, ref))
    fall = x[t >= 10]
    assert segs[0].zero_size and segs[0].overshoot_pct is None and segs[0].settled is None
    s = segs[1]
    assert s.overshoot_m == pytest.approx(0.02 - fall.min())
    assert s.overshoot_pct == pytest.approx((0.02 - fall.min()) / 0.07 * 100)
    # Ringing: after the first crossing it comes back above the level.
    first = np.argmax(fall <= 0.02)
    assert s.rebound_m == pytest.approx(fall[first:].max() - 0.02)
    assert s.rebound_m > 0.05 * 0.07
    assert segs.summary.worst_overshoot_segment == 1 and segs.summary.worst_rebound_segment == 1


def test_sinusoid_has_no_step_segments():
    t = np.linspace(0, 10, 10001)
    ref = Sinusoid(0.05, 0.02, 0.2)
    segs = segment_metrics(_run(t, ref.value(t), ref))
    assert len(segs) == 0
    assert segs.summary.worst_overshoot_pct is None and segs.summary.slowest_t95_s is None
    assert segs.summary.settled is None
    assert "no step segments" in segs.summary.note
    assert segs.summary.varying_s == pytest.approx(10.0)


def test_hold_before_a_sinusoid_is_a_segment_and_the_sinusoid_is_not():
    t = np.linspace(0, 18, 18001)
    x = np.where(t < 8, 0.02 * (1 - np.exp(-t / 0.3)), 0.035 - 0.015 * np.cos(2 * np.pi * 0.2 * (t - 8)))
    from mckibben.control.reference import CallableReference

    ref = CallableReference(lambda s: np.where(s < 8, 0.02, 0.035 - 0.015 * np.cos(2 * np.pi * 0.2 * (s - 8))))
    segs = segment_metrics(_run(t, x, ref))
    assert len(segs) == 1 and segs[0].t_end_s == pytest.approx(8.0, abs=2e-3)  # the cosine starts at 2 cm
    assert segs[0].t95_s == pytest.approx(-0.3 * np.log(0.05), abs=2e-3)
    assert segs.summary.varying_s == pytest.approx(10.0, abs=2e-3)


def test_zero_size_change_is_left_out_of_the_summary():
    t = np.linspace(0, 10, 10001)
    ref = StepSequence((0.0, 5.0), (0.03, 0.03 + 0.5 * LEVEL_TOLERANCE_M))  # below tolerance: one level
    x = 0.03 * (1 - np.exp(-t / 0.2))
    assert len(segment_metrics(_run(t, x, ref))) == 1
    steps = StepSequence((0.0, 5.0), (0.03, 0.01))
    x2 = _first_order(t, steps.levels, steps.times, 0.2)
    x2[:] = np.where(t < 5, 0.03, x2)  # starts at 3 cm: zero-size first segment
    segs = segment_metrics(_run(t, x2, steps))
    assert segs[0].zero_size and segs.summary.worst_overshoot_segment == 1
    assert segs.summary.settled and segs.summary.slowest_t95_segment == 1


def test_segment_too_short_to_settle():
    t = np.linspace(0, 10, 10001)
    ref = StepSequence((0.0, 9.8), (0.03, 0.06))
    x = _first_order(t, ref.levels, ref.times, 0.3)
    segs = segment_metrics(_run(t, x, ref))
    assert segs[0].settled and segs[1].t95_s is None and segs[1].settled is False
    assert segs.summary.unsettled_segments == (1,) and segs.summary.settled is False
    assert segs.summary.slowest_t95_segment == 0


def test_flags_per_segment_from_the_sampled_mode():
    t = np.linspace(0, 10, 1001)
    ref = StepSequence((0.0, 5.0), (0.03, 0.01))
    x = _first_order(t, ref.levels, ref.times, 0.2)
    mode = np.zeros(t.size, dtype=np.int8)
    mode[100:110] = 1  # one stick phase in segment 0: two switches
    mode[700:720] = 2  # lands on the rest stop in segment 1
    segs = segment_metrics(_run(t, x, ref, mode=mode))
    assert segs[0].stick_slip_transitions == 2 and not segs[0].limit_contact
    assert segs[1].stick_slip_transitions == 0 and segs[1].limit_contact
    assert segs.summary.stick_slip_transitions == 2 and segs.summary.limit_contact


def test_step_metrics_equals_the_segment_of_a_simulated_staircase():
    from mckibben.experiments.section3 import window

    p = section22()
    ref = StepSequence((0.0, 4.0, 9.0), (0.03, 0.07, 0.02))
    res = mk.simulate(p, mk.IntegralController(10.0, lag=0.05), ref, t_end=14.0)
    segs = segment_metrics(res)
    one = step_metrics(window(res, 0.0, 9.0), x_target=0.07, x_start=0.03, t_step=4.0)
    assert one.t95_s == segs[1].t95_s and one.settled == segs[1].settled
    assert one.overshoot_pct == pytest.approx(segs[1].overshoot_pct, abs=1e-12)
    first = step_metrics(window(res, 0.0, 4.0), x_target=0.03)
    assert first.t95_s == segs[0].t95_s and first.overshoot_pct == pytest.approx(segs[0].overshoot_pct)


def test_segment_input_errors():
    t = np.linspace(0, 1, 11)
    r = _fake(np.zeros(11), t)
    with pytest.raises(mk.ParameterError, match="must be finite at the 11 samples"):
        segment_metrics(r, reference=mk.CallableReference(lambda s: np.full_like(s, np.nan)))
    with pytest.raises(mk.ParameterError, match="`t_step` must leave at least 2 samples"):
        step_metrics(r, x_target=0.05, t_step=5.0)


def test_rig_like_result_gets_pressure_saturation_per_segment():
    from dataclasses import dataclass

    @dataclass
    class RigRun:  # the fields a rig RunResult has: no mode, a pressure command and its ceiling
        t: np.ndarray
        x: np.ndarray
        x_ref: np.ndarray
        p_cmd: np.ndarray
        p_max_bar: float

    t = np.cumsum(np.full(2001, 0.005)) - 0.005 + np.random.default_rng(0).uniform(0, 1e-4, 2001)  # jittery clock
    ref = StepSequence((0.0, 5.0), (0.02, 0.05))
    x = _first_order(t, ref.levels, ref.times, 0.3)
    p = np.where(t < 5.0, 1.0, np.where(t < 5.5, 3.0, 2.0))
    segs = segment_metrics(RigRun(t, x, ref.value(t), p, 3.0))
    assert len(segs) == 2 and not segs[0].saturated and segs[1].saturated
    assert segs[1].limit_contact is False and segs[1].stick_slip_transitions == 0
    assert segs[1].t95_s == pytest.approx(-0.3 * np.log(0.05), abs=0.01)


def test_only_slip_stick_changes_count_as_switches():
    from types import SimpleNamespace

    from mckibben.analysis.metrics import _sample_flags

    rest_then_diverged = SimpleNamespace(mode=np.array([2, 2, -1, -1]))
    assert _sample_flags(rest_then_diverged, 0, 3)[2] == 0  # 2 + (-1) == 1 is not a stick <-> slip switch
    slip_stick = SimpleNamespace(mode=np.array([0, 1, 1, 0, 2, 0]))
    assert _sample_flags(slip_stick, 0, 5)[2] == 2


def test_last_step_is_the_last_segment_with_a_step():
    t = np.linspace(0.0, 9.0, 901)
    ref = mk.StepSequence((0.0, 3.0, 6.0), (0.02, 0.07, 0.07))  # the last change is of zero size
    x = np.asarray(ref.value(t), dtype=float)
    from types import SimpleNamespace

    res = SimpleNamespace(t=t, x=x, x_ref=x, diverged=False)
    segs = mk.analysis.segment_metrics(res, reference=ref)
    assert segs.last_step is not None and not segs.last_step.zero_size
    assert segs.last_step.index == max(s.index for s in segs.segments if not s.zero_size)
