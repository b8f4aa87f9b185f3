"""VectorPlant: each row is the plant's own stepper (PlantStepper, JointStepper), alone or among 300 rows."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from mckibben.errors import ParameterError
from mckibben.models import load_joint_preset, load_preset
from mckibben.rig.simulated import JointStepper
from mckibben.sim import PlantStepper
from mckibben.sim.kernels import plant_kernels
from mckibben.sim.vector import PARALLEL_MIN_ROWS, VectorPlant
from tests.helpers import FRICTIONS, section22
from tests.joint_plants import joint_plant

DT = 0.01  # s, one control period
RAYON = load_preset("rayon")
LAAS = load_joint_preset("laas-elbow")


def _muscle_rows(kind):
    """Three copies of one muscle plant with different loads (one compiled kernel)."""
    if kind == "twin":
        return [RAYON.plant(m) for m in (2.0, 5.0, 8.0)]
    return [section22(kind, load_ratio=r) for r in (0.05, 0.1, 0.2)]


def _vector_of(plants, states=None):
    vp = VectorPlant(plants[0], len(plants))
    for i, p in enumerate(plants):
        vp.set_row(i, p, None if states is None else states[i])
    vp.start(np.arange(len(plants)))
    return vp


@pytest.mark.parametrize("kind", list(FRICTIONS) + ["twin"])
def test_muscle_rows_equal_plant_stepper(kind):
    plants = _muscle_rows(kind)
    vp = _vector_of(plants)
    steppers = [PlantStepper(p, max_step=DT) for p in plants]
    kern = plant_kernels(plants[0])
    rng = np.random.default_rng(0)
    force = np.array([0.0, 5.0, -3.0])  # N, upward on the load
    for s, f in zip(steppers, force):
        s.set_external_force(f)
    for _ in range(150):
        u = rng.uniform(0.0, 1.0, len(plants))
        ok = vp.step(u, DT, external=force)
        for i, s in enumerate(steppers):
            s.command(u[i])
            s.advance(DT)
        assert ok.all()
    for i, s in enumerate(steppers):
        assert_array_equal(vp.ps[i], s.ps)
        assert_array_equal(vp.cnt[i], s.cnt)
        assert vp.reading[i] == kern.measure(s.pp, s.ps)
    assert len({float(s.position) for s in steppers}) == len(steppers) and max(s.position for s in steppers) > 0.0


def _joint_rows(kind):
    if kind == "laas-elbow":
        return [LAAS.plant(load_kg=m) for m in (0.0, 0.5)]
    return [joint_plant("textile"), joint_plant("textile", p0_bar=1.0)]


@pytest.mark.parametrize("kind", ["laas-elbow", "ideal-textile"])
def test_joint_rows_equal_joint_stepper(kind):
    plants = _joint_rows(kind)
    steppers = [JointStepper(p, max_step=DT) for p in plants]
    vp = _vector_of(plants, [s.ps.copy() for s in steppers])
    names = [n for n in vp.state_layout.names if n != "t"]  # the stepper counts time; the rows need not
    cols = [vp.state_layout.index(n) for n in names]
    rng = np.random.default_rng(1)
    torque = 0.3  # N m, on every row
    for s in steppers:
        s.set_external_torque(torque)
    for _ in range(150):
        m = rng.uniform(0.0, plants[0].p_max, (len(plants), 2))
        assert vp.step(m, DT, external=np.full(len(plants), torque)).all()
        for i, s in enumerate(steppers):
            s.command(*m[i])
            s.advance(DT)
    for i, s in enumerate(steppers):
        assert_array_equal(vp.ps[i, cols], s.ps[cols])
        assert_array_equal(vp.cnt[i], s.cnt)
    assert steppers[0].angle != steppers[1].angle


def _row_alone_equals_row_among_many(plants, commands, rows, dt=DT):
    many = _vector_of(plants)
    for c in commands:
        many.step(c, dt)
    for i in rows:
        alone = _vector_of([plants[i]])
        for c in commands:
            alone.step(c[i:i + 1], dt)
        assert_array_equal(alone.ps[0], many.ps[i])
        assert_array_equal(alone.cnt[0], many.cnt[i])
        assert alone.reading[0] == many.reading[i]


def test_a_muscle_row_does_not_depend_on_the_others():
    n = 300
    assert n >= PARALLEL_MIN_ROWS  # the parallel path against the serial one of a single row
    rng = np.random.default_rng(2)
    plants = [section22("textile", load_ratio=r) for r in rng.uniform(0.02, 0.2, n)]
    commands = rng.uniform(0.0, 1.0, (40, n))
    _row_alone_equals_row_among_many(plants, commands, rows=(0, 151, n - 1))


def test_a_joint_row_does_not_depend_on_the_others():
    n = 300
    rng = np.random.default_rng(3)
    plants = [LAAS.plant(load_kg=m) for m in rng.uniform(0.0, 1.0, n)]
    commands = rng.uniform(0.0, LAAS.p_max_bar * 1e5, (40, n, 2))
    _row_alone_equals_row_among_many(plants, commands, rows=(0, 77, n - 1))


@pytest.mark.parametrize("base, other", [(RAYON.plant(5.0), section22("textile")),
                                         (section22("textile"), section22("viscous")),
                                         (section22("textile"), RAYON.plant(5.0))])
def test_set_row_refuses_a_plant_on_other_kernels(base, other):
    vp = VectorPlant(base, 2)
    before = vp.pp.copy()
    with pytest.raises(ParameterError, match="`plant`"):
        vp.set_row(1, other)
    assert_array_equal(vp.pp, before)


def test_a_row_gone_non_finite_is_flagged_and_no_longer_stepped():
    plants = _muscle_rows("twin")
    vp, ref = _vector_of(plants), _vector_of(plants)
    u = np.array([0.6, np.nan, 0.4])
    ok = vp.step(u, DT)
    assert ok.tolist() == [True, False, True] and not np.all(np.isfinite(vp.ps[1]))
    frozen, counted = vp.ps[1].copy(), vp.cnt[1].copy()
    ref.step(np.nan_to_num(u), DT)
    for _ in range(5):
        vp.step(np.full(3, 0.5), DT)
        ref.step(np.full(3, 0.5), DT)
    assert_array_equal(vp.ps[1], frozen)  # NaN where it was NaN: not stepped again
    assert_array_equal(vp.cnt[1], counted)
    assert_array_equal(vp.ps[[0, 2]], ref.ps[[0, 2]])
    vp.set_row(1, plants[1])
    vp.start([1])
    assert vp.step(np.full(3, 0.5), DT).all() and np.all(np.isfinite(vp.ps[1]))


def test_inactive_rows_are_left_as_they_are():
    vp = _vector_of(_muscle_rows("twin"))
    vp.step(np.full(3, 0.8), DT)
    before, counted = vp.ps.copy(), vp.cnt.copy()
    vp.step(np.full(3, 0.8), DT, active=np.array([False, True, False]))
    assert_array_equal(vp.ps[[0, 2]], before[[0, 2]])
    assert_array_equal(vp.cnt[[0, 2]], counted[[0, 2]])
    assert not np.array_equal(vp.ps[1], before[1])


@pytest.mark.parametrize("n", [0, 1.5, True, -2])
def test_bad_row_counts_are_refused(n):
    with pytest.raises(ParameterError, match="`n`"):
        VectorPlant(RAYON.plant(5.0), n)


def test_a_bad_interval_is_refused():
    vp = VectorPlant(RAYON.plant(5.0), 2)
    with pytest.raises(ParameterError, match="`dt`"):
        vp.step(np.zeros(2), 0.0)
