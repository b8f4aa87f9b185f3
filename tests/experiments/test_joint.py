"""The joint's experiments on the twin: structure of the data and physically checkable facts.

Expectations are computed independently of the code under test: the closed-form stiffness from the
muscle's geometry (Tondu-Lopez: K2 = 2 pi r0^2 a k (1 - k eps0) R^2 / l0), the friction torque from
the law's ratios, the open-loop deflection from a finite difference of the static torque.
"""

import math

import numpy as np
import pytest

from mckibben.errors import ParameterError
from mckibben.experiments import joint as ej
from mckibben.models.mckibben import BAR

K = 1.4
"""A gain, bar/(rad s), that steps this twin without overshoot (the tuning below picks it from a grid)."""


def _closed_form_stiffness(p0_pa: float, load_kg: float = 0.0) -> float:
    r0, l0, alpha, k, eps0, radius = 0.0085, 0.185, math.radians(20.0), 1.25, 0.15, 0.015
    a = 3.0 / math.tan(alpha) ** 2
    k2 = 2.0 * math.pi * r0**2 * a * k * (1.0 - k * eps0) * radius**2 / l0
    g = (0.5 * 0.12 + load_kg * 0.12) * 9.81
    return 2.0 * k2 * p0_pa + g


def test_the_twin_has_its_pneumatics_friction_encoder_and_load():
    p = ej.joint_twin(3.0, 1.0)
    assert p.twin and p.friction is not None and p.encoder_counts == ej.ENCODER_COUNTS
    assert p.p0 == pytest.approx(3.0 * BAR)
    assert p.joint.gravity_torque == pytest.approx((0.5 + 1.0) * 0.12 * 9.81)
    assert p.resolution == pytest.approx(2.0 * math.pi / 4096)
    assert ej.joint_twin(friction=False).friction is None
    assert float(p.joint.stiffness(0.0, 3.0 * BAR, 3.0 * BAR)) == pytest.approx(_closed_form_stiffness(3.0 * BAR, 1.0),
                                                                                 rel=1e-9)
    with pytest.raises(ParameterError, match="`p0_bar` must be"):
        ej.joint_twin(-1.0)
    with pytest.raises(ParameterError, match="`load_kg` must be"):
        ej.joint_twin(2.0, -0.5)


def test_the_controller_gain_is_the_joint_gain_over_twice_the_span():
    p = ej.joint_twin()
    c = ej.joint_controller(p, 2.0)
    assert c.k_i == pytest.approx(2.0 * BAR / (2.0 * p.dp_span)) and c.period == ej.CONTROL_PERIOD_S and c.lag == 0.0
    with pytest.raises(ParameterError, match="`k_bar` must be"):
        ej.joint_controller(p, 0.0)


def test_open_loop_holds_both_pressures_at_p0_and_the_angle_at_rest():
    p = ej.joint_twin(2.0)
    res = ej.run_joint(p, ej.HoldCommand(0.5), 0.0, 2.0)
    assert np.all(res.u[1:] == 0.5)  # u[0]: the engine records 0 before the first sample
    assert np.allclose(res.states["p1"], 2.0 * BAR, rtol=1e-6) and np.allclose(res.states["p2"], 2.0 * BAR, rtol=1e-6)
    assert np.max(np.abs(res.x)) < 1e-9
    with pytest.raises(ParameterError, match="`u` must"):
        ej.HoldCommand(1.5)


def test_the_tuned_gain_steps_without_overshoot_and_keeps_its_margin():
    tuning = ej.tune_joint_gain(k_grid=[0.8, 1.4, 3.0], t_seg=5.0)
    trials = {k: (t95, os_) for k, t95, os_ in tuning.trials}
    assert tuning.k_bar == pytest.approx(1.4)
    assert tuning.overshoot_pct <= ej.OVERSHOOT_LIMIT_PCT and tuning.t95_s is not None
    assert trials[3.0][1] > ej.OVERSHOOT_LIMIT_PCT  # the largest gain overshoots: not picked
    assert trials[0.8][0] is None or trials[0.8][0] > tuning.t95_s  # the smallest is slower (or unsettled)
    assert trials[1.4 * ej.GAIN_MARGIN][1] <= ej.OVERSHOOT_LIMIT_PCT


@pytest.fixture(scope="module")
def steps():
    return ej.step_experiment(k_bar=K, loads=(0.0, 1.0), steps=((0.3, 0.5),), t_seg=6.0)


def test_steps_go_up_and_back_down_and_settle_within_a_few_encoder_counts(steps):
    assert [(r.load_kg, r.step) for r in steps] == [(0.0, (0.3, 0.5)), (1.0, (0.3, 0.5))]
    for r in steps:
        assert len(r.segments) == 3 and r.segments[0].zero_size  # starts at rest on the low level
        assert r.rise.x_to_m == pytest.approx(0.5) and r.fall.x_to_m == pytest.approx(0.3)
        for seg in (r.rise, r.fall):
            assert seg.settled and seg.overshoot_pct <= 2.0
            assert abs(seg.steady_state_error_m) <= 3.0 * r.resolution_rad
        # double effect: the way down is driven, P2 rises above P1's share
        t, u = r.result.t[1:], r.result.u[1:]  # u[0]: the engine records 0 before the first sample
        assert np.min(u[t > r.times[1]]) < np.min(u[t <= r.times[1]])


def test_a_heavier_load_slows_the_step(steps):
    # the closed-loop time constant S / (k_I dtau/dP) grows with the gravity stiffness G cos(theta)
    light, heavy = steps
    assert heavy.rise.t95_s > light.rise.t95_s and heavy.fall.t95_s > light.fall.t95_s


def test_harmonic_finds_a_known_amplitude_and_phase():
    t = np.linspace(0.0, 4.0, 4001)
    amp, ph = ej.harmonic(t, 0.2 + 0.7 * np.sin(2 * np.pi * 0.5 * t - 0.4), 0.5)
    assert amp == pytest.approx(0.7, rel=1e-9) and ph == pytest.approx(-0.4, abs=1e-9)


def test_sinusoids_lose_gain_and_gain_lag_with_frequency():
    runs = ej.sine_experiment(k_bar=K, frequencies=(0.1, 1.0), periods=2)
    assert [r.frequency_hz for r in runs] == [0.1, 1.0]
    for r in runs:
        assert r.t[0] >= r.t_hold_s + 1.0 / r.frequency_hz - 1e-9  # the first period is not analysed
        assert r.error.shape == r.t.shape and r.rms_error_rad <= r.max_abs_error_rad
        assert r.max_abs_error_rad == pytest.approx(np.max(np.abs(r.error)))
        assert -90.0 <= r.phase_lag_deg < 270.0
    slow, fast = runs
    assert 0.8 < slow.gain <= 1.1 and fast.gain < 0.5 * slow.gain
    assert 0.0 < slow.phase_lag_deg < fast.phase_lag_deg
    with pytest.raises(ParameterError, match="`periods` must be a whole number >= 2"):
        ej.sine_experiment(k_bar=K, frequencies=(1.0,), periods=1)


def test_a_torque_caught_and_released_is_resisted_and_recovered():
    p = ej.perturbation_experiment(k_bar=K, theta=0.5, torque=-0.5, hold=(1.0, 4.0), t_end=9.0)
    plant = ej.joint_twin()
    _, u = plant.equilibrium_start(0.5)
    p1, p2 = plant.pressures(u)
    h = 1e-6
    stiff = -(float(plant.joint.torque(0.5 + h, p1, p2)) - float(plant.joint.torque(0.5 - h, p1, p2))) / (2 * h)
    assert p.open_loop_deflection_rad == pytest.approx(-0.5 / stiff, rel=1e-5)
    held = (p.result.t >= 1.0) & (p.result.t < 4.0)
    assert np.min(p.deviation[held]) < -0.01  # the hand pushes the link down...
    assert p.peak_held_rad < abs(p.open_loop_deflection_rad)  # ...less than it would without control
    assert p.stable and p.recovery_release_s is not None and p.recovery_release_s < 5.0
    assert np.max(np.abs(p.deviation[p.result.t >= 8.0])) <= ej.RECOVERY_BAND_RAD
    with pytest.raises(ParameterError, match="`hold` must satisfy"):
        ej.perturbation_experiment(k_bar=K, hold=(3.0, 2.0))


def test_friction_torque_is_the_static_ratio_scaled_by_both_pressures():
    p = ej.joint_twin(2.0)
    expected = 0.015 * p.f_ref * 0.01 * (2.0 / 5.0 + 2.0 / 5.0)
    assert ej.friction_torque(p, 2.0 * BAR, 2.0 * BAR) == pytest.approx(expected, rel=1e-12)
    assert ej.friction_torque(ej.joint_twin(friction=False), 2.0 * BAR, 2.0 * BAR) == 0.0


@pytest.mark.parametrize("friction", [True, False])
def test_open_loop_stiffness_matches_the_closed_form(friction):
    rows = ej.stiffness_experiment(k_bar=K, p0_levels=(1.0, 3.0), friction=friction)
    for r in rows:
        s = _closed_form_stiffness(r.p0_bar * BAR)
        assert r.closed_form_Nm_per_rad == pytest.approx(s, rel=1e-9)
        assert r.open_loop_Nm_per_rad == pytest.approx(s, rel=0.05)
        assert r.torque.shape == r.open_loop.t.shape and r.torque[-1] == pytest.approx(r.torque_max_Nm)
    assert rows[1].open_loop_Nm_per_rad > rows[0].open_loop_Nm_per_rad  # co-contraction stiffens


def test_closed_loop_is_far_stiffer_and_returns_to_the_set_point():
    rows = ej.stiffness_experiment(k_bar=K, p0_levels=(2.0,))
    r = rows[0]
    res = r.closed_loop.plant.resolution
    assert r.closed_loop_apparent_Nm_per_rad > 3.0 * r.open_loop_Nm_per_rad
    assert r.closed_loop_steady_rad <= 3.0 * res  # the integral has brought the angle back (infinite stiffness)
    open_dev = float(np.max(r.open_loop.x))
    assert open_dev == pytest.approx((r.torque_max_Nm - r.friction_torque_Nm) / r.open_loop_Nm_per_rad, rel=0.2)
