"""The tasks under the environments: arguments refused by name, the randomised rows, the counter-based noise."""

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy import stats

import mckibben as mk
from mckibben.envs import (AntagonisticJointEnv, AntagonisticJointVectorEnv, MuscleLiftEnv,
                           MuscleLiftVectorEnv)
from mckibben.envs._core import gaussian
from mckibben.envs.tasks import JointTask, MuscleTask
from mckibben.errors import ParameterError
from mckibben.models import load_joint_preset, load_preset
from tests.envs.common import JOINT, MUSCLE

REFUSED = [
    (MuscleLiftEnv, {"foo": 1}, "foo"),
    (MuscleLiftEnv, {"plant": "x"}, "plant"),
    (MuscleLiftEnv, {"load_kg": (5, 1)}, "load_kg"),
    (MuscleLiftEnv, {"load_kg": (1, 2, 3)}, "load_kg"),
    (MuscleLiftEnv, {"load_kg": float("nan")}, "load_kg"),
    (MuscleLiftEnv, {"latency_steps": 1.5}, "latency_steps"),
    (MuscleLiftEnv, {"latency_steps": (0, 2.5)}, "latency_steps"),
    (MuscleLiftEnv, {"period": 0}, "period"),
    (MuscleLiftEnv, {"episode_s": 0}, "episode_s"),
    (MuscleLiftEnv, {"targets": [0.05, 1.0]}, "targets"),
    (MuscleLiftEnv, {"targets": [-0.01]}, "targets"),
    (MuscleLiftEnv, {"target_range": (0.0, 1.0)}, "target_range"),
    (MuscleLiftEnv, {"noise_position": -1.0}, "noise_position"),
    (MuscleLiftEnv, {"geometry_spread": 0.9}, "geometry_spread"),
    (MuscleLiftEnv, {"action": "torque"}, "action"),
    (MuscleLiftEnv, {"preset": "nope"}, "preset"),
    (MuscleLiftEnv, {"render_mode": "x"}, "render_mode"),
    (AntagonisticJointEnv, {"friction": "textile"}, "friction"),  # a muscle argument
    (AntagonisticJointEnv, {"targets": [10.0]}, "targets"),
    (AntagonisticJointEnv, {"action": "x"}, "action"),
    (AntagonisticJointEnv, {"preset": "x"}, "preset"),
    (AntagonisticJointEnv, {"render_mode": "x"}, "render_mode"),
    (MuscleLiftVectorEnv, {"num_envs": 0}, "num_envs"),
    (MuscleLiftVectorEnv, {"num_envs": 2, "render_mode": "human"}, "render_mode"),
    (AntagonisticJointVectorEnv, {"num_envs": 1.5}, "num_envs"),
    (AntagonisticJointVectorEnv, {"num_envs": 2, "period": -0.01}, "period"),
]


@pytest.mark.parametrize("cls, kwargs, name", REFUSED,
                         ids=[f"{c.__name__}-{n}-{i}" for i, (c, _, n) in enumerate(REFUSED)])
def test_bad_arguments_are_refused_by_name(cls, kwargs, name):
    with pytest.raises(ParameterError, match=f"`{name}"):
        cls(**kwargs)


@pytest.mark.parametrize("env_id, kwargs, name", [(MUSCLE, {"foo": 1}, "foo"), (JOINT, {"load_kg": (2, 1)}, "load_kg")])
def test_gym_make_passes_the_refusal_on(env_id, kwargs, name):
    with pytest.raises(ParameterError, match=f"`{name}"):
        gym.make(env_id, **kwargs)
    with pytest.raises(ParameterError, match="`num_envs"):
        gym.make_vec(env_id, num_envs=0, vectorization_mode="vector_entry_point")


# -- randomisation -------------------------------------------------------------------
RANGES = dict(friction_scale=(0.5, 1.5), geometry_spread=0.1, latency_steps=(0, 3), noise_position=1e-4,
              noise_pressure_pa=500.0)


def _draws(task, n=200):
    rng = np.random.default_rng(0)
    return [task.draw_row(rng) for _ in range(n)]


def _within(values, lo, hi, cover=0.8):
    """All in [lo, hi], and spread over most of it (a draw, not a constant)."""
    values = np.asarray(values)
    assert values.min() >= lo and values.max() <= hi
    assert values.max() - values.min() >= cover * (hi - lo)


def test_twin_rows_are_drawn_within_their_ranges():
    pre = load_preset("rayon")
    draws = _draws(MuscleTask(load_kg=(2.0, 8.0), **RANGES))
    _within([d.plant.load_mass for d in draws], 2.0, 8.0)
    scale = np.array([d.plant.friction.f_s / pre.friction.f_s for d in draws])
    _within(scale, 0.5, 1.5)
    assert np.allclose([d.plant.friction.f_k / pre.friction.f_k for d in draws], scale, rtol=1e-12)
    radius = [d.plant.muscle.radius / pre.muscle.radius for d in draws]
    braid = [d.plant.muscle.braid_angle_deg / pre.muscle.braid_angle_deg for d in draws]
    _within(radius, 0.9, 1.1)
    _within(braid, 0.9, 1.1)
    assert abs(np.corrcoef(radius, braid)[0, 1]) < 0.3  # one draw per field
    assert {d.latency for d in draws} == {0, 1, 2, 3}
    assert {(d.noise_position, d.noise_pressure) for d in draws} == {(1e-4, 500.0)}


def test_phenomenological_rows_are_drawn_within_their_ranges():
    nominal = mk.MusclePlant.from_ratios(friction="textile")
    draws = _draws(MuscleTask(plant="phenomenological", load_kg=(5.0, 15.0), **RANGES))
    _within([d.plant.load.mass for d in draws], 5.0, 15.0)
    scale = np.array([d.plant.damping.f_s / nominal.damping.f_s for d in draws])
    _within(scale, 0.5, 1.5)
    assert np.allclose([d.plant.damping.f_k / nominal.damping.f_k for d in draws], scale, rtol=1e-12)
    _within([d.plant.muscle.f_max / nominal.muscle.f_max for d in draws], 0.9, 1.1)
    _within([d.plant.muscle.x_max / nominal.muscle.x_max for d in draws], 0.9, 1.1)


def test_joint_rows_are_drawn_within_their_ranges():
    pre = load_joint_preset("laas-elbow")
    draws = _draws(JointTask(load_kg=(0.0, 1.0), **RANGES))
    _within([d.plant.joint.load_mass for d in draws], 0.0, 1.0)
    _within([d.plant.friction.f_s / pre.friction_law.f_s for d in draws], 0.5, 1.5)
    _within([d.plant.joint.muscle.radius / pre.joint.muscle.radius for d in draws], 0.9, 1.1)
    assert {d.latency for d in draws} == {0, 1, 2, 3}


def test_without_randomisation_every_row_is_the_preset():
    pre = load_preset("rayon")
    for d in _draws(MuscleTask(load_kg=3.0), n=5):
        assert d.plant == pre.plant(3.0) and d.latency == 0 and (d.noise_position, d.noise_pressure) == (0.0, 0.0)


def test_random_targets_lie_in_the_target_range():
    task = MuscleTask(target_range=(0.02, 0.06), episode_s=10.0, target_hold_s=0.1)
    targets = task.draw_targets(np.random.default_rng(0))
    assert targets.shape == (100,)
    _within(targets, 0.02, 0.06)


# -- the counter-based noise -------------------------------------------------------------
N_DRAWS = 100_000


def _keys(n, seed=0):
    return np.random.default_rng(seed).integers(0, 2**63, n, dtype=np.uint64)


def _standard_normal(z):
    assert abs(z.mean()) < 0.015 and abs(z.std() - 1.0) < 0.01  # 5 and 4.5 standard errors
    assert np.mean(np.abs(z) > 1.959964) == pytest.approx(0.05, abs=0.004)
    assert stats.kstest(z, "norm").pvalue > 1e-3


def test_gaussian_is_standard_normal_across_keys_counters_and_channels():
    keys = _keys(N_DRAWS)
    zero = np.zeros(N_DRAWS, dtype=np.int64)
    across_keys = gaussian(keys, zero, 0)
    along_counter = gaussian(np.full(N_DRAWS, keys[0]), np.arange(N_DRAWS), 0)
    other_channel = gaussian(keys, zero, 1)
    for z in (across_keys, along_counter, other_channel):
        _standard_normal(z)
    assert abs(np.corrcoef(across_keys, other_channel)[0, 1]) < 0.015
    assert abs(np.corrcoef(along_counter[:-1], along_counter[1:])[0, 1]) < 0.015


def test_gaussian_does_not_depend_on_the_other_rows():
    keys = _keys(100, seed=1)
    counter = np.random.default_rng(2).integers(0, 10**6, 100)
    batch = gaussian(keys, counter, 2)
    for i in (0, 37, 99):
        assert gaussian(keys[i:i + 1], counter[i:i + 1], 2)[0] == batch[i]
    assert_array_equal(gaussian(keys[::-1], counter[::-1], 2), batch[::-1])
    changed = [gaussian(keys, counter + 1, 2), gaussian(keys, counter, 3), gaussian(keys + np.uint64(1), counter, 2)]
    assert all(np.all(c != batch) for c in changed)


@pytest.mark.parametrize("kw, name", [
    (dict(p_max_bar=4.0), "p_max_bar"), (dict(friction="viscous"), "friction"),
    (dict(plant="phenomenological", preset="metal"), "preset"),
    (dict(plant="phenomenological", friction="lugre", friction_scale=0.0), "friction_scale"),
])
def test_an_argument_the_plant_does_not_take_is_refused_by_name(kw, name):
    from mckibben.envs import MuscleLiftEnv

    with pytest.raises(ParameterError, match=f"`{name}`"):
        MuscleLiftEnv(**kw)


def test_a_row_whose_plant_state_goes_non_finite_observes_finite_numbers_and_ends():
    from mckibben.envs import MuscleLiftEnv

    env = MuscleLiftEnv(plant="phenomenological")
    env.reset(seed=0)
    env.unwrapped._batch.vp.ps[0, :] = np.nan
    obs, reward, term, trunc, info = env.step(np.array([2.0], dtype=np.float32))
    assert term and info["fault"] and np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert np.isfinite(reward)


def test_targets_stay_within_each_rows_own_range_under_a_geometry_spread():
    from mckibben.envs import MuscleLiftVectorEnv

    env = MuscleLiftVectorEnv(64, plant="phenomenological", geometry_spread=0.5, target_range=(0.05, 0.1))
    env.reset(seed=1)
    b = env._batch
    assert np.all(b.targets <= b.hi[:, None]) and (b.hi < 0.1).any()  # some rows' stroke is shorter than 0.1 m
