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
