"""The Tondu-Lopez muscle, its volume, and the Chou-Hannaford form."""

import math

import numpy as np
import pytest

import mckibben as mk
from mckibben.models.mckibben import BAR, MAGIC_ANGLE_DEG, ChouHannafordMuscle, TonduLopezMuscle

RAYON = dict(length=0.36, radius=0.008, braid_angle_deg=23.0)
PLASTIC = dict(length=0.32, radius=0.006, braid_angle_deg=30.0)


@pytest.mark.parametrize("geom, f_paper_daN", [(RAYON, 105.0), (PLASTIC, 30.0)])
def test_table1_from_geometry(geom, f_paper_daN):
    m = TonduLopezMuscle(**geom)
    assert abs(m.f_max(5 * BAR) / 10.0 / f_paper_daN - 1.0) < 0.10
    assert 0.30 <= m.eps_max <= 0.40


def test_plastic_numbers_by_hand():
    # alpha0 = 30 deg: a = 3 / tan^2 = 9, b = 1 / sin^2 = 4, so F_max = pi r0^2 P * 5, eps_max = 1/3.
    m = TonduLopezMuscle(**PLASTIC)
    assert m.a == pytest.approx(9.0) and m.b == pytest.approx(4.0)
    assert m.f_max(5 * BAR) == pytest.approx(math.pi * 0.006**2 * 5e5 * 5.0)
    assert m.eps_max == pytest.approx(1.0 / 3.0)


@pytest.mark.parametrize("geom", [RAYON, PLASTIC, dict(length=0.2, radius=0.01, braid_angle_deg=40.0)])
def test_force_is_virtual_work_of_the_volume(geom):
    """For k = 1, F = -P dV/dl = (P / l0) dV/deps, to 1e-6 relative."""
    m = TonduLopezMuscle(**geom)
    eps = np.linspace(0.0, 0.98 * m.eps_max, 25)
    p = 3.0 * BAR
    h = 1e-4
    dv = (m.volume(eps + h) - m.volume(eps - h)) / (2 * h)  # V is cubic: central differences are exact
    np.testing.assert_allclose(p * dv / m.length, m.force(p, eps), rtol=1e-6, atol=1e-6 * m.f_max(p))
    np.testing.assert_allclose(m.volume_slope(eps), dv, rtol=1e-6)
    assert m.volume(0.0) == pytest.approx(m.rest_volume())


def test_force_zero_at_eps_max_and_never_negative():
    for k in (1.0, 1.2):
        m = TonduLopezMuscle(**RAYON, k=k)
        assert m.eps_max == pytest.approx((1 - math.sqrt(m.b / m.a)) / k)
        assert m.force(5 * BAR, m.eps_max) == 0.0
        assert m.force(5 * BAR, m.eps_max * (1 - 1e-9)) > 0.0
        eps = np.linspace(0, 0.9, 200)
        assert np.all(m.force(5 * BAR, eps) >= 0.0)
        assert np.all(m.force(-1 * BAR, eps) == 0.0)


def test_force_monotone_in_pressure_and_decreasing_in_contraction():
    m = TonduLopezMuscle(**RAYON, k=1.1)
    p = np.linspace(0, 5 * BAR, 30)
    for eps in (0.0, 0.1, 0.25):
        f = m.force(p, eps)
        assert np.all(np.diff(f) > 0)
    f = m.force(2 * BAR, np.linspace(0, m.eps_max, 50))
    assert np.all(np.diff(f) < 0)


def test_end_correction_shortens_the_stroke():
    assert TonduLopezMuscle(**RAYON, k=1.25).eps_max < TonduLopezMuscle(**RAYON).eps_max


def test_chou_hannaford_equals_tondu_lopez_for_k1():
    m = TonduLopezMuscle(**RAYON)
    ch = ChouHannafordMuscle.from_geometry(**RAYON)
    eps = np.linspace(0, m.eps_max, 40)
    np.testing.assert_allclose(ch.force(4 * BAR, eps), m.force(4 * BAR, eps), rtol=1e-9, atol=1e-9)
    assert ch.angle(0.0) == pytest.approx(math.radians(23.0))


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(RAYON, radius=-0.008), "`radius` must be > 0 m; got -0.008"),
        (dict(RAYON, braid_angle_deg=60.0), r"`braid_angle_deg` must lie in \(0, 54.7"),
        (dict(RAYON, braid_angle_deg=MAGIC_ANGLE_DEG), "`braid_angle_deg` must lie in"),
        (dict(RAYON, k=0.9), r"`k` \(end-effect correction\) must be >= 1; got 0.9"),
        (dict(RAYON, length=float("nan")), "`length` must be a finite real number"),
    ],
)
def test_bad_geometry(kw, msg):
    with pytest.raises(mk.ParameterError, match=msg):
        TonduLopezMuscle(**kw)
