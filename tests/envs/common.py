"""What the environment tests share: the ids, a randomised configuration, random actions, rollouts."""

import numpy as np

MUSCLE = "mckibben.envs:mckibben/MuscleLift-v0"
JOINT = "mckibben.envs:mckibben/AntagonisticJoint-v0"

SHORT = dict(episode_s=0.2, target_hold_s=0.1)
"""Episodes of 20 periods of 10 ms, two targets each: autoresets come quickly."""

RANDOMISED = {
    MUSCLE: dict(load_kg=(2.0, 8.0), friction_scale=(0.5, 1.5), geometry_spread=0.1, noise_position=1e-4,
                 noise_pressure_pa=500.0, latency_steps=(0, 3), **SHORT),
    JOINT: dict(load_kg=(0.0, 1.0), friction_scale=(0.5, 1.5), geometry_spread=0.1, noise_position=1e-3,
                noise_pressure_pa=500.0, latency_steps=(0, 3), **SHORT),
}
"""Every randomisation on (load, friction, geometry, sensor noise, latency), per environment id."""


def random_actions(space, n_steps: int, n_rows: int | None = None, seed: int = 0) -> np.ndarray:
    """``n_steps`` actions drawn uniformly in a single action space's box (float32; ``n_rows`` per step if given)."""
    rng = np.random.default_rng(seed)
    shape = (n_steps,) + (() if n_rows is None else (n_rows,)) + space.shape
    return rng.uniform(space.low, space.high, size=shape).astype(np.float32)


def rollout(env, actions, seed=None):
    """Reset ``env`` (with ``seed``) and step it through ``actions``; returns (obs, rewards, terminated, truncated).

    ``obs`` includes the reset's observation first. An episode that ends is
    reset (without a seed: the environment's generator goes on) before the next action.
    """
    obs, _ = env.reset(seed=seed)
    out = ([obs], [], [], [])
    for a in actions:
        o, r, term, trunc, _ = env.step(a)
        for lst, v in zip(out, (o, r, term, trunc)):
            lst.append(v)
        if term or trunc:
            out[0].append(env.reset()[0])
    return tuple(np.array(v) for v in out)
