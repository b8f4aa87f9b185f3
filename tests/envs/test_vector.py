"""The native vector environments: equal to N single environments step for step, NEXT_STEP autoreset, reset_mask."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from numpy.testing import assert_array_equal

from mckibben.envs import (AntagonisticJointEnv, AntagonisticJointVectorEnv, MuscleLiftEnv,
                           MuscleLiftVectorEnv)
from mckibben.errors import ParameterError
from mckibben.models import load_joint_preset
from mckibben.sim.vector import PARALLEL_MIN_ROWS
from tests.envs.common import JOINT, MUSCLE, RANDOMISED, random_actions

NATIVE = {MUSCLE: MuscleLiftVectorEnv, JOINT: AntagonisticJointVectorEnv}
INFO_KEYS = ("x_true", "abs_error", "stop", "fault")


def col(env, name: str) -> int:
    """The column of observation ``name`` in ``env``'s observations."""
    return env.unwrapped.task.obs_names.index(name)


def _same_step(native, ref, rows=slice(None)):
    """Rows ``rows`` of a native step equal the reference vector env's step (obs, rewards, flags, reported infos).

    Returns how many info entries were compared.
    """
    for x, y in zip(native[:4], ref[:4]):
        assert x.dtype == y.dtype
        assert_array_equal(x[rows], y)
    compared = 0
    for key in INFO_KEYS:  # SyncVectorEnv reports a key only for the rows that stepped (not those autoreset)
        if key in ref[4]:
            mask = ref[4]["_" + key]
            assert_array_equal(native[4][key][rows][mask], ref[4][key][mask])
            if isinstance(rows, slice) and rows == slice(None):  # and the same rows report it
                assert_array_equal(native[4]["_" + key], mask)
            compared += int(mask.sum())
    return compared


@pytest.mark.parametrize("env_id", [MUSCLE, JOINT])
def test_vector_env_equals_sync_vector_env_over_autoresets(env_id):
    kw, n = RANDOMISED[env_id], 4
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kw)
    assert isinstance(native, NATIVE[env_id]) and isinstance(sync, SyncVectorEnv)
    assert native.observation_space == sync.observation_space and native.action_space == sync.action_space
    first, _ = native.reset(seed=5)
    assert_array_equal(first, sync.reset(seed=5)[0])
    ends, infos = np.zeros(n, dtype=int), 0
    for actions in random_actions(native.single_action_space, 70, n):
        step = native.step(actions)
        infos += _same_step(step, sync.step(actions))
        ends += step[2] | step[3]
    assert np.all(ends >= 2), ends
    assert infos > 60 * n * len(INFO_KEYS)


@pytest.mark.parametrize("env_id", [MUSCLE, JOINT])
def test_parallel_rows_equal_single_envs_seeded_s_plus_i(env_id):
    kw, n = RANDOMISED[env_id], PARALLEL_MIN_ROWS
    rows = [0, 1, 100, n - 1]
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    ref = gym.make_vec(env_id, num_envs=len(rows), vectorization_mode="sync", **kw)
    first, _ = native.reset(seed=9)
    assert_array_equal(first[rows], ref.reset(seed=[9 + i for i in rows])[0])
    ends = 0
    for actions in random_actions(native.single_action_space, 45, n, seed=1):
        step = native.step(actions)
        _same_step(step, ref.step(actions[rows]), rows)
        ends += int(np.sum(step[3][rows]))
    assert ends >= 2 * len(rows)
    assert native.observation_space.contains(step[0])


def test_next_step_autoreset_after_truncation():
    env = MuscleLiftVectorEnv(2, episode_s=0.05)
    env.reset(seed=0)
    push = np.full((2, 1), 5.0, dtype=np.float32)
    for _ in range(5):
        obs, reward, term, trunc, _ = env.step(push)
    assert trunc.all() and not term.any() and np.all(obs[:, col(env, "p_cmd")] > 0.0)
    obs, reward, term, trunc, _ = env.step(push)  # the reset step: the action is ignored
    assert_array_equal(reward, 0.0)
    assert not term.any() and not trunc.any()
    for name in ("x", "v", "p", "p_cmd"):  # at rest, vented, on the lower stop
        assert_array_equal(obs[:, col(env, name)], 0.0)
    obs = env.step(push)[0]  # the new episode's first step, rate-limited from the vented start
    assert obs[:, col(env, "p_cmd")] == pytest.approx(0.2e5, rel=1e-6)


def test_next_step_autoreset_after_termination_resets_that_row_only():
    pre = load_joint_preset("laas-elbow")
    env = AntagonisticJointVectorEnv(2)
    env.reset(seed=0)
    hold = pre.p0 / 1e5
    actions = np.array([[pre.p_max_bar, 0.0], [hold, hold]], dtype=np.float32)  # row 0 to its upper stop
    for n in range(300):
        obs, reward, term, trunc, info = env.step(actions)
        if term[0]:
            break
    assert term[0] and info["stop"][0] and not term[1] and not trunc.any()
    obs, reward, term, trunc, _ = env.step(actions)
    assert reward[0] == 0.0 and reward[1] != 0.0 and not term.any() and not trunc.any()
    rest = pre.plant().rest_position
    assert obs[0, col(env, "x")] == pytest.approx(rest, rel=1e-6) and obs[0, col(env, "v")] == 0.0
    assert obs[0, col(env, "p1_cmd")] == pytest.approx(pre.p0) and obs[0, col(env, "p2_cmd")] == pytest.approx(pre.p0)


def test_reset_mask_resets_only_those_rows():
    kw = RANDOMISED[MUSCLE]
    a, b = MuscleLiftVectorEnv(4, **kw), MuscleLiftVectorEnv(4, **kw)
    actions = random_actions(a.single_action_space, 8, 4)
    a.reset(seed=1)
    b.reset(seed=1)
    for x in actions[:5]:
        last = a.step(x)[0]
        b.step(x)
    mask = np.array([True, False, True, False])
    obs, _ = a.reset(seed=100, options={"reset_mask": mask})
    assert_array_equal(obs[~mask], last[~mask])
    singles = {i: MuscleLiftEnv(**kw) for i in (0, 2)}
    assert_array_equal(obs[mask], [singles[i].reset(seed=100 + i)[0] for i in (0, 2)])
    for x in actions[5:]:
        sa, sb = a.step(x), b.step(x)
        for k in range(4):
            assert_array_equal(sa[k][~mask], sb[k][~mask])
        for i, single in singles.items():
            so = single.step(x[i])
            assert_array_equal(sa[0][i], so[0])
            assert (sa[1][i], sa[2][i], sa[3][i]) == so[1:4]


@pytest.mark.parametrize("mask", [np.array([1, 0, 1]), np.zeros(3, dtype=bool), np.ones(2, dtype=bool)])
def test_a_bad_reset_mask_is_refused(mask):
    env = MuscleLiftVectorEnv(3)
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="reset_mask"):
        env.reset(options={"reset_mask": mask})


def test_seeds_one_per_row():
    env = AntagonisticJointVectorEnv(2)
    obs, _ = env.reset(seed=[3, 8])
    assert_array_equal(obs, [AntagonisticJointEnv().reset(seed=s)[0] for s in (3, 8)])
    with pytest.raises(ParameterError, match="seed"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ParameterError, match="reset"):
        MuscleLiftVectorEnv(2).step(np.zeros((2, 1), dtype=np.float32))


def test_a_fault_in_one_row_leaves_the_others():
    a, b = AntagonisticJointVectorEnv(3), AntagonisticJointVectorEnv(3)
    a.reset(seed=4)
    b.reset(seed=4)
    good = np.array([[1.0, 2.0], [2.0, 2.0], [3.0, 1.0]], dtype=np.float32)
    bad = good.copy()
    bad[1, 0] = np.nan
    sa, sb = a.step(bad), b.step(good)
    assert sa[2].tolist() == [False, True, False] and sa[4]["fault"].tolist() == [False, True, False]
    assert sa[0][1, col(a, "p1_cmd")] == 0.0 and sa[0][1, col(a, "p2_cmd")] == 0.0
    keep = [0, 2]
    for k in range(4):
        assert_array_equal(sa[k][keep], sb[k][keep])


def test_spaces_of_the_vector_env_hold_what_it_returns():
    env = MuscleLiftVectorEnv(3, noise_position=10.0, noise_pressure_pa=1e7)
    single = MuscleLiftEnv()
    assert env.action_space.shape == (3, 1) and env.observation_space.shape == (3, 5)
    assert_array_equal(env.action_space.low, np.tile(single.action_space.low, (3, 1)))
    assert_array_equal(env.action_space.high, np.tile(single.action_space.high, (3, 1)))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for actions in random_actions(env.single_action_space, 5, 3):
        obs, reward, term, trunc, _ = env.step(actions)
        assert env.observation_space.contains(obs)
        assert reward.dtype == np.float64 and term.dtype == np.bool_ and trunc.dtype == np.bool_


def test_vector_rgb_array_renders_every_row():
    env = MuscleLiftVectorEnv(2, render_mode="rgb_array")
    env.reset(seed=0)  # two rows, two targets: two pictures
    frames = env.render()
    assert len(frames) == 2 and all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    assert MuscleLiftVectorEnv(2).render() is None
