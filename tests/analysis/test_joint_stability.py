"""Stability of the antagonistic joint's integral loop (issue 14, section 3).

The closed form is checked against what it summarises: numpy's roots of its own
quartic, a finite-difference torque, the eigenvalues of the exact linearisation
of the compiled kernel, the sampled loop as its period goes to 0, and closed-loop
simulations on both sides of the bound.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import types
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from mckibben.analysis import joint_stability as js
from mckibben.analysis.stability import routh_hurwitz
from mckibben.cli import main
from mckibben.control.integral import IntegralController
from mckibben.errors import ParameterError
from mckibben.models.friction.lugre import LuGreFriction
from mckibben.models.friction.textile import TextileFriction
from mckibben.models.friction.viscous import ViscousDamping
from mckibben.models.joint import AntagonisticJoint
from mckibben.models.joint_plant import JointPlant
from mckibben.models.mckibben import BAR, TonduLopezMuscle
from mckibben.models.plant import MusclePlant
from mckibben.models.pneumatics import PneumaticChain

THETA = 0.3
"""rad: an angle away from the symmetric point, so that x1 != x2 and the holding dP is not 0."""


def _joint(**kw) -> AntagonisticJoint:
    """The LAAS-CNRS elbow's geometry (gkharish/pneumaticarm7R), built in code: m, rad, kg, N m s/rad."""
    m = TonduLopezMuscle(length=0.185, radius=0.0085, braid_angle_deg=20.0, k=1.25)
    args = dict(pulley_radius=0.015, pre_contraction=0.15, inertia=0.0036, link_mass=0.5, link_com=0.12,
                viscous=0.05)
    args.update(kw)
    return AntagonisticJoint(m, **args)


@pytest.fixture(scope="module")
def plant() -> JointPlant:
    return JointPlant(_joint(), p0=2.0 * BAR, lag=0.05)


@pytest.fixture(scope="module")
def twin(plant) -> JointPlant:
    return dataclasses.replace(plant, pneumatics=PneumaticChain())


def _spectral_abscissa(coeffs) -> float:
    return float(np.max(np.roots(coeffs).real))


# ------------------------------------------------------------------ closed form
def test_closed_form_bound_is_where_the_quartic_roots_cross(plant):
    ch = js.joint_characteristic(plant, THETA)
    k = ch.ki_max
    assert k > 0.0
    # numpy's roots of the quartic: the bound is the root of the spectral abscissa in k_I
    crossing = brentq(lambda g: _spectral_abscissa(ch.coefficients(g)), 0.2 * k, 5.0 * k, xtol=1e-6 * k)
    assert crossing == pytest.approx(k, rel=1e-6)
    assert routh_hurwitz(ch.coefficients(0.99 * k)) and not routh_hurwitz(ch.coefficients(1.01 * k))


def test_closed_form_without_lag_is_c_s_over_i_b(plant):
    p = dataclasses.replace(plant, lag=0.0)
    ch = js.joint_characteristic(p, THETA)
    assert ch.lag == 0.0
    assert ch.ki_max == pytest.approx(ch.damping * ch.stiffness / (ch.inertia * ch.torque_gain), rel=1e-12)
    roots = np.roots(ch.coefficients(1.02 * ch.ki_max))  # the leading 0 is dropped: a cubic
    assert roots.size == 3 and np.max(roots.real) > 0.0


def test_torque_gain_and_stiffness_are_the_torque_derivatives(plant):
    ch = js.joint_characteristic(plant, THETA)
    j = plant.joint
    # the holding pressures hold: zero static torque
    assert abs(float(j.torque(THETA, ch.p1, ch.p2))) < 1e-9
    h = 100.0  # Pa
    b_fd = (float(j.torque(THETA, ch.p1 + h, ch.p2 - h)) - float(j.torque(THETA, ch.p1 - h, ch.p2 + h))) / (2 * h)
    assert ch.torque_gain == pytest.approx(b_fd, rel=1e-7)
    e = 1e-6
    s_fd = -(float(j.torque(THETA + e, ch.p1, ch.p2)) - float(j.torque(THETA - e, ch.p1, ch.p2))) / (2 * e)
    assert ch.stiffness == pytest.approx(s_fd, rel=1e-6)


def test_closed_form_grows_with_the_co_contraction(plant):
    ks = [js.ki_max_closed_form(dataclasses.replace(plant, p0=p * BAR), THETA) for p in (1.5, 2.0, 2.5, 3.0)]
    assert all(b > a for a, b in zip(ks, ks[1:]))


def test_no_damping_means_no_stable_gain():
    p = JointPlant(_joint(viscous=0.0), p0=2.0 * BAR, lag=0.05)
    assert js.ki_max_closed_form(p, THETA) == 0.0
    assert js.ki_max_linear(p, THETA) == 0.0


# --------------------------------------------------- exact linearisation vs closed form
def test_continuous_linearisation_has_the_quartic_and_the_common_mode(plant):
    ch = js.joint_characteristic(plant, THETA)
    k = 0.7 * ch.ki_max
    lin = js.linearise_joint(plant, THETA, k_i=k)
    assert lin.states == ("x", "v", "p1", "p2", "z") and not lin.sampled
    # the sum of the pressures decays on its own at -1/T: the fifth pole
    expected = np.sort_complex(np.append(np.roots(ch.coefficients(k)), -1.0 / plant.lag))
    got = np.sort_complex(lin.poles)
    assert np.allclose(got, expected, rtol=1e-6, atol=1e-6)
    assert lin.stable


@pytest.mark.parametrize("lag", [0.0, 0.05, 0.2])
def test_continuous_bound_is_the_closed_form_on_the_ideal_joint(plant, lag):
    p = dataclasses.replace(plant, lag=lag)
    assert js.ki_max_linear(p, THETA) == pytest.approx(js.ki_max_closed_form(p, THETA), rel=1e-8)


def test_sampled_bound_tends_to_the_closed_form(plant):
    closed = js.ki_max_closed_form(plant, THETA)
    errs = [abs(js.ki_max_linear(plant, THETA, period=h) / closed - 1.0) for h in (1e-2, 1e-3, 1e-4)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6
    assert errs[0] < 1e-3


@pytest.mark.parametrize("law", [ViscousDamping(f_v=30.0), TextileFriction(f_s=20.0, f_k=80.0, v_k=0.01)],
                         ids=["viscous", "textile"])
def test_sleeve_damping_is_the_slope_the_kernel_sees(plant, law):
    p = dataclasses.replace(plant, friction=law)
    ch = js.joint_characteristic(p, THETA)
    assert ch.sleeve_damping > 0.0
    # the law's slope at P1 = P2 = P0 (it is linear in u): 2 R^2 F_ref f'(P0 / P_max)
    r, f_ref = p.joint.pulley_radius, p.f_ref
    assert ch.sleeve_damping == pytest.approx(2 * r**2 * f_ref * law.damping_slope(p.p0 / p.p_max, f_ref), rel=1e-12)
    lin = js.linearise_joint(p, THETA, k_i=0.5 * ch.ki_max)
    a_vv = lin.a[lin.states.index("v"), lin.states.index("v")]
    assert -a_vv * ch.inertia == pytest.approx(ch.damping, rel=1e-6)


def test_textile_bound_agrees_with_its_closed_form(plant):
    # the linearisation sits on the slip branch, where the sleeves' static friction shifts the holding
    # pressures a little: the two bounds agree to about 1 %
    p = dataclasses.replace(plant, friction=TextileFriction(f_s=20.0, f_k=80.0, v_k=0.01))
    closed, lin = js.ki_max_closed_form(p, THETA), js.ki_max_linear(p, THETA)
    assert abs(closed / js.ki_max_closed_form(plant, THETA) - 1.0) > 0.05  # the sleeves matter here
    assert lin == pytest.approx(closed, rel=0.01)


def test_bound_is_where_the_sampled_loop_loses_stability(plant):
    k = js.ki_max_linear(plant, THETA, period=0.01)
    inside = js.linearise_joint(plant, THETA, k_i=0.999 * k, period=0.01)
    outside = js.linearise_joint(plant, THETA, k_i=1.001 * k, period=0.01)
    assert inside.sampled and inside.stable and not outside.stable
    assert np.max(np.abs(inside.poles)) < 1.0 < np.max(np.abs(outside.poles))


def test_a_controller_lag_matches_between_continuous_and_finely_sampled(plant):
    ctl = IntegralController(k_i=1.0, lag=0.02)
    cont = js.ki_max_linear(plant, THETA, controller=ctl)
    # the sampled lag is updated with the current command (an explicit step): first order in the period
    e3, e4 = (abs(js.ki_max_linear(plant, THETA, controller=ctl, period=h) / cont - 1.0) for h in (1e-3, 1e-4))
    assert e4 < 1e-3 and 5.0 < e3 / e4 < 20.0
    assert cont < js.ki_max_closed_form(plant, THETA)  # a second lag costs margin here
    lin = js.linearise_joint(plant, THETA, k_i=0.5 * cont, controller=ctl)
    assert lin.states[-2:] == ("z", "w")


# ------------------------------------------------------------------------ twin
def test_twin_linearisation_carries_the_pneumatic_chain(twin):
    k = js.ki_max_linear(twin, THETA)
    assert js.loop_period(twin) == 0.01
    assert 0.0 < k < math.inf
    lin = js.linearise_joint(twin, THETA, k_i=0.9 * k)
    assert lin.states == ("x", "v", "p1", "p2", "pc1", "pc2", "z") and lin.period == 0.01
    assert lin.stable and not js.linearise_joint(twin, THETA, k_i=1.1 * k).stable
    # the orifices and the volumes add lag to the converters': below the ideal joint's closed form with T_conv
    assert k < js.ki_max_closed_form(twin, THETA)


def test_twin_simulation_agrees_with_its_linear_bound(twin):
    k = js.ki_max_linear(twin, THETA)
    crit = js.GrowthCriterion(step=1e-3, t_end=6.0)  # small: the orifices are linear in a narrow band only
    assert _run(twin, 0.95 * k, crit)[0]
    assert not _run(twin, 1.05 * k, crit)[0]


def _run(plant, k, crit):
    """``(stable, why)`` of one simulated small step with the joint gain ``k`` (Pa/(rad s))."""
    from mckibben.control.reference import Step
    from mckibben.sim.engine import simulate

    ctl = IntegralController(k_i=plant.controller_gain(k), lag=0.0, period=plant.default_period or crit.dt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unstable gain may diverge: a result, not a failure
        res = simulate(plant, ctl, Step(THETA), t_end=crit.t_end, dt=crit.dt, x0=THETA - crit.step)
    return js.shrinks(res, THETA, crit)


# ------------------------------------------------------------------- simulation
def test_simulated_bound_agrees_with_the_linear_bound_frictionless(plant):
    """No sleeve friction (the joint's viscous friction only): the two bounds within 1 %."""
    b = js.ki_max_simulated(plant, THETA, rtol=1e-3)
    assert b.linear_bound == pytest.approx(js.ki_max_linear(plant, THETA, period=b.criterion.dt), rel=1e-12)
    assert b.ki_fail is not None and b.ki_fail > b.ki_max > 0.0
    assert b.ki_max == pytest.approx(b.linear_bound, rel=0.01)
    assert b.ki_fail == pytest.approx(b.linear_bound, rel=0.01)
    stable = [k for k, ok, _ in b.runs if ok]
    unstable = [k for k, ok, _ in b.runs if not ok]
    assert max(stable) < min(unstable)


def test_simulated_outcome_on_either_side_of_the_closed_form_without_lag(plant):
    p = dataclasses.replace(plant, lag=0.0)
    closed = js.ki_max_closed_form(p, THETA)
    crit = js.GrowthCriterion()
    ok_lo, why_lo = _run(p, 0.97 * closed, crit)
    ok_hi, why_hi = _run(p, 1.03 * closed, crit)
    assert ok_lo, why_lo
    assert not ok_hi and why_hi.startswith("growing")


# ------------------------------------------------------------------------- map
def test_map_matches_the_pointwise_bounds_and_marks_what_cannot_be_held(plant):
    p0s = np.array([0.6, 2.0, 3.0]) * BAR
    loads = np.array([0.0, 8.0])
    m = js.stability_map(plant, p0s, loads, THETA)
    assert m.closed_form.shape == m.linear.shape == (3, 2) and m.period is None
    p = dataclasses.replace(plant, p0=3.0 * BAR).with_load(8.0)
    assert m.closed_form[2, 1] == js.ki_max_closed_form(p, THETA)
    assert m.linear[2, 1] == pytest.approx(js.ki_max_linear(p, THETA), rel=1e-12)
    # at 0.6 bar, 8 kg at 0.12 m held at 0.3 rad would need P2 < 0 (gravity torque 10 N m times sin 0.3)
    assert math.isnan(m.closed_form[0, 1]) and math.isnan(m.linear[0, 1])
    assert np.allclose(m.linear[1:], m.closed_form[1:], rtol=1e-8)
    rows = m.rows()
    assert len(rows) == 6 and rows[5]["p0_bar"] == 3.0 and rows[5]["load_kg"] == 8.0
    assert rows[1]["ki_max_linear_bar_per_rad_s"] is None
    assert rows[5]["ki_max_closed_form_bar_per_rad_s"] == pytest.approx(m.closed_form[2, 1] / BAR)


# ---------------------------------------------------------------------- refusals
def test_refusals_name_the_argument(plant):
    with pytest.raises(ParameterError, match="`plant` must be a JointPlant"):
        js.ki_max_closed_form(MusclePlant.from_ratios(), 0.0)
    with pytest.raises(ParameterError, match="`theta` must"):
        js.ki_max_linear(plant, 5.0)
    with pytest.raises(ParameterError, match="`k_i` must"):
        js.linearise_joint(plant, THETA, k_i=-1.0)
    with pytest.raises(ParameterError, match="internal states"):
        js.ki_max_linear(dataclasses.replace(plant, friction=LuGreFriction.from_ratios(plant.f_ref)), THETA)
    with pytest.raises(ParameterError, match="clipped pressure"):
        js.ki_max_closed_form(dataclasses.replace(plant, p0=0.3 * BAR), 0.0 + 1.2)
    with pytest.raises(ParameterError, match="`controller`"):
        js.ki_max_linear(plant, THETA, controller=object())
    with pytest.raises(ParameterError, match="`step`"):
        js.GrowthCriterion(step=0.0)


# --------------------------------------------------------------------------- CLI
class _Spec:
    """What ``models.joint_presets`` returns: ``.plant(p0_bar=..., load_kg=...)``."""

    def __init__(self, twin: bool = False):
        self.twin = twin

    def plant(self, *, p0_bar, load_kg):
        p = JointPlant(_joint(), p0=p0_bar * BAR, lag=0.05,
                       pneumatics=PneumaticChain() if self.twin else None)
        return p.with_load(load_kg)


@pytest.fixture
def presets(monkeypatch):
    """The joint-file loader (another part of issue 14), stood in for by a module that builds the joint in code."""
    seen = {}
    mod = types.ModuleType("mckibben.models.joint_presets")

    def load_joint_file(path):
        seen["file"] = path
        return _Spec()

    def load_joint_preset(name):
        seen["preset"] = name
        return _Spec(twin=name == "twin")

    mod.load_joint_file, mod.load_joint_preset = load_joint_file, load_joint_preset
    monkeypatch.setitem(sys.modules, "mckibben.models.joint_presets", mod)
    return seen


def test_cli_joint_stability_json(presets, capsys):
    argv = ["stability", "--plant", "joint", "--file", "J.toml", "--p0", "2", "--theta", "0.3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert presets["file"] == "J.toml"
    plant = _Spec().plant(p0_bar=2.0, load_kg=0.0)
    assert out["ki_max_linear"] == pytest.approx(js.ki_max_linear(plant, 0.3) / BAR, rel=1e-9)
    assert out["ki_max_closed_form"] == pytest.approx(js.ki_max_closed_form(plant, 0.3) / BAR, rel=1e-12)
    assert "ideal joint" in out["ki_max_closed_form_label"]
    ch = js.joint_characteristic(plant, 0.3)
    assert out["stiffness_Nm_per_rad"] == pytest.approx(ch.stiffness)
    assert out["characteristic_coefficients"] == pytest.approx(ch.coefficients(BAR).tolist())
    assert out["period_s"] is None and out["theta_rad"] == 0.3 and out["ki_unit"] == "bar/(rad s)"


def test_cli_joint_with_a_gain_and_a_period(presets, capsys):
    argv = ["stability", "--plant", "joint", "--preset", "twin", "--p0", "2.5", "--load-kg", "0.5",
            "--theta", "0.2", "--ki", "5", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert presets["preset"] == "twin" and out["twin"] is True and out["period_s"] == 0.01
    assert out["load_kg"] == 0.5 and out["p0_bar"] == 2.5
    assert out["stable_linear"] == (5.0 < out["ki_max_linear"]) and out["poles_domain"] == "z"
    assert len(out["poles"]) == 7


def test_cli_joint_simulated_bound_in_text(presets, capsys):
    argv = ["stability", "--plant", "joint", "--theta", "0.3", "--period", "0.002", "--simulate", "--t-end", "4"]
    assert main(argv) == 0
    lines = dict(line.split(None, 1) for line in capsys.readouterr().out.splitlines())
    assert presets["preset"] == "laas-elbow"
    lin, sim = float(lines["ki_max_linear"]), float(lines["ki_max_simulated"])
    assert float(lines["period_s"]) == 0.002
    assert sim == pytest.approx(lin, rel=0.01)


@pytest.mark.parametrize("argv, msg", [
    (["--p0", "2"], "`--p0` needs --plant joint"),
    (["--plant", "joint", "--xmax", "0.1"], "`--xmax` does not apply to --plant joint"),
    (["--plant", "joint", "--controller", "pid"], "`--controller` must be integral for --plant joint"),
    (["--plant", "joint", "--dt", "0.01"], "`--dt` applies only with --simulate"),
    (["--plant", "joint", "--band", "0.1"], "`--band` does not apply to --plant joint"),
    (["--plant", "joint", "--theta", "9"], "`theta` must"),
], ids=["p0-on-muscle", "xmax", "controller", "dt", "band", "theta"])
def test_cli_joint_refusals_are_one_line(presets, capsys, argv, msg):
    assert main(["stability", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
