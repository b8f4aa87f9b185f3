import math

import numpy as np
import pytest

import mckibben as mk
from mckibben.control import parse_reference


def test_step_integrates_and_clips():
    c = mk.IntegralController(k_i=10.0, lag=0.0)
    s = c.init()
    u, s = c.step(s, x_ref=0.07, x=0.0, dt=0.1)
    assert s.z == pytest.approx(0.007)
    assert u == pytest.approx(0.07)
    u, s = c.step(s, x_ref=0.07, x=0.0, dt=10.0)
    assert u == 1.0  # clipped at the top
    c2 = mk.IntegralController(k_i=10.0, lag=0.0)
    u, s2 = c2.step(c2.init(), x_ref=0.0, x=0.05, dt=1.0)
    assert u == 0.0 and s2.z < 0  # single effect: a negative command gives 0, the integral winds


def test_lag_on_control_is_exact_first_order():
    T, dt = 0.05, 0.01
    c = mk.IntegralController(k_i=1e6, lag=T)  # saturates at once: u_c = 1
    s = c.init()
    for k in range(1, 11):
        u, s = c.step(s, 0.05, 0.0, dt)
        assert u == pytest.approx(1 - math.exp(-k * dt / T), rel=1e-12)


def test_lag_on_reference_filters_setpoint():
    T, dt = 0.05, 0.01
    c = mk.IntegralController(k_i=1.0, lag=T, lag_on="reference")
    s = c.init(x0=0.0)
    u, s = c.step(s, 0.07, 0.0, dt)
    assert s.w == pytest.approx(0.07 * (1 - math.exp(-dt / T)))


def test_anti_windup_keeps_integral_in_range():
    c = mk.IntegralController(k_i=10.0, lag=0.0, anti_windup=True)
    s = c.init()
    u, s = c.step(s, 0.09, 0.0, 100.0)
    assert s.z == pytest.approx(0.1) and u == 1.0
    u, s = c.step(s, 0.0, 0.05, 1.0)
    assert s.z == pytest.approx(0.05) and u == pytest.approx(0.5)
    u, s = c.step(s, 0.0, 0.05, 100.0)
    assert s.z == 0.0


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(k_i=-1.0), r"`k_i` must be > 0 1/\(m s\); got -1"),
        (dict(k_i=1.0, lag=-0.05), r"`lag` must be >= 0 s; got -0.05"),
        (dict(k_i=1.0, lag_on="plant"), r"`lag_on` must be one of 'control', 'reference'; got 'plant'"),
        (dict(k_i=1.0, period=0.0), r"`period` must be > 0 s; got 0"),
    ],
)
def test_invalid_controller(kw, match):
    with pytest.raises(mk.ParameterError, match=match):
        mk.IntegralController(**kw)


def test_references():
    t = np.array([0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(mk.Step(0.07, t0=1.0).value(t), [0, 0, 0.07, 0.07])
    seq = mk.StepSequence((0.0, 1.0), (0.02, 0.09))
    np.testing.assert_allclose(seq.value(t), [0.02, 0.02, 0.09, 0.09])
    sine = mk.Sinusoid(0.05, 0.02, 0.25)
    assert sine.value(1.0) == pytest.approx(0.07)
    arr = mk.ArrayReference([0.0, 2.0], [0.0, 0.04])
    assert arr.value(1.0) == pytest.approx(0.02)
    cal = mk.CallableReference(lambda tt: 0.01 * tt)
    np.testing.assert_allclose(cal.value(t), 0.01 * t)


def test_parse_reference():
    assert parse_reference("step:0.07") == mk.Step(0.07)
    r = parse_reference("step:0.02:0.09:5")
    assert r.value(4.9) == 0.02 and r.value(5.0) == 0.09
    assert parse_reference("sine:0.05:0.02:0.1").frequency == 0.1
    with pytest.raises(mk.ParameterError, match=r"`reference` must look like"):
        parse_reference("ramp:1")
    with pytest.raises(mk.ParameterError, match=r"non-numeric"):
        parse_reference("step:abc")
    with pytest.raises(mk.ParameterError, match=r"`times` must be strictly increasing"):
        parse_reference("steps:1=0.02,1=0.03")
