"""
Learning environments: a hand-written PI policy on 256 muscles at once
======================================================================

``MuscleLift-v0`` (the rayon prototype's rig twin lifting a load to targets
held 2 s each) as a native vector environment: 256 episodes stepped in one
compiled call, each with its own load drawn in 2-8 kg (domain
randomisation), seeded so that row ``i`` is the single environment reset
with ``seed = SEED + i``. The policy is a proportional-integral law written
in numpy on the observations (contraction ``x`` in m, target ``x_ref`` in
m), acting on the pressure command in bar:
``P = clip(k_P e + k_I int e dt, 0, P_max)``, ``e = x_ref - x``; the
environment then rate-limits and clamps the command as the rig loop does.

Left: the encoder's contraction (mm) against time (s) for the first three
rows (each its own load and targets) with their targets; right: one frame
of a single environment (``render_mode="rgb_array"``) reset with row 0's
seed and run under the same policy for 3 s: the same episode as row 0, to
the bit. Prints the mean absolute error over the last 0.5 s of every hold,
over all rows, and the return of the three rows.

Run: ``python examples/envs_quickstart.py [OUT_DIR]`` (needs the ``envs``
extra, ``pip install 'mckibben[envs]'``; the figure goes to a temporary
folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

ENV_ID = "mckibben.envs:mckibben/MuscleLift-v0"  # the module prefix imports mckibben.envs, which registers it
N, SEED, T_S = 256, 7, 8.0  # rows, seed, simulated time (s)
K_P, K_I = 10.0, 80.0  # bar/m, bar/(m s): the best of a 3 x 3 grid (10-60, 40-150) on this task
X, X_REF = 0, 3  # observation columns of MuscleLift-v0 (observation="full": x, v, p, x_ref, p_cmd)


class PIPolicy:
    """``P = clip(k_P e + k_I int e dt, 0, P_max)`` per row, bar; the integral is frozen while clipped."""

    def __init__(self, n, period, p_max_bar):
        self.z = np.zeros(n)  # int e dt, m s
        self.period, self.p_max = period, p_max_bar

    def __call__(self, obs):
        e = obs[:, X_REF].astype(np.float64) - obs[:, X]
        p = K_P * e + K_I * (self.z + e * self.period)
        free = (p > 0.0) & (p < self.p_max) | (p <= 0.0) & (e > 0.0) | (p >= self.p_max) & (e < 0.0)
        self.z[free] += e[free] * self.period  # anti-windup: no integration into the clamp
        return np.clip(p, 0.0, self.p_max)[:, None].astype(np.float32)


envs = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", load_kg=(2.0, 8.0))
period, p_max = envs.unwrapped.task.period, float(envs.single_action_space.high[0])
obs, _ = envs.reset(seed=SEED)
policy = PIPolicy(N, period, p_max)
steps = int(round(T_S / period))
xs, refs, ret = np.empty((steps + 1, N)), np.empty((steps + 1, N)), np.zeros(N)
xs[0], refs[0] = obs[:, X], obs[:, X_REF]
for k in range(steps):
    obs, reward, terminated, truncated, info = envs.step(policy(obs))
    xs[k + 1], refs[k + 1] = obs[:, X], obs[:, X_REF]
    ret += reward
    if np.any(terminated | truncated):  # none within T_S < episode_s unless a load hits its stop
        policy.z[terminated | truncated] = 0.0

# tracking: the mean |x_ref - x| over the last 0.5 s of every 2 s hold, all rows
hold = envs.unwrapped.task.hold_steps
ends = np.arange(hold, steps + 1, hold)
tail = np.concatenate([np.arange(e - int(0.5 / period), e) for e in ends])
err = np.abs(refs[tail] - xs[tail])
print(f"{N} rows x {steps} steps of {period * 1e3:g} ms, loads drawn in 2-8 kg")
print(f"mean |x_ref - x| over the last 0.5 s of each hold: {err.mean() * 1e3:.2f} mm "
      f"(worst row {err.mean(axis=0).max() * 1e3:.2f} mm)")
print("return of rows 0-2:", ", ".join(f"{r:.2f}" for r in ret[:3]))

# one frame of a single environment under the same policy (row 0's seed: the same episode as row 0)
env = gym.make(ENV_ID, render_mode="rgb_array", load_kg=(2.0, 8.0))
o, _ = env.reset(seed=SEED)
single = PIPolicy(1, period, p_max)
for _ in range(int(round(3.0 / period))):
    o, *_ = env.step(single(o[None, :])[0])
frame = env.render()
k3 = int(round(3.0 / period))
print(f"single env, seed {SEED}, after 3 s: x = {o[X] * 1e3:.3f} mm; vector row 0: {xs[k3, 0] * 1e3:.3f} mm; "
      f"identical: {bool(o[X] == xs[k3, 0])}")

t = np.arange(steps + 1) * period
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1.6, 1]})
for i, colour in zip(range(3), ("tab:blue", "tab:orange", "tab:green")):
    ax1.plot(t, xs[:, i] * 1e3, color=colour, label=f"row {i}: x")
    ax1.plot(t, refs[:, i] * 1e3, color=colour, ls="--", lw=0.8, label=f"row {i}: x_ref")
ax1.set_xlabel("time (s)")
ax1.set_ylabel("contraction (mm)")
ax1.set_title(f"MuscleLift-v0, {N} rows in one vector env, PI policy")
ax1.legend(fontsize=7, ncol=3)
ax2.imshow(frame)
ax2.set_axis_off()
ax2.set_title("render_mode='rgb_array', t = 3 s")
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig.savefig(out / "envs_quickstart.png")
print("plot:", out / "envs_quickstart.png")
