"""The single environments: check_env, seeding, spaces, the action's path to the plant, ends of episodes, rendering."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.testing import assert_allclose, assert_array_equal

from mckibben.envs import AntagonisticJointEnv, MuscleLiftEnv
from mckibben.errors import DisplayWarning
from mckibben.models import load_joint_preset, load_preset
from tests.envs.common import JOINT, MUSCLE, RANDOMISED, random_actions, rollout

BAR = 1e5  # Pa
RAYON = load_preset("rayon")
LAAS = load_joint_preset("laas-elbow")


def col(env, name: str) -> int:
    """The column of observation ``name`` (``x``, ``v``, ``p``, ``x_ref``, ``p_cmd``...) in ``env``'s observations."""
    return env.unwrapped.task.obs_names.index(name)


def f32(*values) -> np.ndarray:
    return np.array(values, dtype=np.float32)


# -- Gymnasium's checker -------------------------------------------------------------
CHECKED = [
    (MUSCLE, {}), (MUSCLE, {"plant": "phenomenological"}), (MUSCLE, {"action": "increment"}),
    (MUSCLE, {"observation": "position"}), (MUSCLE, RANDOMISED[MUSCLE]),
    (JOINT, {}), (JOINT, {"action": "cocontraction"}), (JOINT, {"observation": "position"}),
    (JOINT, RANDOMISED[JOINT]),
]
TOLERATED = ("we recommend using a symmetric and normalized space",)
"""check_env's advice we do not follow (the actions are pressures in bar, as documented)."""


def _case_id(value) -> str:
    if isinstance(value, str):
        return value.split("/")[-1]
    return "randomised" if "latency_steps" in value else ",".join(f"{k}={w}" for k, w in value.items()) or "default"


@pytest.mark.parametrize("env_id, kwargs", CHECKED, ids=_case_id)
def test_check_env_passes(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    assert env.spec is not None and env.spec.id == env_id.split(":")[1]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    display = [w for w in caught if issubclass(w.category, DisplayWarning)]
    others = [str(w.message) for w in caught if w not in display and not any(t in str(w.message) for t in TOLERATED)]
    assert others == []
    assert display, "check_env made no 'human' environment: the render modes were not exercised"


# -- seeding -------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [MUSCLE, JOINT])
def test_same_seed_same_trajectory_and_another_seed_another(env_id):
    kw = RANDOMISED[env_id]
    a, b = gym.make(env_id, **kw), gym.make(env_id, **kw)
    actions = random_actions(a.action_space, 45)
    first = rollout(a, actions, seed=3)
    for x, y in zip(first, rollout(b, actions, seed=3)):
        assert_array_equal(x, y)
    for x, y in zip(first, rollout(a, actions, seed=3)):  # a reseeded environment forgets its past episodes
        assert_array_equal(x, y)
    other = rollout(b, actions, seed=4)
    assert not np.array_equal(first[0], other[0]) and not np.array_equal(first[1], other[1])
    assert first[3].sum() >= 2, "the rollout should span autoresets (20-step episodes)"
    assert all(a.observation_space.contains(o) for o in first[0])


# -- spaces ----------------------------------------------------------------------------
def test_action_spaces_as_documented():
    p_max = RAYON.pneumatics.converter.p_max_bar
    cases = [
        (MuscleLiftEnv(), [0.0], [p_max]),
        (MuscleLiftEnv(action="increment", max_increment_bar=0.3), [-0.3], [0.3]),
        (MuscleLiftEnv(plant="phenomenological", p_max_bar=6.0), [0.0], [6.0]),
        (AntagonisticJointEnv(), [0.0, 0.0], [LAAS.p_max_bar] * 2),
        (AntagonisticJointEnv(action="cocontraction"), [-LAAS.p_max_bar, 0.0], [LAAS.p_max_bar] * 2),
    ]
    for env, low, high in cases:
        space = env.action_space
        assert space.dtype == np.float32 and space.shape == (len(low),)
        assert_allclose(space.low, low, rtol=1e-7)
        assert_allclose(space.high, high, rtol=1e-7)


def test_observation_bounds_as_documented():
    env = MuscleLiftEnv()
    low, high = env.observation_space.low, env.observation_space.high
    x_max = RAYON.plant(5.0).x_max
    assert (low[col(env, "p_cmd")], high[col(env, "p_cmd")]) == (0.0, np.float32(5.0 * BAR))
    assert (low[col(env, "v")], high[col(env, "v")]) == (-2.0, 2.0)
    assert low[col(env, "x")] < 0.0 and high[col(env, "x")] > np.float32(x_max)
    assert (low[col(env, "x_ref")], high[col(env, "x_ref")]) == (0.0, np.float32(x_max))
    joint = AntagonisticJointEnv(observation="position")
    assert joint.unwrapped.task.obs_names == ["x", "v", "x_ref", "p1_cmd", "p2_cmd"]
    assert_allclose(joint.observation_space.low[col(joint, "x_ref")], LAAS.joint.stops[0], rtol=1e-6)
    assert_allclose(joint.observation_space.high[col(joint, "x_ref")], LAAS.joint.stops[1], rtol=1e-6)


@pytest.mark.parametrize("env_id, kwargs", [(MUSCLE, {}), (MUSCLE, {"plant": "phenomenological"}),
                                            (JOINT, {}), (JOINT, {"action": "cocontraction"})])
def test_observations_are_clipped_into_the_box_under_large_noise(env_id, kwargs):
    env = gym.make(env_id, noise_position=10.0, noise_pressure_pa=1e7, **kwargs)
    seen = [env.reset(seed=0)[0]]
    for a in random_actions(env.action_space, 20):
        obs, _, term, trunc, _ = env.step(a)
        seen.append(obs)
        if term or trunc:
            seen.append(env.reset()[0])
    space = env.observation_space
    assert all(space.contains(o) for o in seen)
    seen = np.array(seen)
    for name in ("x", "p" if env_id == MUSCLE else "p1"):  # noise of 10 m (rad) and 100 bar reaches both faces
        assert np.any(seen[:, col(env, name)] == space.low[col(env, name)])
        assert np.any(seen[:, col(env, name)] == space.high[col(env, name)])


# -- the action's path: faults, clipping, rate limit, latency ----------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_vents_and_terminates_the_muscle(bad):
    env = MuscleLiftEnv(targets=[0.05])
    env.reset(seed=0)
    for _ in range(3):
        env.step(f32(5.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, reward, term, trunc, info = env.step(f32(bad))
    assert term and not trunc and info["fault"] and not info["stop"]
    assert obs[col(env, "p_cmd")] == 0.0
    x_max = RAYON.plant(5.0).x_max  # the reward's scale; no effort: the command issued is 0
    assert reward == pytest.approx(-abs(0.05 - info["x_true"]) / x_max - 100.0, rel=1e-12)


@pytest.mark.parametrize("action", [(np.nan, 1.0), (2.0, np.inf)])
def test_non_finite_action_vents_both_muscles_of_the_joint(action):
    env = AntagonisticJointEnv(termination_penalty=7.0)
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, reward, term, _, info = env.step(f32(*action))
    assert term and info["fault"]
    assert obs[col(env, "p1_cmd")] == 0.0 and obs[col(env, "p2_cmd")] == 0.0
    assert reward == pytest.approx(-info["abs_error"] - 7.0, rel=1e-12)


OUT_OF_RANGE = [
    (MuscleLiftEnv, {}, (50.0,)), (MuscleLiftEnv, {}, (-3.0,)),
    (MuscleLiftEnv, {"action": "increment"}, (1.0,)), (MuscleLiftEnv, {"action": "increment"}, (-1.0,)),
    (AntagonisticJointEnv, {}, (9.0, -2.0)),
    (AntagonisticJointEnv, {"action": "cocontraction"}, (1.0, 7.0)),
    (AntagonisticJointEnv, {"action": "cocontraction"}, (-2.0, 6.0)),
]


@pytest.mark.parametrize("cls, kwargs, action", OUT_OF_RANGE)
def test_an_out_of_range_action_acts_as_the_clipped_one(cls, kwargs, action):
    # a rate limit of 10 bar per period never binds: only the clipping can make the two agree
    a, b = cls(max_rate_bar_per_s=1000.0, **kwargs), cls(max_rate_bar_per_s=1000.0, **kwargs)
    a.reset(seed=2)
    b.reset(seed=2)
    raw = f32(*action)
    clipped = np.clip(raw, a.action_space.low, a.action_space.high)
    assert not np.array_equal(raw, clipped)
    for _ in range(3):
        ra, rb = a.step(raw), b.step(clipped)
        assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]


@pytest.mark.parametrize("rate, period", [(None, 0.01), (50.0, 0.01), (20.0, 0.02)])
def test_rate_limit_from_rest(rate, period):
    env = MuscleLiftEnv(period=period) if rate is None else MuscleLiftEnv(max_rate_bar_per_s=rate, period=period)
    env.reset(seed=0)
    step = (20.0 if rate is None else rate) * BAR * period  # Pa per period (the default rate: 20 bar/s)
    for n in range(1, 5):
        obs = env.step(f32(5.0))[0]
        assert obs[col(env, "p_cmd")] == pytest.approx(min(n * step, 5.0 * BAR), rel=1e-6)


def test_rate_limit_of_each_joint_muscle():
    env = AntagonisticJointEnv()
    obs = env.reset(seed=0)[0]
    assert obs[col(env, "p1_cmd")] == pytest.approx(LAAS.p0) and obs[col(env, "p2_cmd")] == pytest.approx(LAAS.p0)
    obs = env.step(f32(LAAS.p_max_bar, 0.0))[0]
    assert obs[col(env, "p1_cmd")] == pytest.approx(LAAS.p0 + 0.2 * BAR, rel=1e-6)
    assert obs[col(env, "p2_cmd")] == pytest.approx(LAAS.p0 - 0.2 * BAR, rel=1e-6)


def test_increment_action_adds_to_the_last_command():
    env = MuscleLiftEnv(action="increment", max_increment_bar=0.1)
    env.reset(seed=0)
    issued = [env.step(f32(inc))[0][col(env, "p_cmd")] for inc in (0.1, 0.1, 0.05, -0.1, 0.5)]
    assert_allclose(issued, np.array([0.1, 0.2, 0.25, 0.15, 0.25]) * BAR, rtol=1e-6)


@pytest.mark.parametrize("k", [1, 3])
def test_latency_phenomenological_pressure_is_the_command_of_k_steps_before(k):
    env = MuscleLiftEnv(plant="phenomenological", latency_steps=k, max_rate_bar_per_s=1000.0)
    env.reset(seed=0)
    issued, measured = [], []
    for c in (0.5, 1.5, 1.0, 3.0, 2.0, 0.25, 4.0, 0.0):
        obs = env.step(f32(c))[0]
        issued.append(obs[col(env, "p_cmd")])
        measured.append(obs[col(env, "p")])
    assert_array_equal(measured, [0.0] * k + issued[:-k])  # the start command (vented) until then
    assert len(set(issued)) == len(issued)


@pytest.mark.parametrize("cls, action", [(MuscleLiftEnv, (5.0,)), (AntagonisticJointEnv, (5.0, 1.0))])
def test_latency_shifts_the_plants_response_by_k_periods(cls, action):
    def run(k):
        env = cls(latency_steps=k, targets=[0.05])
        env.reset(seed=0)
        return np.array([env.step(f32(*action))[0] for _ in range(25)])

    k = 3
    now, late = run(0), run(k)
    names = cls().unwrapped.task.obs_names
    plant = [c for c, name in enumerate(names) if name not in ("x_ref", "p_cmd", "p1_cmd", "p2_cmd")]
    issued = [c for c, name in enumerate(names) if name.endswith("_cmd")]
    assert_array_equal(late[k:, plant], now[:-k, plant])
    assert not np.array_equal(late[:, plant], now[:, plant])
    assert_array_equal(late[:, issued], now[:, issued])  # the commands issued are as sent: only applied late


def test_sensor_noise_has_the_set_deviation():
    env = MuscleLiftEnv(noise_position=1e-3, noise_pressure_pa=2000.0, targets=[0.05])
    env.reset(seed=0)
    steps = [env.step(f32(0.0)) for _ in range(400)]
    # vented at rest on the lower stop: the true position and the chamber pressure stay 0
    assert all(s[4]["x_true"] == 0.0 for s in steps)
    obs = np.array([s[0] for s in steps], dtype=np.float64)
    for name, sigma in (("x", 1e-3), ("p", 2000.0)):
        z = obs[:, col(env, name)] / sigma
        assert abs(z.mean()) < 0.2 and abs(z.std() - 1.0) < 0.12
    assert abs(np.corrcoef(obs[:, col(env, "x")], obs[:, col(env, "p")])[0, 1]) < 0.2


# -- reward, ends of episodes ------------------------------------------------------------
def test_reward_is_the_weighted_error_on_the_target_shown_plus_effort():
    env = MuscleLiftEnv(tracking_weight=2.0, effort_weight=0.5, targets=[0.03, 0.06], target_hold_s=0.3,
                        load_kg=2.0)
    obs = env.reset(seed=0)[0]
    x_max = RAYON.plant(2.0).x_max
    moved, shown_refs = False, set()
    for _ in range(70):
        shown = float(obs[col(env, "x_ref")])
        shown_refs.add(obs[col(env, "x_ref")])
        obs, reward, _, _, info = env.step(f32(5.0))
        err = abs(shown - info["x_true"])
        assert info["abs_error"] == pytest.approx(err, abs=1e-8)
        expected = -(2.0 * err / x_max + 0.5 * (obs[col(env, "p_cmd")] / (5.0 * BAR)) ** 2)
        assert reward == pytest.approx(expected, abs=1e-6)
        moved = moved or info["x_true"] > 0.01
    assert moved and shown_refs == {np.float32(0.03), np.float32(0.06)}


def test_fixed_targets_are_held_in_turn():
    env = MuscleLiftEnv(targets=[0.02, 0.04], episode_s=1.0, target_hold_s=0.2)
    refs = [env.reset(seed=0)[0][col(env, "x_ref")]]
    refs += [env.step(f32(0.0))[0][col(env, "x_ref")] for _ in range(99)]
    expected = np.repeat([0.02, 0.04, 0.02, 0.04, 0.02], 20)
    assert_array_equal(refs, expected.astype(np.float32))


@pytest.mark.parametrize("preset, action, end", [("laas-elbow", "p1", 1), ("laas-elbow", "p2", 0),
                                                 ("rayon-joint", "p1", 1), ("rayon-joint", "p2", 0)])
def test_the_joint_terminates_at_a_stop(preset, action, end):
    pre = load_joint_preset(preset)
    env = AntagonisticJointEnv(preset=preset, episode_s=10.0, termination_penalty=50.0)
    env.reset(seed=0)
    push = f32(pre.p_max_bar, 0.0) if action == "p1" else f32(0.0, pre.p_max_bar)
    for n in range(300):
        obs, reward, term, trunc, info = env.step(push)
        if term:
            break
        assert not info["stop"] and not trunc
    assert term and info["stop"] and not info["fault"] and not trunc
    assert info["x_true"] == pytest.approx(pre.joint.stops[end], abs=1e-9)
    effort = np.mean((obs[[col(env, "p1_cmd"), col(env, "p2_cmd")]] / (pre.p_max_bar * BAR)) ** 2)
    assert reward == pytest.approx(-(info["abs_error"] + 0.01 * effort) - 50.0, rel=1e-6)


@pytest.mark.parametrize("cls, period, episode_s", [(MuscleLiftEnv, 0.01, 0.05), (AntagonisticJointEnv, 0.02, 0.1)])
def test_truncation_at_episode_s(cls, period, episode_s):
    env = cls(period=period, episode_s=episode_s)
    env.reset(seed=0)
    hold = f32(0.0) if cls is MuscleLiftEnv else f32(LAAS.p0 / BAR, LAAS.p0 / BAR)  # at rest: no stop is reached
    flags = [env.step(hold)[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


# -- rendering ---------------------------------------------------------------------------
@pytest.mark.parametrize("cls, action", [(MuscleLiftEnv, (5.0,)), (AntagonisticJointEnv, (5.0, 0.0))])
def test_rgb_array_frames_follow_the_state(cls, action):
    env = cls(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    assert_array_equal(env.render(), first)
    for _ in range(30):
        env.step(f32(*action))
    later = env.render()
    assert later.shape == first.shape and np.count_nonzero(np.any(later != first, axis=2)) > 100
    assert cls().render() is None


def test_human_mode_without_a_display_warns_and_returns_none():
    with pytest.warns(DisplayWarning, match="human"):
        env = MuscleLiftEnv(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    assert env.observation_space.contains(env.step(f32(1.0))[0])
