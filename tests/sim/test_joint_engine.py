"""The antagonistic joint in the engine: its kernel against an independent ODE solve, stiction, stops, the
equilibrium start, the P0 schedule, every controller, the twin's pneumatics, the batch engine."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mckibben.control.cocontraction import split
from mckibben.control.integral import IntegralController
from mckibben.control.reference import Step, StepSequence
from mckibben.control.registry import controller_names, make_controller
from mckibben.errors import ParameterError, SimulationWarning
from mckibben.models.mckibben import BAR
from mckibben.sim.batch import simulate_batch
from mckibben.sim.counters import REST_HIGH, STICK
from mckibben.sim.engine import simulate
from mckibben.sim.stepper import PlantStepper
from tests.control.policy_files import registry_params
from tests.joint_plants import joint_plant, laas_joint


def _integral(plant, k_bar=6.0, period=1e-3):
    return IntegralController(k_i=plant.controller_gain(k_bar * BAR), lag=0.0, period=period)


def test_held_command_matches_an_independent_ode_solve():
    """Frictionless ideal joint, pressures lagging their commands: the kernel against solve_ivp on the static
    model's torque (Python, independent of the compiled code)."""
    plant = joint_plant(None, lag=0.05, joint=laas_joint(gravity_zero=-0.2))
    j = plant.joint
    u = 0.6
    m1, m2 = plant.pressures(u)
    p0 = plant.p0_at(0.0).item()

    def rhs(t, y):
        th, om, p1, p2 = y
        tau = float(j.torque(th, p1, p2, om))
        return [om, tau / j.total_inertia, (m1 - p1) / 0.05, (m2 - p2) / 0.05]

    ts = np.linspace(0.0, 2.0, 201)
    ref = solve_ivp(rhs, (0.0, 2.0), [0.0, 0.0, p0, p0], t_eval=ts, rtol=1e-11, atol=1e-13)
    errors = []
    for refine in (1, 8):  # the engine's RK4 substep (0.5 / fastest rate), then 8 times finer
        st = PlantStepper(plant, x0=0.0, equilibrium=False)
        st.hsub /= refine
        st.command(u)
        got = []
        for _ in ts[1:]:
            st.advance(0.01)
            got.append(st.position)
        errors.append(np.max(np.abs(np.array(got) - ref.y[0, 1:])))
        assert abs(st.state("p1") - ref.y[2, -1]) < 1e-3 * BAR
    assert errors[0] < 2e-5  # rad, over a swing of 0.8 rad
    assert errors[1] < errors[0] / 500  # fourth order: 8^4 = 4096 in theory


@pytest.mark.parametrize("friction", ["none", "viscous", "textile", "coulomb", "lugre"])
def test_a_constant_reference_holds_the_equilibrium_start(friction):
    plant = joint_plant(friction)
    res = simulate(plant, _integral(plant), StepSequence((0.0,), (0.4,)), t_end=2.0)
    assert abs(res.x[0] - 0.4) < 1e-12
    assert np.max(np.abs(res.x - 0.4)) < 1e-6
    p1, p2 = res.extras["p1_bar"][0] * BAR, res.extras["p2_bar"][0] * BAR
    assert abs(float(plant.joint.torque(0.4, p1, p2))) < 1e-6


def test_stiction_holds_within_its_capacity_and_slips_beyond():
    """Textile law: at rest, the link holds while |static torque| <= R F_ref r_s (u1 + u2) and moves past it."""
    plant = joint_plant("textile")
    j = plant.joint
    st0, u_eq = plant.equilibrium_start(0.2)
    p_eq = st0[plant.layouts()[1].index("p1")]
    cap = j.pulley_radius * plant.f_ref * plant.friction.f_s / plant.f_ref * 2 * plant.p0_at(0).item() / plant.p_max
    # torque change per unit of command at the holding point (both muscles, at theta = 0.2)
    def tau_at(u):
        p1, p2 = plant.pressures(u)
        return float(j.torque(0.2, p1, p2))

    du = 1e-4
    slope = (tau_at(u_eq + du) - tau_at(u_eq - du)) / (2 * du)
    inside = u_eq + 0.5 * cap / slope
    outside = u_eq + 2.0 * cap / slope
    for u, moves in ((inside, False), (outside, True)):
        s = PlantStepper(plant, x0=0.2)
        s.command(u)
        s.advance(1.0)
        assert (abs(s.position - 0.2) > 1e-4) == moves, (u, s.position)
        if not moves:
            assert s.state("mode") == STICK
    assert p_eq > 0


def test_a_full_command_drives_the_link_onto_its_upper_stop():
    plant = joint_plant("viscous", joint=laas_joint(stops=(-0.03, 0.6)))
    s = PlantStepper(plant, x0=0.0)
    s.command(1.0)
    s.advance(3.0)
    assert s.position == pytest.approx(0.6, abs=1e-12)
    assert s.state("mode") == REST_HIGH
    assert s.cnt[1] >= 1  # hard_stop_contacts


def test_external_torque_moves_the_static_equilibrium():
    """A held torque tau on a frictionless joint with held pressures: the link settles where the static torque
    balances it (a root solve of the Python model)."""
    from scipy.optimize import brentq

    plant = joint_plant("viscous")
    j = plant.joint
    s = PlantStepper(plant, x0=0.1)
    p1, p2 = s.state("p1"), s.state("p2")
    s.set_external_force(0.3)
    s.advance(20.0)
    expect = brentq(lambda th: float(j.torque(th, p1, p2)) + 0.3, 0.0, 1.0, xtol=1e-12)
    assert s.position == pytest.approx(expect, abs=1e-5)


def test_stiffness_schedule_holds_the_angle_while_p0_rises():
    plant = joint_plant("textile", schedule=((0.0, 1.0 * BAR), (4.0, 1.0 * BAR), (8.0, 4.0 * BAR)))
    res = simulate(plant, _integral(plant), Step(0.3, 0.0, 0.0), t_end=14.0)
    p1, p2 = res.extras["p1_bar"], res.extras["p2_bar"]
    assert (p1[-1] + p2[-1]) / 2 == pytest.approx(4.0, abs=0.05)
    assert (p1[3500] + p2[3500]) / 2 == pytest.approx(1.0, abs=0.05)
    assert abs(res.x[-1] - 0.3) < 5e-3
    s_lo = plant.joint.stiffness(0.3, p1[3500] * BAR, p2[3500] * BAR)
    s_hi = plant.joint.stiffness(0.3, p1[-1] * BAR, p2[-1] * BAR)
    assert s_hi > 2.5 * s_lo


@pytest.mark.parametrize("name", controller_names())
def test_every_registered_controller_runs_on_the_joint(name, tmp_path):
    plant = joint_plant("textile")
    params = {"k_i": plant.controller_gain(6.0 * BAR)} if name == "integral" else registry_params(name, tmp_path)
    ctl = make_controller(name, **params)
    if ctl.period is None:
        ctl = make_controller(name, period=1e-3, **params)
    ref = StepSequence((0.0, 1.0), (0.0, 0.3))
    if name == "policy":  # no integral state to hold the start's command: it says so, and starts vented
        with pytest.warns(SimulationWarning, match="'policy' controller cannot hold the start"):
            res = simulate(plant, ctl, ref, t_end=3.0)
    else:
        res = simulate(plant, ctl, ref, t_end=3.0)
    assert not res.diverged
    assert np.all((res.u >= 0.0) & (res.u <= 1.0))
    assert np.all(np.isfinite(res.x)) and plant.x_min <= res.x.min() and res.x.max() <= plant.x_max


def test_the_twin_pressures_lag_through_converter_and_orifice():
    plant = joint_plant("textile", twin=True)
    s = PlantStepper(plant, x0=0.0)
    p_start = s.state("p1")
    u = plant.command_for(1.0 * BAR)
    m1, _ = plant.pressures(u)
    s.command(u)
    s.advance(0.01)
    assert p_start < s.state("p1") < m1  # lagging, not jumping
    assert s.state("pc1") > s.state("p1")  # the converter leads the muscle
    s.advance(5.0)
    assert s.state("p1") == pytest.approx(m1, rel=1e-3)


def test_batch_rows_equal_simulate_on_joints():
    plant = joint_plant("textile")
    ctls = [_integral(plant, k) for k in (3.0, 6.0)]
    b = simulate_batch([plant] * 2, ctls, x_d=0.3, t_end=4.0)
    for i, c in enumerate(ctls):
        r = simulate(plant, c, 0.3, t_end=4.0, x0=0.0)
        assert b.table["final_x_m"][i] == pytest.approx(r.x[-1], abs=1e-12)
        assert b.table["max_x_m"][i] == pytest.approx(r.x.max(), abs=1e-12)


def test_split_clips_each_pressure_and_vents_on_nan():
    assert split(1.0, 2.0 * BAR, 5.0 * BAR, 5.0 * BAR) == (5.0 * BAR, 0.0)
    assert split(0.5, 2.0 * BAR, 5.0 * BAR, 5.0 * BAR) == (2.0 * BAR, 2.0 * BAR)
    assert split(math.nan, 2.0 * BAR, 5.0 * BAR, 5.0 * BAR) == (0.0, 0.0)


def test_a_reference_outside_the_range_of_motion_is_refused():
    plant = joint_plant("textile")
    with pytest.raises(ParameterError, match="x_min, x_max"):
        simulate(plant, _integral(plant), lambda t: 0.0 * t + 2.5, t_end=1.0)
    with pytest.raises(ParameterError, match="x_d"):
        simulate(plant, _integral(plant), Step(-3.0), t_end=1.0)
