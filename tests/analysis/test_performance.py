"""Performance measures: integrals of known shapes, a shifted sinusoid, an exponential recovery, the air in a muscle."""

import math

import numpy as np
import pytest

from mckibben.analysis import (
    air_mass,
    exhausted_air,
    half_wave_extrema,
    iae,
    recovery,
    segment_iae,
    tracking_error,
)
from mckibben.errors import ParameterError
from mckibben.models.joint import AntagonisticJoint
from mckibben.models.joint_plant import JointPlant
from mckibben.models.mckibben import BAR
from mckibben.models.muscle import PhenomenologicalMuscle
from mckibben.models.plant import MusclePlant
from mckibben.models.pneumatics import PneumaticChain
from mckibben.models.presets import load_preset
from tests.joint_plants import laas_joint

T = np.linspace(0.0, 10.0, 10001)  # s, dt = 1 ms


# -- IAE ----------------------------------------------------------------------------------------------
def test_segment_iae_of_two_first_order_steps():
    tau = 0.5
    r = np.where(T < 5.0, 0.05, 0.08)
    x_mid = 0.05 * (1.0 - math.exp(-5.0 / tau))
    x = np.where(T < 5.0, 0.05 * (1.0 - np.exp(-T / tau)), 0.08 - (0.08 - x_mid) * np.exp(-(T - 5.0) / tau))
    seg = segment_iae(T, x, r)
    expected = [0.05 * tau * (1 - math.exp(-5.0 / tau)), (0.08 - x_mid) * tau * (1 - math.exp(-5.0 / tau))]
    np.testing.assert_allclose(seg, expected, rtol=1e-5)


def test_segment_iae_of_a_constant_offset_counts_the_shared_sample_against_its_own_level():
    r = np.where(T < 5.0, 0.05, 0.08)
    c = 2e-3
    seg = segment_iae(T, r + c, r)
    dt = T[1] - T[0]
    # the sample at the change (t = 5 s) closes segment 0, whose level is 0.05 m: its error there is 0.03 m + c
    assert seg[0] == pytest.approx(c * 5.0 + 0.5 * 0.03 * dt, rel=1e-9)
    assert seg[1] == pytest.approx(c * 5.0, rel=1e-9)


def test_segment_iae_skips_a_ramp_and_a_sinusoid():
    r = np.minimum(T / 2.0, 1.0) * 0.05  # a ramp to 5 cm over 2 s, then held
    seg = segment_iae(T, r - 1e-3, r)
    assert seg.shape == (1,)
    assert seg[0] == pytest.approx(1e-3 * 8.0, rel=1e-9)
    assert segment_iae(T, T * 0.0, 0.05 + 0.01 * np.sin(T)).shape == (0,)


def test_segment_iae_nan_stays_in_its_segment():
    r = np.where(T < 5.0, 0.05, 0.08)
    x = r.copy()
    x[7000] = np.nan
    seg = segment_iae(T, x, r)
    assert seg[0] == pytest.approx(0.5 * 0.03 * 1e-3) and math.isnan(seg[1])


def test_iae_of_a_ramp_and_a_sine_is_exact():
    a = 1e-3  # m/s
    assert iae(T, 0.05 + a * T, np.full(T.size, 0.05)) == pytest.approx(a * 10.0**2 / 2, rel=1e-12)
    t0 = 1.9995
    first = T[T >= t0][0]
    assert iae(T, 0.05 + a * T, np.full(T.size, 0.05), t0=t0) == pytest.approx(a * (100 - first**2) / 2, rel=1e-12)
    c = 2e-3
    sine = 0.05 + c * np.sin(2 * np.pi * T)
    assert iae(T, sine, np.full(T.size, 0.05)) == pytest.approx(c * 2 / np.pi * 10, rel=1e-5)  # mean |sin| 2/pi
    x = 0.05 + a * T
    x[-1] = np.nan
    assert math.isnan(iae(T, x, np.full(T.size, 0.05)))


# -- tracking ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("phi", [0.1, 0.5, 2.0])
def test_tracking_error_of_a_shifted_sinusoid(phi):
    amp, w = 0.01, 2 * np.pi * 0.5  # m, rad/s: 0.5 Hz
    r = 0.05 + amp * np.sin(w * T)
    x = 0.05 + amp * np.sin(w * T - phi)
    rms, worst = tracking_error(T, x, r, 2.0, 8.0)  # three whole periods
    assert rms == pytest.approx(amp / math.sqrt(2) * abs(2 * math.sin(phi / 2)), rel=1e-6)
    assert worst == pytest.approx(2 * amp * abs(math.sin(phi / 2)), rel=1e-5)
    x[5000] = np.nan
    assert all(math.isnan(v) for v in tracking_error(T, x, r, 2.0, 8.0))


def test_tracking_error_refuses_an_empty_window():
    x = np.zeros(T.size)
    for t0, t1 in ((5.0, 5.0), (6.0, 5.0), (20.0, 30.0)):
        with pytest.raises(ParameterError, match="t0"):
            tracking_error(T, x, x, t0, t1)


# -- recovery ---------------------------------------------------------------------------------------
def test_recovery_of_an_exponential():
    d0, tau, band, t_rel = 4e-3, 0.3, 1e-3, 2.0
    x = 0.05 + np.where(T >= t_rel, d0 * np.exp(-(T - t_rel) / tau), 0.0)
    peak, rec = recovery(T, x, 0.05, t_rel, band)
    assert peak == pytest.approx(d0)
    assert rec == pytest.approx(tau * math.log(d0 / band), abs=1.5e-3)
    nominal = 0.05 + 0.01 * np.sin(T)  # the same deviation about a moving undisturbed run
    assert recovery(T, nominal + (x - 0.05), nominal, t_rel, band) == pytest.approx((peak, rec))


def test_recovery_never_out_never_back_and_nan():
    x = np.full(T.size, 0.05)
    assert recovery(T, x, 0.05, 2.0, 1e-3) == (0.0, 0.0)
    drift = 0.05 + 1e-3 * T
    peak, rec = recovery(T, drift, 0.05, 2.0, 1e-3)
    assert peak == pytest.approx(1e-2) and math.isnan(rec)
    x[6000] = np.nan
    peak, rec = recovery(T, x, 0.05, 2.0, 1e-3)
    assert math.isnan(peak) and rec == pytest.approx(T[6001] - 2.0)


def test_recovery_refusals():
    x = np.zeros(T.size)
    with pytest.raises(ParameterError, match="band"):
        recovery(T, x, 0.0, 1.0, -1e-3)
    with pytest.raises(ParameterError, match="t_release"):
        recovery(T, x, 0.0, 11.0, 1e-3)
    with pytest.raises(ParameterError, match="same length"):
        recovery(T, x, np.zeros(5), 1.0, 1e-3)


def test_half_wave_extrema():
    np.testing.assert_array_equal(half_wave_extrema([1.0, 2.0, -1.0, -3.0, 0.0, -2.0, 4.0]), [2.0, -3.0, 4.0])
    np.testing.assert_array_equal(half_wave_extrema([0.0, 0.0, -1.0, 1.0]), [-1.0, 1.0])
    d = np.exp(-T / 3) * np.sin(2 * np.pi * T + 0.3)
    ext = half_wave_extrema(d)
    assert ext.size == 21 and np.all(np.diff(np.sign(ext)) != 0)  # 20 zero crossings of sin(2 pi t + 0.3) in 10 s
    assert np.all(np.abs(ext[1:]) < np.abs(ext[:-1]))


# -- air --------------------------------------------------------------------------------------------
RAYON = load_preset("rayon")


def _geometry_volume(muscle, x, dead):
    """V = V_dead + pi r0^2 l0 [(1 - e) - (1 - e)^3 cos^2 a0] / sin^2 a0, e = x / l0 (Tondu 2014, Section 3)."""
    a0 = math.radians(muscle.braid_angle_deg)
    e = np.asarray(x) / muscle.length
    return dead + math.pi * muscle.radius**2 * muscle.length * ((1 - e) - (1 - e) ** 3 * math.cos(a0) ** 2) \
        / math.sin(a0) ** 2


def test_twin_at_rest_at_gauge_zero_holds_atmospheric_air():
    plant = RAYON.plant(2.0)
    pn, mu = plant.pneumatics, plant.muscle
    rho_atm = pn.p_atm / (287.05 * pn.temperature)
    v0 = pn.dead_volume + math.pi * mu.radius**2 * mu.length  # at x = 0 the bracket is sin^2 a0
    m = air_mass(plant, {"x": np.zeros(3), "p": np.zeros(3)})
    np.testing.assert_allclose(m, rho_atm * v0, rtol=1e-12)
    x = np.array([0.0, 0.02, 0.04])
    p = np.array([0.0, 2.0, 4.0]) * BAR
    expected = (p + pn.p_atm) * _geometry_volume(mu, x, pn.dead_volume) / (287.05 * pn.temperature)
    np.testing.assert_allclose(air_mass(plant, {"x": x, "p": p}), expected, rtol=1e-12)


def _fill_then_vent(plant):
    p = np.concatenate((np.linspace(0.0, 4.0, 50), np.linspace(4.0, 1.0, 50)[1:])) * BAR
    return {"x": np.full(p.size, 0.01), "p": p}


def test_exhausted_air_of_a_fill_then_vent_trace():
    isothermal = _with_chain(RAYON.plant(2.0), PneumaticChain(polytropic_index=1.0))
    st = _fill_then_vent(isothermal)
    m = air_mass(isothermal, st)
    assert exhausted_air(isothermal, st) == pytest.approx(m.max() - m[-1], rel=1e-12)
    poly = _with_chain(isothermal, PneumaticChain(polytropic_index=1.2))  # a blocked vent lets out 1/n of it
    m = air_mass(poly, st)
    assert exhausted_air(poly, st) == pytest.approx((m.max() - m[-1]) / 1.2, rel=1e-12)
    st["p"][60] = np.nan
    assert math.isnan(exhausted_air(poly, st)) and math.isnan(air_mass(poly, st)[60])


def _with_chain(plant, chain):
    import dataclasses

    return dataclasses.replace(plant, pneumatics=chain)


def test_exhausted_air_equals_the_orifice_outflow_of_a_simulated_twin():
    """A step up then down on the rayon twin: the air that left, from the recorded states, against the ISO 6358
    outflow through the valve computed from the recorded muscle and converter pressures."""
    import mckibben as mk
    from mckibben.control import PressureController

    plant = RAYON.plant(2.0)
    ctl = PressureController(k_i=RAYON.k_i, p_max_bar=5.0, period=0.01)
    res = mk.simulate(plant, ctl, mk.StepSequence(times=(0.0, 3.0), levels=(0.04, 0.01)), t_end=6.0, dt=1e-3)
    st, pn = res.states, plant.pneumatics
    m = air_mass(plant, st)
    assert m[0] == pytest.approx(pn.p_atm / (287.05 * pn.temperature) * _geometry_volume(plant.muscle, 0.0,
                                                                                           pn.dead_volume))
    q = pn.orifice.mass_flow(st["pc"] + pn.p_atm, st["p"] + pn.p_atm)  # kg/s, into the muscle
    out = np.maximum(-q, 0.0)
    outflow = float(np.sum(0.5 * (out[1:] + out[:-1]) * np.diff(res.t)))
    assert outflow > 0.5 * (m.max() - m[-1])
    assert exhausted_air(plant, st) == pytest.approx(outflow, rel=1e-3)


def test_joint_air_in_both_muscles():
    plant = JointPlant(laas_joint(), p0=2.0 * BAR, pneumatics=PneumaticChain())
    j, mu, pn = plant.joint, plant.joint.muscle, plant.pneumatics
    th = np.array([-0.2, 0.0, 0.3])
    p1, p2 = np.array([1.0, 2.0, 3.0]) * BAR, np.array([3.0, 2.0, 1.0]) * BAR
    x1 = j.x0 + j.pulley_radius * (th - j.symmetric_angle)
    x2 = j.x0 - j.pulley_radius * (th - j.symmetric_angle)
    rt = 287.05 * pn.temperature
    expected = ((p1 + pn.p_atm) * _geometry_volume(mu, x1, pn.dead_volume)
                + (p2 + pn.p_atm) * _geometry_volume(mu, x2, pn.dead_volume)) / rt
    np.testing.assert_allclose(air_mass(plant, {"x": th, "p1": p1, "p2": p2}), expected, rtol=1e-12)
    # one muscle fills while the other vents: the exhaust sees the vent, the total mass barely moves
    ideal = JointPlant(laas_joint(), p0=2.0 * BAR)
    st = {"x": np.zeros(2), "p1": np.array([2.0, 3.0]) * BAR, "p2": np.array([2.0, 1.0]) * BAR}
    v = _geometry_volume(mu, j.x0, PneumaticChain().dead_volume)
    assert exhausted_air(ideal, st) == pytest.approx(1.0 * BAR * v / rt, rel=1e-12)


def test_air_refused_without_a_volume():
    st = {"x": np.zeros(3), "p": np.zeros(3), "p1": np.zeros(3), "p2": np.zeros(3)}
    with pytest.raises(ParameterError, match="no chamber volume"):
        air_mass(MusclePlant.from_ratios(), st)
    ph = AntagonisticJoint(PhenomenologicalMuscle(f_max=1500.0, x_max=0.05), 0.02, 0.1, 0.01, link_mass=0.5,
                           link_com=0.15, muscle_length=0.2)
    with pytest.raises(ParameterError, match="no volume"):
        exhausted_air(JointPlant(ph, p0=2.0 * BAR), st)
    with pytest.raises(ParameterError, match="'p'"):
        air_mass(RAYON.plant(2.0), {"x": np.zeros(3)})
    with pytest.raises(ParameterError, match="same length"):
        air_mass(RAYON.plant(2.0), {"x": np.zeros(3), "p": np.zeros(4)})


def test_run_arrays_refused():
    with pytest.raises(ParameterError, match="same length"):
        segment_iae(T, T[:-1], T)
    with pytest.raises(ParameterError, match="increasing"):
        iae(T[::-1], T, T)
    with pytest.raises(ParameterError, match="x_ref"):
        segment_iae(T, T, np.full(T.size, np.nan))
    with pytest.raises(ParameterError, match="t0"):
        iae(T, T, T, t0=10.0)
