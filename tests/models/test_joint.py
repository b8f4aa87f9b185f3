"""The antagonistic joint's static model: torque, closed-form stiffness, equilibrium, range, co-contraction.

Expectations are computed independently of :mod:`mckibben.models.joint`: from the muscles' own force laws
(``TonduLopezMuscle.force``, ``PhenomenologicalMuscle.force``), central finite differences, a root solve
(brentq) or a fine grid.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from mckibben.control.cocontraction import split
from mckibben.errors import ParameterError
from mckibben.models.joint import AntagonisticJoint
from mckibben.models.joint_plant import JointPlant
from mckibben.models.mckibben import BAR, TonduLopezMuscle
from mckibben.models.mechanics import STANDARD_GRAVITY
from mckibben.models.muscle import PhenomenologicalMuscle

TL = TonduLopezMuscle(length=0.185, radius=0.0085, braid_angle_deg=20.0, k=1.25)
PH = PhenomenologicalMuscle(f_max=1500.0, x_max=0.05)
PH_LENGTH = 0.2


def _tl_joint(**kw):
    args = dict(muscle=TL, pulley_radius=0.015, pre_contraction=0.15, inertia=0.01, link_mass=0.8, link_com=0.1)
    args.update(kw)
    return AntagonisticJoint(**args)


def _ph_joint(**kw):
    args = dict(muscle=PH, pulley_radius=0.02, pre_contraction=0.1, inertia=0.01, link_mass=0.5, link_com=0.15,
                muscle_length=PH_LENGTH)
    args.update(kw)
    return AntagonisticJoint(**args)


def _force(joint, x, p):
    """One muscle's force, N, from the muscle's own law, at contraction x (m) and pressure p (Pa)."""
    m = joint.muscle
    if isinstance(m, TonduLopezMuscle):
        return float(m.force(p, x / m.length))
    return float(np.maximum(m.force(p / joint.p_max, x), 0.0)) if x < m.x_max else 0.0


def _torque(joint, theta, p1, p2):
    """tau = R [F(eps1, P1) - F(eps2, P2)] - (m g l_c + M g l_M) sin(theta), from the issue's formula."""
    r, x0 = joint.pulley_radius, joint.pre_contraction * joint.muscle_length
    arm = joint.link_com if joint.load_arm is None else joint.load_arm
    g_torque = (joint.link_mass * joint.link_com + joint.load_mass * arm) * STANDARD_GRAVITY
    return r * (_force(joint, x0 + r * theta, p1) - _force(joint, x0 - r * theta, p2)) - g_torque * math.sin(theta)


JOINTS = {"tondu-lopez": _tl_joint, "phenomenological": _ph_joint}


@pytest.mark.parametrize("make", JOINTS.values(), ids=JOINTS.keys())
@pytest.mark.parametrize("theta", [-0.6, -0.2, 0.0, 0.15, 0.5])
@pytest.mark.parametrize("p1, p2", [(2.0, 2.0), (3.0, 1.5), (0.8, 4.2), (5.0, 0.5)])
def test_torque_matches_the_formula_and_stiffness_the_finite_differences(make, theta, p1, p2):
    j = make()
    p1, p2 = p1 * BAR, p2 * BAR
    assert float(j.torque(theta, p1, p2)) == pytest.approx(_torque(j, theta, p1, p2), rel=1e-12, abs=1e-12)
    h = 1e-6
    fd = -(_torque(j, theta + h, p1, p2) - _torque(j, theta - h, p1, p2)) / (2.0 * h)
    assert float(j.stiffness(theta, p1, p2)) == pytest.approx(fd, rel=1e-6, abs=1e-7)


def test_stiffness_at_rest_is_2_k2_p0_plus_gravity():
    j = _tl_joint(load_mass=0.3, load_arm=0.2)
    a, k = 3.0 / math.tan(TL.alpha0) ** 2, TL.k
    k2 = 2.0 * math.pi * TL.radius**2 * a * k * (1.0 - k * 0.15) * 0.015**2 / TL.length
    g_torque = (0.8 * 0.1 + 0.3 * 0.2) * STANDARD_GRAVITY
    assert j.k2 == pytest.approx(k2, rel=1e-12)
    for p0 in (0.5 * BAR, 2.0 * BAR, 4.5 * BAR):
        assert float(j.stiffness(0.0, p0, p0)) == pytest.approx(2.0 * k2 * p0 + g_torque, rel=1e-12)


def test_phenomenological_stiffness_at_rest():
    j = _ph_joint()
    g_torque = 0.5 * 0.15 * STANDARD_GRAVITY
    for p0 in (1.0 * BAR, 3.0 * BAR):
        expected = 2.0 * 0.02**2 * (p0 / j.p_max) * PH.f_max / PH.x_max + g_torque
        assert float(j.stiffness(0.0, p0, p0)) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("make", JOINTS.values(), ids=JOINTS.keys())
@pytest.mark.parametrize("p1, p2", [(2.0, 2.0), (3.0, 1.5), (1.0, 3.5), (4.0, 3.8), (0.5, 0.0)])
def test_equilibrium_is_the_root_of_the_torque(make, p1, p2):
    j = make()
    p1, p2 = p1 * BAR, p2 * BAR
    th = j.equilibrium(p1, p2)
    lo, hi = j.theta_range
    assert abs(_torque(j, th, p1, p2)) < 1e-9
    # independently: the sign change of the torque nearest 0 on a fine grid, refined by brentq
    grid = np.linspace(lo + 1e-9, hi - 1e-9, 20001)
    tau = np.array([_torque(j, t, p1, p2) for t in grid])
    down = np.flatnonzero((tau[:-1] > 0.0) & (tau[1:] <= 0.0))
    roots = [brentq(lambda t: _torque(j, t, p1, p2), grid[i], grid[i + 1], xtol=1e-14) for i in down]
    assert th == pytest.approx(min(roots, key=abs), abs=1e-9)
    assert float(j.stiffness(th, p1, p2)) > 0.0


def test_equilibrium_moves_with_the_pressure_difference_and_is_zero_when_balanced():
    j = _tl_joint()
    assert j.equilibrium(2.0 * BAR, 2.0 * BAR) == pytest.approx(0.0, abs=1e-12)
    th = [j.equilibrium(2.0 * BAR + d, 2.0 * BAR - d) for d in np.linspace(-1.5, 1.5, 7) * BAR]
    assert np.all(np.diff(th) > 0.0)
    assert np.allclose(j.static_map([2.5 * BAR, 1.0 * BAR], 2.0 * BAR),
                       [j.equilibrium(2.5 * BAR, 2.0 * BAR), j.equilibrium(1.0 * BAR, 2.0 * BAR)])


def test_a_torque_of_one_sign_leaves_the_link_on_the_stop():
    j = _tl_joint(link_mass=0.0, stops=(-0.2, 0.3))
    assert j.equilibrium(5.0 * BAR, 0.0) == 0.3
    assert j.equilibrium(0.0, 5.0 * BAR) == -0.2


def test_range_from_maximum_contraction_and_rest_length():
    j = _tl_joint()
    x0 = 0.15 * TL.length
    # muscle 1 reaches its maximum contraction, muscle 2 its rest length: the nearer bounds theta
    reach = min(TL.x_max - x0, x0) / 0.015
    assert j.theta_limits == pytest.approx((-reach, reach))
    assert j.theta_range == j.theta_limits
    # pre-contracted beyond half the stroke: the maximum contraction binds, and muscle 1's force vanishes there
    deep = _tl_joint(pre_contraction=0.2)
    hi = deep.theta_limits[1]
    assert hi == pytest.approx((TL.x_max - 0.2 * TL.length) / 0.015)
    assert _force(deep, deep.x0 + 0.015 * hi, 5 * BAR) == pytest.approx(0.0, abs=1e-6)
    stopped = _tl_joint(stops=(-0.3, 2.5))
    assert stopped.theta_range == (-0.3, reach)


def test_cocontraction_clips_and_agrees_with_split():
    j = _tl_joint()
    for p0 in (0.0, 1.0 * BAR, 2.5 * BAR, 5.0 * BAR):
        for span in (None, 2.0 * BAR):
            plant = JointPlant(joint=j, p0=p0, span=span)
            s = j.p_max if span is None else span
            for u in (-0.5, 0.0, 0.1, 0.5, 0.77, 1.0, 1.4):
                p1, p2 = plant.pressures(u)
                assert (p1, p2) == pytest.approx(split(u, p0, s, j.p_max))
                dp = s * (2 * u - 1)
                assert p1 == pytest.approx(min(max(p0 + dp, 0.0), j.p_max))
                assert p2 == pytest.approx(min(max(p0 - dp, 0.0), j.p_max))
                assert 0.0 <= p1 <= j.p_max and 0.0 <= p2 <= j.p_max
            assert plant.pressures(float("nan")) == split(float("nan"), p0, s, j.p_max) == (0.0, 0.0)


@pytest.mark.parametrize("kw, name", [
    ({"pulley_radius": 0.0}, "pulley_radius"),
    ({"pulley_radius": float("nan")}, "pulley_radius"),
    ({"inertia": -1.0}, "inertia"),
    ({"link_mass": -0.1}, "link_mass"),
    ({"viscous": -1.0}, "viscous"),
    ({"pre_contraction": 0.9}, "pre_contraction"),
    ({"pre_contraction": -0.01}, "pre_contraction"),
    ({"stops": (0.2, 0.5)}, "stops"),
    ({"stops": (0.5, -0.5)}, "stops"),
    ({"muscle": "rubber"}, "muscle"),
])
def test_refusals(kw, name):
    with pytest.raises(ParameterError, match=name):
        _tl_joint(**kw)


def test_refusals_of_the_phenomenological_joint_and_of_equilibrium():
    with pytest.raises(ParameterError, match="muscle_length"):
        AntagonisticJoint(muscle=PH, pulley_radius=0.02, pre_contraction=0.1, inertia=0.01)
    with pytest.raises(ParameterError, match="p1"):
        _tl_joint().equilibrium(-1.0, 1.0)
    with pytest.raises(ParameterError, match="p2"):
        _tl_joint().equilibrium(1.0, float("inf"))


@settings(max_examples=60, deadline=None)
@given(
    theta=st.floats(-0.8, 0.8),
    p1=st.floats(0.2, 5.0),
    p2=st.floats(0.2, 5.0),
    radius=st.floats(0.01, 0.03),
    eps0=st.floats(0.05, 0.2),
    phenomenological=st.booleans(),
)
def test_property_stiffness_is_minus_the_torque_slope(theta, p1, p2, radius, eps0, phenomenological):
    make = _ph_joint if phenomenological else _tl_joint
    j = make(pulley_radius=radius, pre_contraction=eps0 * (0.5 if phenomenological else 1.0))
    lo, hi = j.theta_limits
    h = 1e-6
    x1, x2 = j.contractions(theta)
    m_xmax = j.x_max
    # away from the kinks (a muscle at its maximum contraction or its rest length, or a slack one)
    if not (lo + 1e-3 < theta < hi - 1e-3) or min(x1, x2) < 1e-4 or max(x1, x2) > m_xmax - 1e-4:
        return
    p1, p2 = p1 * BAR, p2 * BAR
    if min(_force(j, float(x1), p1), _force(j, float(x2), p2)) <= 1e-6:
        return
    fd = -(_torque(j, theta + h, p1, p2) - _torque(j, theta - h, p1, p2)) / (2.0 * h)
    assert float(j.stiffness(theta, p1, p2)) == pytest.approx(fd, rel=1e-5, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(p1=st.floats(0.0, 5.0), p2=st.floats(0.0, 5.0), mass=st.floats(0.0, 2.0))
def test_property_equilibrium_balances_or_rests_on_an_end(p1, p2, mass):
    j = _tl_joint(link_mass=mass, stops=(-0.5, 0.7))
    p1, p2 = p1 * BAR, p2 * BAR
    th = j.equilibrium(p1, p2)
    lo, hi = j.theta_range
    assert lo <= th <= hi
    if lo < th < hi:
        assert abs(_torque(j, th, p1, p2)) < 1e-8
    elif th == hi:
        assert _torque(j, hi, p1, p2) >= 0.0
    else:
        assert _torque(j, lo, p1, p2) <= 0.0


def test_gravity_zero_moves_where_the_vented_link_hangs_and_keeps_the_closed_form():
    """theta_g: with both muscles vented the link hangs at theta_g; the stiffness stays -d tau/d theta."""
    from tests.joint_plants import laas_joint

    j = laas_joint(gravity_zero=-0.4)
    assert j.equilibrium(0.0, 0.0) == pytest.approx(-0.4, abs=1e-9)
    h = 1e-6
    for th, p1, p2 in ((0.1, 3e5, 1e5), (-0.3, 2e5, 2e5), (0.5, 1e5, 4e5)):
        fd = -(j.torque(th + h, p1, p2) - j.torque(th - h, p1, p2)) / (2 * h)
        assert j.stiffness(th, p1, p2) == pytest.approx(float(fd), rel=1e-6)
    assert j.stiffness(0.0, 2e5, 2e5) == pytest.approx(2 * j.k2 * 2e5 + j.gravity_torque * np.cos(0.4), rel=1e-12)
