"""A policy trained on MuscleLift-v0 (observation "position") runs as `--controller policy` and sees the same.

The environment driven by the policy's network (numpy, from the observation it returns) and `simulate` with
the PolicyController on the same plant give the same trajectory: the same observation, the same rate limit,
the same clip, the same plant pieces.
"""

import numpy as np
import pytest

import mckibben as mk
from mckibben.control.policy import PolicyController, load_policy
from mckibben.envs import MuscleLiftEnv
from mckibben.control.policy import save_policy

PERIOD = 0.01
TARGET = 0.05


def _env_run(env, policy, steps):
    obs, _ = env.reset(seed=0)
    xs, cmds = [], []
    for _ in range(steps):
        a = policy.forward(obs.astype(np.float64))
        if policy.action == "increment":
            a = obs[3] / 1e5 + np.clip(a, -policy.max_increment_bar, policy.max_increment_bar)
        obs, _, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        assert not (term or trunc)
        xs.append(info["x_true"])
        cmds.append(float(obs[3]))
    return np.array(xs), np.array(cmds)


@pytest.mark.parametrize("plant", ["phenomenological", "twin"])
@pytest.mark.parametrize("action", ["pressure", "increment"])
def test_the_environment_and_the_policy_controller_agree(plant, action, tmp_path):
    # pressure: a = 1.5 + 40 (x_ref - x) - 2 v bar; increment: a = 0.4 (x_ref - x) bar per period, through tanh
    w0 = np.array([[-40.0, -2.0, 40.0, 0.0]]) if action == "pressure" else np.array([[-0.4, 0.0, 0.4, 0.0]])
    b0 = np.array([1.5 if action == "pressure" else 0.0])
    path = save_policy(tmp_path / "p.npz", [w0 * 0.1, np.array([[10.0]])], [b0 * 0.1, np.zeros(1)],
                       activation="tanh", obs_mean=np.zeros(4), obs_scale=np.ones(4), action=action,
                       p_max_bar=5.0, period=PERIOD, max_increment_bar=0.05, max_rate_bar_per_s=20.0)
    policy = load_policy(path)
    kw = dict(plant=plant, observation="position", action="pressure", targets=[TARGET], episode_s=3.0,
              max_rate_bar_per_s=20.0, period=PERIOD)
    env = MuscleLiftEnv(**kw)
    steps = 250
    x_env, p_env = _env_run(env, policy, steps)
    run = mk.simulate(env.task.nominal, PolicyController(str(path)), mk.Step(TARGET), t_end=steps * PERIOD,
                      dt=PERIOD)
    x_sim = np.asarray(run.x)[1:steps + 1]
    p_sim = np.asarray(run.u)[1:steps + 1] * 5.0e5
    assert np.ptp(p_env) > 0.1e5  # the policy does move the pressure
    np.testing.assert_allclose(p_sim, p_env, atol=50.0)  # Pa (the environment's observation is float32)
    np.testing.assert_allclose(x_sim, x_env, atol=2e-5)
