"""The rig twin through the same simulator."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mckibben as mk
from mckibben.control.pressure import PressureController
from mckibben.models.mckibben import BAR
from mckibben.models.presets import load_preset


def _run(load, ref, *, k=None, t_end=20.0, dt=1e-3, preset="rayon"):
    p = load_preset(preset)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mk.SimulationWarning)
        return mk.simulate(p.plant(load), mk.PressureController.from_preset(p, k), ref, t_end=t_end, dt=dt)


def test_settles_where_the_static_model_says():
    """At rest the net force lies inside the stiction band of the pressure reached."""
    p = load_preset("rayon")
    plant = p.plant(5.0)
    res = _run(5.0, mk.Step(0.07))
    x, pf = res.x[-1], res.extras["p_muscle_bar"][-1] * BAR
    assert abs(x - 0.07) < 0.5e-3
    assert res.mode[-1] == 1  # stuck
    net = float(p.muscle.force_at(pf, x)) - plant.bladder_stiffness * x - plant.weight
    assert abs(net) <= float(p.friction.static_limit(pf)) + 1e-9
    assert 0.0 < pf < plant.p_max
    assert set(res.columns()) >= {"p_muscle_bar", "p_converter_bar", "x_m", "u"}


def test_single_effect_descent_is_open_loop():
    """A downward step drives the command to 0: the muscle exhausts and falls, then control resumes."""
    ref = mk.StepSequence((0.0, 8.0), (0.09, 0.02))
    res = _run(1.0, ref, t_end=20.0)
    after = res.t > 8.0
    zero = after & (res.u == 0.0)
    assert np.any(zero)  # the integral went negative: command 0, converter exhausts
    assert res.extras["p_muscle_bar"][after].min() < 1e-3  # the muscle empties
    assert np.min(res.x[after]) < 0.015  # it falls past the target, nothing brakes it
    assert res.counters["rest_landings"] >= 1
    assert res.x[-1] == pytest.approx(0.02, abs=1e-3)  # and control takes over again from below


def test_heavy_load_fill_matches_the_python_model():
    """Muscle blocked by a load it cannot lift: the kernel's pressure equals the Python chain's ODE."""
    p = load_preset("rayon")
    plant = p.plant(300.0)
    ctl = PressureController(k_i=1e6)  # saturates at 5 bar at once
    res = mk.simulate(plant, ctl, mk.Step(0.05), t_end=2.0, dt=1e-3)
    assert np.all(res.x == 0.0)
    ch = plant.pneumatics
    vol = float(p.muscle.volume(0.0)) + ch.dead_volume
    tau = ch.converter.time_constant
    pmax = plant.p_max

    def rhs(t, y):
        pm, pc = y
        return [float(ch.pressure_rate(pm, pc, vol, 0.0)), (pmax - pc) / tau]

    # The first controller sample at t = 0 sets u = 1.
    sol = solve_ivp(rhs, (0, 2.0), [0.0, 0.0], t_eval=res.t, rtol=1e-10, atol=1e-6, method="LSODA")
    np.testing.assert_allclose(res.extras["p_muscle_bar"], sol.y[0] / BAR, atol=2e-4)
    np.testing.assert_allclose(res.extras["p_converter_bar"], sol.y[1] / BAR, atol=2e-4)


def test_encoder_quantisation_is_what_the_controller_sees():
    p = load_preset("metal")
    q = p.mechanics.resolution
    assert q == pytest.approx(2 * np.pi * 0.02 / 20000)
    res = _run(1.0, mk.Step(0.05), preset="metal")
    assert abs(res.x[-1] - 0.05) < 0.6 * q + 2e-6


def test_step_refinement_converges():
    ref = mk.StepSequence((0.0, 4.0), (0.02, 0.09))
    a = _run(5.0, ref, t_end=10.0, dt=1e-3)
    b = _run(5.0, ref, t_end=10.0, dt=5e-4)
    assert np.max(np.abs(a.x - b.x[::2])) < 2e-4


def test_twin_input_errors():
    p = load_preset("rayon")
    with pytest.raises(mk.ParameterError, match="drives a TwinPlant only"):
        mk.simulate(mk.MusclePlant.from_ratios(), PressureController(10.0), mk.Step(0.07), t_end=1.0)
    with pytest.raises(mk.ParameterError, match="`method` must be 'hybrid' for a TwinPlant"):
        mk.simulate(p.plant(1.0), mk.PressureController.from_preset(p), mk.Step(0.07), t_end=1.0, method="moreau")
    with pytest.raises(mk.ParameterError, match=r"`x_d` must lie in \(0, 0.134"):
        mk.simulate(p.plant(1.0), mk.PressureController.from_preset(p), mk.Step(0.2), t_end=1.0)
    with pytest.raises(mk.ParameterError, match=r"`load_mass` must lie in \[0, 500\] kg; got -1"):
        p.plant(-1.0)
    with pytest.raises(mk.ParameterError, match="`p_max_bar` must equal the rig's full scale 5 bar; got 6"):
        mk.simulate(p.plant(1.0), PressureController(10.0, p_max_bar=6.0), mk.Step(0.07), t_end=1.0)


def test_external_force_is_an_operator_holding_the_load():
    p = load_preset("rayon")
    plant = p.plant(5.0)
    w = plant.weight

    def hand(t):
        return np.where((t >= 6.0) & (t < 9.0), w, 0.0)  # carries the whole weight for 3 s

    ref = mk.Step(0.05)
    free = mk.simulate(plant, mk.PressureController.from_preset(p), ref, t_end=15.0)
    held = mk.simulate(plant, mk.PressureController.from_preset(p), ref, t_end=15.0, external_force=hand)
    during = (held.t > 6.0) & (held.t < 9.0)
    np.testing.assert_allclose(held.x[held.t < 6.0], free.x[free.t < 6.0])
    # Unloaded, the loop lowers the pressure to what the bladder alone needs.
    assert held.extras["p_muscle_bar"][during][-1] < 0.6 * free.extras["p_muscle_bar"][during][-1]
    assert abs(held.x[-1] - 0.05) < 1e-3  # back on target after the release
    with pytest.raises(mk.ParameterError, match="`external_force` is supported for the twins and the joint only"):
        mk.simulate(mk.MusclePlant.from_ratios(), mk.IntegralController(10.0), ref, t_end=1.0, external_force=hand)
    with pytest.raises(mk.ParameterError, match="`external_force` must be a callable"):
        mk.simulate(plant, mk.PressureController.from_preset(p), ref, t_end=1.0, external_force=3.0)
