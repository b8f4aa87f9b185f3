"""The exact linearisation for every controller of the registry, through its compiled law only."""

import dataclasses
import math
import warnings
from typing import ClassVar

import numpy as np
import pytest
from scipy.linalg import expm

import mckibben as mk
from mckibben.analysis import simbound as sb
from mckibben.analysis import stability as st
from mckibben.control import IntegralController, PIController, PIDController, SlidingModeController
from mckibben.control.registry import controller_names, make_controller
from mckibben.layout import Layout
from mckibben.models.presets import load_preset
from tests.helpers import FRICTIONS, section22

XD = 0.07


def _default(name, **kw):
    """The registry's controller ``name`` with its defaults (the integral: k_i = 10, sampled at 1 ms)."""
    if name == "integral":
        kw = {"k_i": 10.0, "period": 1e-3, **kw}
    return make_controller(name, **kw)


# ------------------------------------------------------- an independent discrete loop
def _viscous_zoh(plant, u_d, h):
    """``(Phi, Gamma)`` of the viscous plant written out by hand (Eq. (3)), held command over ``h`` s."""
    g, x_max = plant.accel_gain, plant.x_max
    c_v = plant.damping.f_v / plant.muscle.f_max
    a = np.array([[0.0, 1.0, 0.0], [-g * u_d / x_max, -g * c_v, g * (1.0 - XD / x_max)], [0.0, 0.0, 0.0]])
    e = expm(a * h)
    return e[:2, :2], e[:2, 2]


def _pid_loop(plant, ctl, u_d):
    """The PID recursion (issue 13, section 5) linearised by hand; states (x, v, z, d, x_prev, w)."""
    h, t_f = ctl.period, ctl.t_f
    phi, gam = _viscous_zoh(plant, u_d, h)
    a_lag = -math.expm1(-h / ctl.lag)
    # Rows: the new values as linear maps of (x, v, z, d, x_prev, w) just before the sample.
    e = np.array([-1.0, 0, 0, 0, 0, 0])
    z = np.array([0.0, 0, 1, 0, 0, 0]) + h * e
    d = (t_f * np.array([0.0, 0, 0, 1, 0, 0]) - ctl.k_d * np.array([1.0, 0, 0, 0, -1, 0])) / (t_f + h)
    uc = ctl.k_p * e + ctl.k_i * z + d
    w = np.array([0.0, 0, 0, 0, 0, 1]) * (1 - a_lag) + a_lag * uc
    xp = np.array([1.0, 0, 0, 0, 0, 0])
    plant_rows = np.column_stack([phi, np.zeros((2, 4))]) + np.outer(gam, w)
    return np.vstack([plant_rows, z, d, xp, w])


def _smc_loop(plant, ctl, u_d):
    """The sliding-mode recursion inside its boundary layer, by hand; states (x, v, z, v_f, x_prev, w)."""
    h, t_f = ctl.period, ctl.t_f
    phi, gam = _viscous_zoh(plant, u_d, h)
    a_lag = -math.expm1(-h / ctl.lag)
    e = np.array([-1.0, 0, 0, 0, 0, 0])
    vf = (t_f * np.array([0.0, 0, 0, 1, 0, 0]) + np.array([1.0, 0, 0, 0, -1, 0])) / (t_f + h)
    s = ctl.lam * e - vf
    z = np.array([0.0, 0, 1, 0, 0, 0]) + h * e
    uc = ctl.k_s * s / ctl.phi + ctl.k_i * z
    w = np.array([0.0, 0, 0, 0, 0, 1]) * (1 - a_lag) + a_lag * uc
    xp = np.array([1.0, 0, 0, 0, 0, 0])
    plant_rows = np.column_stack([phi, np.zeros((2, 4))]) + np.outer(gam, w)
    return np.vstack([plant_rows, z, vf, xp, w])


def test_pid_linearisation_is_the_recursion_written_out():
    p = section22("viscous")
    ctl = PIDController(k_p=8.0, k_i=30.0, k_d=0.7, t_f=0.015, lag=0.04, period=2e-3)
    lin = st.linearise(p, ctl, XD)
    assert lin.states == ("x", "v", "z", "d", "x_prev", "w") and lin.sampled and lin.period == 2e-3
    u_d = p.load_ratio / (1.0 - XD / p.x_max)  # viscous: no friction at rest
    np.testing.assert_allclose(lin.a, _pid_loop(p, ctl, u_d), rtol=1e-8, atol=1e-10)


def test_smc_linearisation_is_the_recursion_inside_its_layer():
    p = section22("viscous")
    ctl = SlidingModeController()
    lin = st.linearise(p, ctl, XD)
    assert lin.states == ("x", "v", "z", "smc_v", "x_prev", "w")  # the filtered rate keeps its own name
    u_d = p.load_ratio / (1.0 - XD / p.x_max)
    np.testing.assert_allclose(lin.a, _smc_loop(p, ctl, u_d), rtol=1e-8, atol=1e-10)
    assert lin.gain_name == "k_s" and lin.gain == ctl.k_s and lin.k_i == ctl.k_i


def test_pid_without_p_and_d_linearises_as_the_integral():
    p = section22("textile")
    pid = PIDController(k_p=0.0, k_i=25.0, k_d=0.0, period=5e-3)
    ref = IntegralController(25.0, period=5e-3)
    a, b = st.linearise(p, pid, XD), st.linearise(p, ref, XD)
    assert a.states == b.states == ("x", "v", "z", "w")
    np.testing.assert_allclose(a.a, b.a, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.b, b.b, rtol=1e-9, atol=1e-12)
    assert st.ki_max_linear(p, pid, XD) == pytest.approx(st.ki_max_linear(p, ref, XD), rel=1e-9)


# A learned policy has no closed-form equilibrium: linearise refuses it (tests/control/test_policy.py).
LINEARISABLE = [n for n in controller_names() if n != "policy"]


@pytest.mark.parametrize("friction", FRICTIONS)
@pytest.mark.parametrize("name", LINEARISABLE)
def test_every_registry_controller_linearises_on_every_law(name, friction):
    lin = st.linearise(section22(friction), _default(name), XD)
    ctl = _default(name)
    assert lin.states[:2] == ("x", "v") and len(lin.states) == 2 + len(ctl.dynamic_states())
    assert lin.a.shape == (len(lin.states),) * 2 and np.all(np.isfinite(lin.a))
    # Integral action: a constant reference offset is followed exactly, C (I - A)^-1 B = 1.
    dc = (lin.c @ np.linalg.solve(np.eye(len(lin.states)) - lin.a, lin.b))[0, 0]
    assert dc == pytest.approx(1.0, rel=1e-6)
    if friction == "viscous":
        assert lin.stable  # the defaults settle on the Section 2.2 plant
    if friction == "none":
        assert not lin.stable or name in ("pid", "smc")  # only a derivative term can damp an undamped plant


@pytest.mark.parametrize("ctl", [PIDController(), SlidingModeController()], ids=["pid", "smc"])
def test_sampled_linearisation_predicts_the_simulated_small_step(ctl):
    """The generic sampled linearisation follows the nonlinear simulator near x_d."""
    p = section22("viscous")
    t0, t1, delta = 20.0, 2.0, 1e-5
    runs = []
    for d in (0.0, delta):  # the difference of the two removes what is left of the first transient
        with warnings.catch_warnings():
            warnings.simplefilter("error", mk.SimulationWarning)
            ref = mk.StepSequence((0.0, t0), (XD, XD + d))
            runs.append(mk.simulate(p, ctl, ref, t_end=t0 + t1, dt=ctl.period).x)
    k0 = int(round(t0 / ctl.period))
    dx = runs[1][k0:] - runs[0][k0:]
    lin = st.linearise(p, ctl, XD)
    xi = np.zeros(lin.a.shape[0])
    pred = [0.0]
    for _ in range(dx.size - 1):
        xi = lin.a @ xi + lin.b[:, 0] * delta
        pred.append(xi[0])
    assert np.max(np.abs(dx)) > 0.5 * delta
    assert np.max(np.abs(dx - np.array(pred))) < 0.01 * delta


# ------------------------------------------------------------- the largest gain
def test_pid_bound_agrees_with_simulation():
    """Just below the linear k_I bound the PID settles; just above it ends on a large limit cycle."""
    p = section22("viscous")
    ctl = PIDController()
    k = st.ki_max_linear(p, ctl, XD)
    assert k == st.gain_max_linear(p, ctl, XD)  # GAIN is k_i
    crit = sb.SettlingCriterion(t_end=40.0)
    verdicts = []
    for f in (0.97, 1.03):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mk.SimulationWarning)
            res = mk.simulate(p, ctl.with_gain(f * k), mk.Step(XD), t_end=crit.t_end, dt=1e-3)
        verdicts.append(sb.settles(res, XD, criterion=crit)[0])
    assert verdicts == [True, False]
    assert sb.ki_max_simulated(p, ctl, XD, rtol=0.01, criterion=crit).ki_max == pytest.approx(k, rel=0.03)


@pytest.mark.parametrize("ctl", [PIController(), SlidingModeController(), IntegralController(5.0, period=0.01)],
                         ids=["pi", "smc", "integral"])
def test_gain_bound_is_a_stability_boundary(ctl):
    p = section22("textile")
    field = ctl.GAIN
    k = st.gain_max_linear(p, ctl, XD)
    assert 0.0 < k < math.inf
    assert st.linearise(p, ctl.with_gain(0.999 * k, field), XD).stable
    assert not st.linearise(p, ctl.with_gain(1.001 * k, field), XD).stable


def test_ki_max_linear_is_gain_max_linear_of_k_i():
    p = section22("viscous")
    for ctl in (IntegralController(10.0), IntegralController(10.0, period=0.01), SlidingModeController()):
        assert st.ki_max_linear(p, ctl, XD) == st.gain_max_linear(p, ctl, XD, gain="k_i")


def test_gain_errors():
    p = section22("viscous")
    with pytest.raises(mk.ParameterError, match=r"`gain` must be a field of PIDController \(k_p, k_i"):
        st.gain_max_linear(p, PIDController(), XD, gain="k_x")
    with pytest.raises(mk.ParameterError, match="`stop` must be > start = 10"):
        st.gain_max_linear(p, PIDController(), XD, start=10.0, stop=1.0)


# ------------------------------------------------------------------- refusals
def test_narrow_boundary_layer_cannot_be_linearised():
    p = section22("viscous")
    with pytest.raises(mk.ParameterError, match="cannot be linearised: it is not differentiable along"):
        st.linearise(p, SlidingModeController(phi=1e-6), XD)
    # A layer that the finer steps resolve is linearised, and it is the layer's linear law.
    lin = st.linearise(p, SlidingModeController(phi=1e-3), XD)
    assert np.all(np.isfinite(lin.a))


def test_pid_without_derivative_filter_is_resolved_by_finer_steps():
    """A backward difference at 1 ms saturates the command over the first steps; the finer table resolves it."""
    p = section22("viscous")
    ctl = PIDController(t_f=0.0, lag=0.0)
    lin = st.linearise(p, ctl, XD)
    assert lin.states == ("x", "v", "z", "x_prev")
    u_d = p.load_ratio / (1.0 - XD / p.x_max)
    phi, gam = _viscous_zoh(p, u_d, ctl.period)
    h = ctl.period
    # u = k_p (r - x) + k_i (z + h (r - x)) - k_d (x - x_prev) / h, per unit of (x, v, z, x_prev).
    du = np.array([-ctl.k_p - ctl.k_i * h - ctl.k_d / h, 0.0, ctl.k_i, ctl.k_d / h])
    expected = np.vstack([np.column_stack([phi, np.zeros((2, 2))]) + np.outer(gam, du),
                          [-h, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(lin.a, expected, rtol=1e-8, atol=1e-10)


def test_no_equilibrium_is_refused_by_name():
    p = section22("viscous")
    with pytest.raises(mk.ParameterError, match=r"`u_0` must equal u_d = 0.3333.* k_i = 0"):
        st.linearise(p, SlidingModeController(k_i=0.0, u_0=0.3), XD)
    holding = p.load_ratio / (1.0 - XD / p.x_max)
    lin = st.linearise(p, SlidingModeController(k_i=0.0, u_0=holding), XD)  # u_0 = u_d: a fixed point
    assert "z" not in lin.states
    with pytest.raises(mk.ParameterError, match=r"`k_i` must be > 0 1/\(m s\) for the PID to hold"):
        st.linearise(p, PIDController(k_i=0.0), XD)


@dataclasses.dataclass(frozen=True)
class _WrongFixedPoint(PIDController):
    def equilibrium_state(self, x_d, u_d):
        return super().equilibrium_state(x_d, 0.5 * u_d)


@dataclasses.dataclass(frozen=True)
class _Renamed(IntegralController):
    name: ClassVar[str] = "renamed"


def test_protocol_errors():
    p = section22("viscous")
    with pytest.raises(mk.ParameterError, match="is not a fixed point of its law"):
        st.linearise(p, _WrongFixedPoint(), XD)
    with pytest.raises(mk.ParameterError, match=r"'renamed' has no continuous-time linearisation .*give it a sampling period \(period="):
        st.linearise(p, _Renamed(10.0), XD)
    assert st.linearise(p, _Renamed(10.0, period=1e-3), XD).sampled  # sampled: through its law, like any


@dataclasses.dataclass(frozen=True)
class _WithBristles(mk.MusclePlant):
    """A muscle plant whose friction law would carry a state (as LuGre's bristle deflection does)."""

    def layouts(self):
        params, state = super().layouts()
        return params, state.concat(Layout("z_b", units=("m",)))


def test_a_friction_state_is_refused_not_dropped():
    p = section22("viscous")
    with_state = _WithBristles(muscle=p.muscle, load=p.load, damping=p.damping)
    with pytest.raises(mk.ParameterError, match=r"'viscous' cannot be linearised yet: its internal state\(s\) z_b"):
        st.linearise(with_state, IntegralController(10.0), XD)
    assert np.isnan(st.stability_margins([with_state], [IntegralController(10.0)], [XD])[0])


def test_dynamic_states():
    assert PIDController().dynamic_states() == ("z", "d", "x_prev", "w")
    assert PIController().dynamic_states() == ("z", "w")
    assert PIDController(t_f=0.0, lag=0.0).dynamic_states() == ("z", "x_prev")
    assert SlidingModeController(k_s=0.0, k_i=0.0).dynamic_states() == ("w",)
    assert IntegralController(1.0, lag=0.0).dynamic_states() == ("z",)


# --------------------------------------------------------------- many runs at once
def test_stability_margins_are_the_per_run_margins():
    pv, pt = section22("viscous"), section22("textile")
    runs = [(pv, IntegralController(k), XD) for k in (5.0, 50.0, 500.0)]
    runs += [(pt, IntegralController(k, lag_on="reference"), xd) for k in (5.0, 50.0) for xd in (0.03, XD)]
    runs += [(pv, IntegralController(k, period=0.01), XD) for k in (5.0, 300.0)]
    runs += [(pv, PIDController(k_i=k), XD) for k in (10.0, 900.0)] + [(pt, SlidingModeController(), XD)]
    refused = [(pv, IntegralController(10.0), 0.095),  # cannot be held
               (pv, SlidingModeController(phi=1e-6), XD),  # cannot be linearised
               (load_preset("rayon").plant(1.0), IntegralController(10.0, period=1e-3), XD)]  # not a muscle plant
    plants, ctls, xds = zip(*(runs + refused))
    got = st.stability_margins(plants, ctls, xds)
    expected = [st.linearise(*r).margin for r in runs]
    np.testing.assert_array_equal(got[: len(runs)], expected)
    assert np.all(np.isnan(got[len(runs):]))
    assert {True, False} <= {bool(m > 0) for m in expected}
    with pytest.raises(mk.ParameterError, match="one entry per run"):
        st.stability_margins(plants[:2], ctls, xds)
