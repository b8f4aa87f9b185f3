"""The joint's experiments on the shipped presets: structure of the data and physically checkable facts.

The presets' numbers may be refitted, so nothing here copies a number from a run or from a preset file:
expectations are computed independently of the code under test from the preset as loaded (the
closed-form stiffness from the muscle's geometry, Tondu-Lopez: K2 = 2 pi r0^2 a k (1 - k eps0) R^2 / l0;
the friction torque from the law's static force; stiffness and deflection from finite differences of
the static torque) or are physical facts (a heavier load slows the step, co-contraction stiffens).
"""

import dataclasses
import math
from importlib import resources

import numpy as np
import pytest

from mckibben.errors import ParameterError
from mckibben.experiments import joint as ej
from mckibben.models.joint_presets import parse_joint_text
from mckibben.models.mckibben import BAR

G = 9.81


def _spec(name=ej.DEFAULT_PRESET):
    return ej.joint_preset(name)


def _fd_stiffness(joint, theta, p1, p2, h=1e-6):
    """``-d tau / d theta`` by a central difference, N m/rad."""
    return -(float(joint.torque(theta + h, p1, p2)) - float(joint.torque(theta - h, p1, p2))) / (2 * h)


def _geometry_stiffness(spec, p0_pa):
    """``2 K2 (P0 - P_th) + G cos(theta_s - theta_g)`` at the symmetric angle theta_s (both muscles at eps0),
    from the preset's muscle geometry: only the pressure above the threshold pulls."""
    j, m = spec.joint, spec.joint.muscle
    a = 3.0 / math.tan(math.radians(m.braid_angle_deg)) ** 2
    k2 = 2.0 * math.pi * m.radius**2 * a * m.k * (1.0 - m.k * j.pre_contraction) * j.pulley_radius**2 / m.length
    return 2.0 * k2 * (p0_pa - j.pressure_threshold) + j.gravity_torque * math.cos(j.symmetric_angle - j.gravity_zero)


@pytest.mark.parametrize("name", ej.STEP_PRESETS)
def test_the_plant_is_the_preset_with_its_own_pressure_model_friction_and_load(name):
    spec = _spec(name)
    p = ej.joint_twin(preset=name)
    assert p.twin == (spec.pressure_model == "twin") and p.friction == spec.friction_law
    assert p.p0 == pytest.approx(spec.p0) and p.encoder_counts == spec.encoder_counts
    assert p.period == (spec.period or ej.CONTROL_PERIOD_S)
    heavy = ej.joint_twin(3.0, 1.0, preset=name)
    arm = spec.joint.link_com if spec.joint.load_arm is None else spec.joint.load_arm
    assert heavy.p0 == pytest.approx(3.0 * BAR)
    assert heavy.joint.gravity_torque - p.joint.gravity_torque == pytest.approx(1.0 * arm * G, rel=1e-3)
    assert ej.joint_twin(preset=name, friction=False).friction is None
    assert not ej.joint_twin(preset=name, pressure="lag").twin
    s = float(heavy.joint.stiffness(heavy.joint.symmetric_angle, 3.0 * BAR, 3.0 * BAR))
    assert s == pytest.approx(_geometry_stiffness(dataclasses.replace(spec, joint=heavy.joint), 3.0 * BAR), rel=1e-9)
    with pytest.raises(ParameterError, match="`p0_bar` must lie in"):
        ej.joint_twin(-1.0, preset=name)
    with pytest.raises(ParameterError, match="`load_kg` must be"):
        ej.joint_twin(2.0, -0.5, preset=name)


def test_the_source_line_names_the_preset_and_its_numbers():
    spec = _spec()
    text = ej.twin_source()
    assert spec.name in text and f"R = {spec.joint.pulley_radius:g} m" in text
    assert f"P0 = {spec.p0 / BAR:g} bar" in text


def test_the_controller_gain_is_the_joint_gain_over_twice_the_span():
    p = ej.joint_twin()
    c = ej.joint_controller(p, 2.0)
    assert c.k_i == pytest.approx(2.0 * BAR / (2.0 * p.dp_span)) and c.period == p.period and c.lag == 0.0
    with pytest.raises(ParameterError, match="`k_bar` must be"):
        ej.joint_controller(p, 0.0)


def _holding(plant, theta):
    """``(dP in Pa, S in N m/rad)`` holding ``theta`` (rad): the plant's own equilibrium start, S by differences."""
    _, u = plant.equilibrium_start(theta)
    p1, p2 = plant.pressures(u)
    return 0.5 * (p1 - p2), _fd_stiffness(plant.joint, theta, p1, p2)


@pytest.mark.parametrize("load", ej.JOINT_LOADS)
@pytest.mark.parametrize("name", ej.STEP_PRESETS)
def test_the_holdable_range_ends_where_room_stiffness_or_motion_runs_out(name, load):
    plant = ej.joint_twin(None, load, preset=name)
    j, p0 = plant.joint, plant.p0
    lo, hi = ej.holdable_range(plant)
    r_lo, r_hi = j.theta_range
    # both muscles pull (above the threshold) and neither clips
    room = ej.HOLD_SHARE * min(p0 - j.pressure_threshold, plant.p_max - p0)
    rest = j.equilibrium(p0, p0)
    floor = ej.HOLD_STIFFNESS_SHARE * _fd_stiffness(j, rest, p0, p0)
    assert lo < rest < hi and floor > 0.0
    for theta in np.linspace(lo, hi, 9):  # inside: held within the room, stiff enough
        dp, stiff = _holding(plant, theta)
        assert abs(dp) <= room * (1 + 1e-6) and stiff >= floor * (1 - 1e-5)
    for end, limit in ((lo, r_lo + ej.STOP_MARGIN_RAD), (hi, r_hi - ej.STOP_MARGIN_RAD)):
        dp, stiff = _holding(plant, end)
        # an end is the range of motion less its margin, or where |dP| has used the room, or where S has
        # fallen to its floor (gravity beyond the horizontal softens the joint)
        assert (end == pytest.approx(limit) or abs(dp) == pytest.approx(room, rel=1e-5)
                or stiff == pytest.approx(floor, rel=1e-5)), (end, dp, stiff)


@pytest.mark.parametrize("name", ej.STEP_PRESETS)
def test_the_scenario_lies_in_what_every_load_holds(name):
    ranges = [ej.holdable_range(ej.joint_twin(None, m, preset=name)) for m in ej.JOINT_LOADS]
    lo, hi = max(r[0] for r in ranges), min(r[1] for r in ranges)
    sc = ej.scenario(name)
    assert sc.holdable == pytest.approx((lo, hi)) and sc.centre == pytest.approx(0.5 * (lo + hi))
    for (a, b), size in zip(sc.steps, ej.STEP_SIZES_RAD):
        assert lo <= a < b <= hi and 0.5 * (a + b) == pytest.approx(sc.centre)
        assert b - a == pytest.approx(min(size, ej.STEP_SHARE * (hi - lo)))
    assert 0.0 < sc.sine_amplitude <= ej.SINE_SHARE * 0.5 * (hi - lo) + 1e-12
    assert ej.scenario(name, (0.0,)).holdable == pytest.approx(ranges[0])


@pytest.mark.parametrize("name", ej.STEP_PRESETS)
def test_the_stiffness_levels_keep_the_ramp_inside_the_range_with_unclipped_pressures(name):
    spec = _spec(name)
    fractions = (0.05, *ej.P0_FRACTIONS, 0.95)
    levels = ej.p0_levels(name, fractions)
    assert ej.p0_levels(name) == pytest.approx([f * spec.p_max_bar for f in ej.P0_FRACTIONS
                                                if f * spec.p_max_bar in levels])
    for f in fractions:
        p0 = f * spec.p_max_bar * BAR
        plant = ej.joint_twin(f * spec.p_max_bar, preset=name)
        j = plant.joint
        rest = j.equilibrium(p0, p0)
        stiff = _fd_stiffness(j, rest, p0, p0)
        tau_max = ej.friction_torque(plant, p0, p0) + ej.STIFFNESS_DEFLECTION_RAD * stiff
        h = 1.0  # Pa: B = d tau / d(dP) by a difference
        b = (float(j.torque(rest, p0 + h, p0 - h)) - float(j.torque(rest, p0 - h, p0 + h))) / (2 * h)
        r_lo, r_hi = j.theta_range
        fits = (p0 > j.pressure_threshold and stiff > 0.0 and r_lo + ej.STOP_MARGIN_RAD <= rest
                and rest + tau_max / stiff <= r_hi - ej.STOP_MARGIN_RAD
                and tau_max / b <= ej.HOLD_SHARE * min(p0 - j.pressure_threshold, plant.p_max - p0))
        assert (f * spec.p_max_bar in levels) == fits, f
    assert len(ej.p0_levels(name)) >= 3  # enough levels to see the stiffness grow


def test_a_plant_vented_full_or_below_its_threshold_holds_nothing():
    threshold = _spec().joint.pressure_threshold
    for p0_bar in (0.0, 0.5 * threshold / BAR, _spec().p_max_bar):
        with pytest.raises(ParameterError, match="holds nothing"):
            ej.holdable_range(ej.joint_twin(p0_bar))


def test_open_loop_holds_both_pressures_at_p0_and_the_angle_at_its_rest():
    p = ej.joint_twin(2.0)
    theta = p.joint.equilibrium(2.0 * BAR, 2.0 * BAR)
    assert float(p.joint.torque(theta, 2.0 * BAR, 2.0 * BAR)) == pytest.approx(0.0, abs=1e-9)
    res = ej.run_joint(p, ej.HoldCommand(0.5), theta, 2.0)
    assert np.all(res.u[1:] == 0.5)
    assert np.allclose(res.states["p1"], 2.0 * BAR, rtol=1e-6) and np.allclose(res.states["p2"], 2.0 * BAR, rtol=1e-6)
    assert np.max(np.abs(res.x - theta)) < 1e-6
    with pytest.raises(ParameterError, match="`u` must"):
        ej.HoldCommand(1.5)


def test_the_tuned_gain_is_the_fastest_that_keeps_its_margin_without_overshoot():
    grid = np.geomspace(0.6, 9.0, 7)
    tuning = ej.tune_joint_gain(k_grid=grid, t_seg=5.0)
    trials = {k: (t95, os_) for k, t95, os_ in tuning.trials}

    def ok(k):
        t95, os_ = trials[k]
        return t95 is not None and os_ <= ej.OVERSHOOT_LIMIT_PCT

    good = [float(k) for k in grid if ok(float(k)) and ok(float(k) * ej.GAIN_MARGIN)]
    assert good and tuning.k_bar in good and tuning.source == "tuned"
    assert all(trials[k][0] >= tuning.t95_s for k in good)
    assert trials[float(grid[-1])][1] > ej.OVERSHOOT_LIMIT_PCT  # a gain far too large overshoots: not picked


def test_a_preset_with_its_own_gain_keeps_it():
    text = resources.files("mckibben.models.presets").joinpath("joints", "laas-elbow.toml").read_text()
    if "[control]" not in text:
        text += "\n[control]\nk_i_bar_per_rad_s = 1.7\n"
    spec = parse_joint_text(text, source="test")
    g = ej.preset_gain(spec)
    assert g.source == "file" and g.k_bar == spec.k_i and len(g.trials) == 1


@pytest.fixture(scope="module", params=ej.STEP_PRESETS)
def steps(request):
    k = ej.preset_gain(request.param).k_bar
    return ej.step_experiment(k_bar=k, preset=request.param, loads=(0.0, 1.0), t_seg=6.0)


def test_steps_go_up_and_back_down_and_settle(steps):
    sc = ej.scenario(steps[0].preset, (0.0, 1.0))
    assert [(r.load_kg, r.step) for r in steps] == [(m, s) for s in sc.steps for m in (0.0, 1.0)]
    for r in steps:
        lo, hi = r.step
        assert len(r.segments) == 3 and r.segments[0].zero_size  # starts at rest on the low level
        assert r.rise.x_to_m == pytest.approx(hi) and r.fall.x_to_m == pytest.approx(lo)
        for seg in (r.rise, r.fall):
            assert seg.settled and seg.overshoot_pct <= ej.OVERSHOOT_LIMIT_PCT
            assert abs(seg.steady_state_error_m) <= max(3.0 * r.resolution_rad, 0.01 * (hi - lo))
        # double effect: the way down is driven, P2 rises above P1's share
        t, u = r.result.t[1:], r.result.u[1:]
        assert np.min(u[t > r.times[1]]) < np.min(u[t <= r.times[1]])


def test_a_heavier_load_slows_the_step(steps):
    # the closed-loop time constant S / (k_I dtau/dP) grows with the gravity stiffness G cos(theta - theta_g)
    for light, heavy in zip(steps[::2], steps[1::2]):
        assert heavy.rise.t95_s > light.rise.t95_s and heavy.fall.t95_s > light.fall.t95_s


def test_harmonic_finds_a_known_amplitude_and_phase():
    t = np.linspace(0.0, 4.0, 4001)
    amp, ph = ej.harmonic(t, 0.2 + 0.7 * np.sin(2 * np.pi * 0.5 * t - 0.4), 0.5)
    assert amp == pytest.approx(0.7, rel=1e-9) and ph == pytest.approx(-0.4, abs=1e-9)


def _fake_sine(f, load, lag):
    return ej.JointSineRun(f, load, 1.0, 0.0, 0.1, 1.0, None, np.zeros(1), np.zeros(1), 0.0, 0.0, 1.0, lag)


def test_lags_are_unwrapped_along_the_frequencies_per_load():
    raw = [_fake_sine(1.0, 0.0, -70.0), _fake_sine(0.1, 0.0, 30.0), _fake_sine(0.5, 0.0, 125.0),
           _fake_sine(0.1, 1.0, 200.0), _fake_sine(1.0, 1.0, 10.0)]
    out = ej.unwrap_lags(raw)
    assert [(r.frequency_hz, r.load_kg) for r in out] == [(r.frequency_hz, r.load_kg) for r in raw]  # same order
    # 1 Hz after 0.5 Hz at 125 deg: -70 and 290 are the same phase, 290 is within half a turn of 125;
    # the other load on its own: 10 deg is 190 below 200, so it goes a turn up to 370
    assert [r.phase_lag_deg for r in out] == pytest.approx([290.0, 30.0, 125.0, 200.0, 370.0])


def test_sinusoids_lose_gain_and_gain_lag_with_frequency():
    k = ej.preset_gain().k_bar
    runs = ej.sine_experiment(k_bar=k, frequencies=(0.1, 0.5, 1.0), periods=2)
    sc = ej.scenario(loads=(0.0,))
    assert [r.frequency_hz for r in runs] == [0.1, 0.5, 1.0]
    for r in runs:
        assert r.offset_rad == pytest.approx(sc.centre) and r.amplitude_rad == pytest.approx(sc.sine_amplitude)
        assert r.t[0] >= r.t_hold_s + 1.0 / r.frequency_hz - 1e-9  # the first period is not analysed
        assert r.error.shape == r.t.shape and r.rms_error_rad <= r.max_abs_error_rad
        assert r.max_abs_error_rad == pytest.approx(np.max(np.abs(r.error)))
        # the lag is the fitted phase, up to whole turns: theta ~ A sin(2 pi f t - lag)
        sel = r.result.t >= r.t_hold_s + 1.0 / r.frequency_hz
        _, ph = ej.harmonic(r.result.t[sel] - r.t_hold_s, r.result.x[sel], r.frequency_hz)
        turns = (r.phase_lag_deg + math.degrees(ph)) / 360.0
        assert turns == pytest.approx(round(turns), abs=1e-9)
    slow, mid, fast = runs
    assert -90.0 <= slow.phase_lag_deg < 270.0  # the lowest frequency keeps the principal branch
    assert 0.8 < slow.gain <= 1.1 and fast.gain < mid.gain < slow.gain and fast.gain < 0.5 * slow.gain
    # a low-pass loop: the lag grows with the frequency, each step less than half a turn (unwrapped)
    assert 0.0 < slow.phase_lag_deg < mid.phase_lag_deg < fast.phase_lag_deg
    assert fast.phase_lag_deg - mid.phase_lag_deg < 180.0
    with pytest.raises(ParameterError, match="`periods` must be a whole number >= 2"):
        ej.sine_experiment(k_bar=k, frequencies=(1.0,), periods=1)


def test_a_torque_caught_and_released_is_resisted_and_recovered():
    k = ej.preset_gain().k_bar
    p = ej.perturbation_experiment(k_bar=k, hold=(1.0, 4.0), t_end=10.0)
    plant = ej.joint_twin()
    assert p.theta_rad == pytest.approx(ej.scenario(loads=(0.0,)).centre)
    _, u = plant.equilibrium_start(p.theta_rad)
    stiff = _fd_stiffness(plant.joint, p.theta_rad, *plant.pressures(u))
    assert p.torque_Nm == pytest.approx(-ej.PERTURBATION_DEFLECTION_RAD * stiff, rel=1e-5)
    assert p.open_loop_deflection_rad == pytest.approx(p.torque_Nm / stiff, rel=1e-5)
    held = (p.result.t >= 1.0) & (p.result.t < 4.0)
    assert np.min(p.deviation[held]) < -0.1 * ej.PERTURBATION_DEFLECTION_RAD  # the hand pushes the link down...
    # ...at most twice the static deflection (a step torque on a damped second-order joint), and the integral
    # action takes it back while the hand still pushes: without control it would stay at the static deflection
    assert p.peak_held_rad < 2.0 * abs(p.open_loop_deflection_rad)
    assert p.recovery_held_s is not None and abs(p.deviation[held][-1]) < 0.1 * abs(p.open_loop_deflection_rad)
    assert p.stable and p.recovery_release_s is not None and p.recovery_release_s < 5.0
    assert np.max(np.abs(p.deviation[p.result.t >= 9.5])) <= ej.RECOVERY_BAND_RAD
    with pytest.raises(ParameterError, match="`hold` must satisfy"):
        ej.perturbation_experiment(k_bar=k, hold=(3.0, 2.0))


def test_friction_torque_is_the_static_force_scaled_by_both_pressures():
    p = ej.joint_twin(2.0)
    law = p.friction
    u = 2.0 * BAR / p.p_max
    expected = p.joint.pulley_radius * (float(law.static_limit(u)) * 2.0)
    assert expected > 0.0 and float(law.static_limit(2.0 * u)) == pytest.approx(2.0 * float(law.static_limit(u)))
    assert ej.friction_torque(p, 2.0 * BAR, 2.0 * BAR) == pytest.approx(expected, rel=1e-12)
    assert ej.friction_torque(ej.joint_twin(friction=False), 2.0 * BAR, 2.0 * BAR) == 0.0


@pytest.mark.parametrize("friction", [True, False])
def test_open_loop_stiffness_matches_the_closed_form(friction):
    k = ej.preset_gain().k_bar
    levels = ej.p0_levels()[::2]
    rows = ej.stiffness_experiment(k_bar=k, p0_levels=levels, friction=friction)
    joint = ej.joint_twin().joint
    for r in rows:
        p0 = r.p0_bar * BAR
        assert float(joint.torque(r.theta_rad, p0, p0)) == pytest.approx(0.0, abs=1e-6)  # the rest at equal pressures
        s = _fd_stiffness(joint, r.theta_rad, p0, p0)
        assert r.closed_form_Nm_per_rad == pytest.approx(s, rel=1e-6)
        assert r.open_loop_Nm_per_rad == pytest.approx(s, rel=0.05)
        assert r.torque.shape == r.open_loop.t.shape and r.torque[-1] == pytest.approx(r.torque_max_Nm)
        span = r.torque_max_Nm - r.friction_torque_Nm
        assert span == pytest.approx(ej.STIFFNESS_DEFLECTION_RAD * r.closed_form_Nm_per_rad)
    assert rows[1].open_loop_Nm_per_rad > rows[0].open_loop_Nm_per_rad  # co-contraction stiffens


def test_closed_loop_is_far_stiffer_and_returns_to_the_set_point():
    k = ej.preset_gain().k_bar
    r = ej.stiffness_experiment(k_bar=k, p0_levels=(ej.p0_levels()[1],))[0]
    open_static = (r.torque_max_Nm - r.friction_torque_Nm) / r.open_loop_Nm_per_rad
    assert r.closed_loop_apparent_Nm_per_rad > 3.0 * r.open_loop_Nm_per_rad
    assert r.closed_loop_steady_rad <= 0.1 * open_static  # the integral has brought the angle back
    open_dev = float(np.max(r.open_loop.x)) - r.theta_rad
    assert open_dev == pytest.approx(open_static, rel=0.2)
