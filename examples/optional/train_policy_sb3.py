"""
A learned policy on MuscleLift-v0 (stable-baselines3) against the integral law
==============================================================================

Trains a small MLP policy with PPO from stable-baselines3 on the rig twin of
the rayon muscle (``mckibben/MuscleLift-v0``, ``plant="twin"``, Tondu 2014,
Section 3.2), exports its deterministic actor to the policy file format of
``mckibben.control.policy`` (``.npz``: ``w0, b0, w1, b1, ...``, the observation
normalisation, the action mode), and compares it with the preset's integral
controller (``P = k_I * integral (x_d - x) dt`` in bar, gain tuned once at 1 kg)
on the paper's step, 2 -> 9 cm of contraction, at loads of 1, 5 and 10 kg.

The policy sees what a controller on the rig sees (``observation="position"``):
``[x (m), v (m/s), x_ref (m), p_cmd (Pa)]``, and acts by pressure increments
(bar per period of 0.01 s) bounded by ``max_increment_bar = 20 bar/s * 0.01 s``:
an increment never exceeds the rig loop's rate limit, so the limiter never
changes a command and the exported file runs the same with or without it. The
load is randomised at every episode (0.5 to 12 kg) and the targets are drawn
in the paper's range (1.5 to 10 cm). PPO explores with generalised
state-dependent noise (gSDE: white Gaussian increments make the command a
random walk), and training adds ``-ACTION_WEIGHT * a**2`` to the environment's
reward (``a`` the increment in [-1, 1]; see ``ACTION_WEIGHT`` for what it trades).

The evaluation runs (1) the integral law through ``mckibben.simulate`` (the
report's ``twin_step``), (2) the same integral law and the exported policy
(a numpy forward pass of the file's weights, so the export itself is tested)
through the environment with fixed targets, and (3) if
``mckibben.control.policy`` is installed, the file through ``mk.simulate``
with ``PolicyController``. Metrics are the project's
(``mckibben.analysis.step_metrics``: overshoot, t95, steady error) plus the
integral of the absolute error after the step (IAE, mm s). It writes
``results.md`` (the table), ``steps.png`` (the step overlays),
``summary.json`` and ``policy.npz`` into ``--out``.

Needs the extras ``torch`` and ``stable-baselines3`` (``pip install torch
"stable-baselines3>=2.3,<3"``, a CPU build of torch is enough) and ``pip
install -e ".[envs]"``; the documentation shows this script without running
it, and CI does not run it. ``--evaluate FILE`` skips the training and needs
neither torch nor stable-baselines3.

Run: ``python examples/optional/train_policy_sb3.py --timesteps 2000000 --out out/sb3`` (about 4 minutes
on one core of a shared 2-core machine; add ``--policy-out FILE`` to keep the file elsewhere).

What it reached (seed 0, 2,002,944 steps in 214 s, 9,400 steps/s; the file is
``examples/optional/muscle_lift_policy.npz``, the table
``muscle_lift_policy_results.md``): the policy reaches 95 % in about 1.05 s at
1 and 5 kg, where the integral law takes 1.08 and 2.09 s, but overshoots by 5 to
7 % (the integral law: 0 %), and at 10 kg it stops 4 mm short of 9 cm, held by
the sleeve's friction (not settled; the integral law: 3.14 s, 0.06 mm). It holds
2 cm within 0.9 to 1.6 mm, without chattering. Not a better controller than the
paper's single integral action on the paper's criteria; a faster one at light
and medium loads.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np

import mckibben as mk
from mckibben.analysis import step_metrics
from mckibben.envs.tasks import MAX_RATE_BAR_PER_S
from mckibben.experiments.twin import twin_step
from mckibben.sim.engine import SimulationWarning

ENV_ID = "mckibben.envs:mckibben/MuscleLift-v0"
PRESET = "rayon"
PERIOD = 0.01  # s, the environment's (and the rig's) control period
MAX_INCREMENT_BAR = MAX_RATE_BAR_PER_S * PERIOD  # bar per period: never beyond the rate limit
OBS_NAMES = ("x", "v", "x_ref", "p_cmd")
TRAIN_ENV = dict(
    plant="twin", preset=PRESET, observation="position", action="increment", max_increment_bar=MAX_INCREMENT_BAR,
    period=PERIOD, max_rate_bar_per_s=MAX_RATE_BAR_PER_S, load_kg=(0.5, 12.0), target_range=(0.015, 0.10),
    target_hold_s=3.0, episode_s=12.0,
)
"""Training environment: the rayon twin, random loads (kg) and targets (m), 3 s per target, 12 s episodes."""
HIDDEN = (32, 32)
"""Hidden layers of the actor (tanh); the critic has its own (64, 64)."""
GAMMA = 0.995
"""Discount per period: a horizon of about 2 s, the response times of Section 3.2."""
ACTION_WEIGHT = 1.0
"""Shaping added in training only: ``-ACTION_WEIGHT * a**2`` per step, ``a`` the increment in [-1, 1] of
``MAX_INCREMENT_BAR``. Without it (or at 0.1 to 0.5) the policy is faster and more precise after the
step but holds the low levels in a limit cycle of 0.5 to 1.5 cm; at 1 it holds still, stuck by the
sleeve's friction a few mm short at high loads."""
SMOOTH_WEIGHT = 0.0
"""Shaping on ``(a - a_prev)**2`` (0: off; 1 did not remove that limit cycle, a smooth ~3.5 Hz one)."""
EVAL_LOADS = (1.0, 5.0, 10.0)  # kg
T_HOLD, T_AFTER = 8.0, 12.0  # s: twin_step's hold of the lower level, and the time after the step
RIPPLE_S = 4.0  # s: the end of the run over which the command's ripple is measured


# -- training (torch and stable-baselines3 imported here only) --------------------------------------------------
def native_vec_env(n_envs: int, action_weight: float = 0.0, smooth_weight: float = 0.0, **kwargs):
    """stable-baselines3's ``VecEnv`` over the environment's native vector form (one compiled call per step).

    The policy acts in ``a`` in [-1, 1]; the wrapper scales it to bar and
    subtracts ``action_weight * a**2 + smooth_weight * (a - a_prev)**2`` from the
    environment's reward (shaping against a chattering command; ``a_prev = 0``
    at an episode's start). Episodes reset in the step that ends them (sb3's
    convention), the last observation kept in ``info["terminal_observation"]``.
    """
    from stable_baselines3.common.vec_env import VecEnv

    class NativeVecEnv(VecEnv):
        def __init__(self):
            self.env = gym.make_vec(ENV_ID, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
            self.render_mode = None
            self.scale = float(self.env.single_action_space.high[0])
            action = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
            super().__init__(n_envs, self.env.single_observation_space, action)
            self._previous = np.zeros(n_envs)

        def reset(self):
            seeds = None if all(s is None for s in self._seeds) else self._seeds
            obs, _ = self.env.reset(seed=seeds)
            self._reset_seeds()
            self._previous[:] = 0.0
            return obs

        def step_async(self, actions):
            self._actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)

        def step_wait(self):
            obs, reward, term, trunc, _ = self.env.step(self._actions * self.scale)
            a = self._actions[:, 0]
            reward = reward - action_weight * a**2 - smooth_weight * (a - self._previous) ** 2
            done = term | trunc
            self._previous = np.where(done, 0.0, a)
            infos = [{} for _ in range(n_envs)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i] = {"terminal_observation": obs[i].copy(),
                                "TimeLimit.truncated": bool(trunc[i] and not term[i])}
                fresh, _ = self.env.reset(options={"reset_mask": done})
                obs = np.where(done[:, None], fresh, obs)
            return obs, reward.astype(np.float32), done, infos

        def close(self):
            self.env.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [getattr(self, method_name)(*args, **kwargs)] * len(list(self._get_indices(indices)))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(list(self._get_indices(indices)))

    return NativeVecEnv()


def train(timesteps: int, seed: int, n_envs: int, action_weight: float = ACTION_WEIGHT,
          smooth_weight: float = SMOOTH_WEIGHT):
    """PPO with generalised state-dependent exploration (gSDE) on the training environment.

    Observations are normalised by running statistics (VecNormalize, folded
    into the file on export), the learning rate decays linearly to 0.
    Returns ``(model, vecnormalize, info)`` with the wall time (s) and the rate (steps/s).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)  # a 2x32 MLP: one thread is faster than several, and leaves the other cores alone
    venv = VecNormalize(VecMonitor(native_vec_env(n_envs, action_weight, smooth_weight, **TRAIN_ENV)), norm_obs=True,
                        norm_reward=True, clip_obs=1e3, gamma=GAMMA)
    model = PPO(
        "MlpPolicy", venv, n_steps=256, batch_size=512, n_epochs=10, learning_rate=lambda left: 3e-4 * left,
        gamma=GAMMA, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, use_sde=True, sde_sample_freq=8, seed=seed,
        device="cpu", verbose=0,
        policy_kwargs=dict(net_arch=dict(pi=list(HIDDEN), vf=[64, 64]), activation_fn=torch.nn.Tanh,
                           log_std_init=-2.0),
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=_progress(max(timesteps // 10, 1)))
    wall = time.perf_counter() - t0
    venv.training = False
    info = dict(timesteps=int(model.num_timesteps), wall_s=wall, steps_per_s=model.num_timesteps / wall,
                seed=seed, n_envs=n_envs, action_weight=action_weight,
                smooth_weight=smooth_weight, final_ep_reward=_mean_episode_reward(model))
    return model, venv, info


def _progress(every: int):
    """A callback printing the mean episode reward every ``every`` steps."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.t0, self.next = time.perf_counter(), every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += every
                print(f"  {self.num_timesteps:>9d} steps  {time.perf_counter() - self.t0:6.1f} s  "
                      f"mean episode reward {_mean_episode_reward(self.model):8.2f}", flush=True)
            return True

    return Progress()


def _mean_episode_reward(model) -> float:
    """Mean undiscounted reward of the last (up to 100) finished episodes, NaN before the first."""
    rewards = [e["r"] for e in model.ep_info_buffer]
    return float(np.mean(rewards)) if rewards else float("nan")


# -- the policy file -------------------------------------------------------------------------------------------
def export_policy(model, venv) -> dict:
    """The deterministic actor (the policy's mean) as the arrays of a policy file.

    The last layer is scaled from the policy's [-1, 1] to bar; VecNormalize's
    running mean and ``sqrt(var + eps)`` become ``obs_mean`` and ``obs_scale``.
    """
    import torch

    linears = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linears.append(model.policy.action_net)
    weights = [m.weight.detach().double().numpy().copy() for m in linears]
    biases = [m.bias.detach().double().numpy().copy() for m in linears]
    weights[-1] *= MAX_INCREMENT_BAR
    biases[-1] *= MAX_INCREMENT_BAR
    arrays = {}
    for i, (w, b) in enumerate(zip(weights, biases)):
        arrays[f"w{i}"], arrays[f"b{i}"] = w, b
    rig = mk.load_preset(PRESET)
    arrays.update(
        activation=np.array("tanh"), obs_names=np.array(OBS_NAMES),
        obs_mean=np.asarray(venv.obs_rms.mean, dtype=np.float64),
        obs_scale=np.sqrt(np.asarray(venv.obs_rms.var, dtype=np.float64) + venv.epsilon),
        action=np.array("increment"), p_max_bar=np.array(rig.pneumatics.converter.p_max_bar),
        max_increment_bar=np.array(MAX_INCREMENT_BAR), period=np.array(PERIOD),
        max_rate_bar_per_s=np.array(MAX_RATE_BAR_PER_S),
    )
    return arrays


def export_error(model, venv, arrays, n: int = 4096, seed: int = 1) -> float:
    """Largest |numpy forward pass of the file - sb3's deterministic action| (bar) over random observations."""
    import torch

    rng = np.random.default_rng(seed)
    space = venv.observation_space
    obs = rng.uniform(space.low, space.high, size=(n, 4)).astype(np.float32)
    with torch.no_grad():
        mean = model.policy.get_distribution(torch.as_tensor(venv.normalize_obs(obs))).distribution.mean
    return float(np.max(np.abs(forward(arrays, obs) - MAX_INCREMENT_BAR * mean.numpy()[:, 0])))


def read_policy(path) -> dict:
    """The arrays of a policy file (``allow_pickle=False``)."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def forward(arrays: dict, obs) -> np.ndarray:
    """The file's network on observations ``(..., 4)`` (m, m/s, m, Pa): the action, bar (before any clip)."""
    h = (np.asarray(obs, dtype=np.float64) - arrays["obs_mean"]) / arrays["obs_scale"]
    n = sum(1 for k in arrays if k[0] == "w" and k[1:].isdigit())
    for i in range(n):
        h = h @ arrays[f"w{i}"].T + arrays[f"b{i}"]
        if i < n - 1:
            h = np.tanh(h)
    return h[..., 0]


# -- evaluation ------------------------------------------------------------------------------------------------
def step_levels() -> tuple[float, float]:
    """The paper's step on the rayon twin, m (the preset's tuning step, 2 -> 9 cm)."""
    return tuple(mk.load_preset(PRESET).tuning_step or (0.02, 0.09))


def env_run(act, load_kg: float, action: str) -> SimpleNamespace:
    """One episode of the environment with the step's targets; ``act(obs) -> action`` (bar).

    Returns a result ``step_metrics`` reads: ``t`` (s), ``x`` (true contraction,
    m), ``x_ref`` (m, the target the controller saw at each sample), ``p_cmd`` (bar).
    """
    lo, hi = step_levels()
    env = gym.make(ENV_ID, **{**TRAIN_ENV, "action": action, "load_kg": load_kg, "targets": (lo, hi, hi),
                              "target_hold_s": T_HOLD, "episode_s": T_HOLD + T_AFTER})
    obs, _ = env.reset(seed=0)
    x, ref, p = [env.unwrapped.task.rest_position], [float(obs[2])], [0.0]
    stop = False
    while True:
        obs, _, term, trunc, info = env.step(np.array([act(obs)]))
        x.append(info["x_true"])
        ref.append(float(obs[2]))
        p.append(float(obs[3]) / 1e5)
        stop |= bool(info["stop"])
        if term or trunc:
            break
    env.close()
    x = np.array(x)
    p_max = env.unwrapped.task.p_max / 1e5
    return SimpleNamespace(t=PERIOD * np.arange(x.size), x=x, x_ref=np.array(ref), p_cmd=np.array(p),
                           diverged=not np.all(np.isfinite(x)), saturated=bool(np.max(p) >= p_max - 1e-9),
                           limit_contact=stop, stick_slip_transitions=0, terminated=bool(term))


def policy_in_env(arrays: dict, load_kg: float) -> SimpleNamespace:
    """The exported policy (numpy forward pass of the file) in the environment, increment actions."""
    return env_run(lambda obs: float(np.clip(forward(arrays, obs), -MAX_INCREMENT_BAR, MAX_INCREMENT_BAR)),
                   load_kg, "increment")


def integral_in_env(load_kg: float) -> SimpleNamespace:
    """The preset's integral law (its compiled law, step by step) in the environment, pressure actions."""
    rig = mk.load_preset(PRESET)
    ctl = mk.PressureController.from_preset(rig).normalised(rig.plant(load_kg))
    law, cp, cs = ctl.law, ctl.pack(), ctl.initial_state(0.0)
    p_max_bar = rig.pneumatics.converter.p_max_bar
    return env_run(lambda obs: p_max_bar * law(cp, cs, float(obs[2]), float(obs[0]), PERIOD), load_kg, "pressure")


def integral_in_sim(load_kg: float):
    """The report's twin step (``experiments.twin.twin_step``): the integral law through ``mk.simulate``."""
    return twin_step(mk.load_preset(PRESET), load_kg=load_kg, step=step_levels(), t_hold=T_HOLD, t_after=T_AFTER).result


def policy_in_sim(path, load_kg: float):
    """The policy file through ``mk.simulate`` with ``PolicyController``; None (and why, printed) where that
    module is missing or refuses the file."""
    try:
        from mckibben.control.policy import PolicyController
    except ImportError:
        print("mckibben.control.policy is not installed: no run through mk.simulate")
        return None
    try:
        ctl = PolicyController(policy=str(path))
    except mk.MckibbenError as exc:
        print(f"PolicyController refuses the file: {exc}")
        return None
    lo, hi = step_levels()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        return mk.simulate(mk.load_preset(PRESET).plant(load_kg), ctl, mk.StepSequence((0.0, T_HOLD), (lo, hi)),
                           t_end=T_HOLD + T_AFTER, dt=1e-3)


def command_bar(res) -> np.ndarray:
    """The pressure command of a run, bar (a simulation's ``u`` times the converter's full scale)."""
    if getattr(res, "p_cmd", None) is not None:
        return np.asarray(res.p_cmd)
    return np.asarray(res.u) * mk.load_preset(PRESET).pneumatics.converter.p_max_bar


def metrics(res) -> dict:
    """Overshoot (%), t95 (s), steady error (mm) and IAE after the step (mm s) of the step at ``T_HOLD``; the
    ripple of the command over the last :data:`RIPPLE_S` s (its peak-to-peak, bar); the hold of the lower
    level over the :data:`RIPPLE_S` / 2 s before the step: the peak-to-peak of ``x`` and its mean error (mm)."""
    lo, hi = step_levels()
    m = step_metrics(res, x_target=hi, x_start=lo, t_step=T_HOLD)
    t, x, r = np.asarray(res.t), np.asarray(res.x), np.asarray(res.x_ref)
    after = t >= T_HOLD
    e = np.abs(r[after] - x[after])
    iae = float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t[after])))
    ripple = float(np.ptp(command_bar(res)[t >= t[-1] - RIPPLE_S]))
    hold = (t >= T_HOLD - RIPPLE_S / 2) & (t < T_HOLD)
    return dict(overshoot_pct=m.overshoot_pct, t95_s=m.t95_s, steady_error_mm=1e3 * m.steady_state_error_m,
                iae_mm_s=1e3 * iae, ripple_bar=ripple, hold_ptp_mm=1e3 * float(np.ptp(x[hold])),
                hold_error_mm=1e3 * float(lo - np.mean(x[hold])), settled=m.settled,
                limit_contact=bool(m.limit_contact))


def evaluate(arrays: dict, path) -> list[dict]:
    """Every (load, controller, harness) run: its metrics and its curves."""
    rows = []
    for load in EVAL_LOADS:
        runs = [("integral", "mk.simulate (twin_step)", integral_in_sim(load)),
                ("integral", "environment", integral_in_env(load)),
                ("policy", "environment (numpy forward)", policy_in_env(arrays, load))]
        sim = policy_in_sim(path, load)
        if sim is not None:
            runs.append(("policy", "mk.simulate (PolicyController)", sim))
        for name, harness, res in runs:
            rows.append(dict(load_kg=load, controller=name, harness=harness, **metrics(res), run=res))
    return rows


# -- output ----------------------------------------------------------------------------------------------------
def _cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def write_table(rows: list[dict], info: dict, out: Path) -> Path:
    """``results.md``: the training's numbers and one row per (load, controller, harness)."""
    lo, hi = step_levels()
    lines = [f"# PPO policy vs the integral law: rayon twin, step {100 * lo:g} -> {100 * hi:g} cm at {T_HOLD:g} s", ""]
    if info.get("wall_s") is not None:
        lines += [f"Training: {info['timesteps']} timesteps in {info['wall_s']:.0f} s wall "
                  f"({info['steps_per_s']:.0f} steps/s), {info['n_envs']} envs, seed {info['seed']}, "
                  f"mean episode reward at the end {info['final_ep_reward']:.2f}; export error "
                  f"{info['export_error_bar']:.1e} bar.", ""]
    lines += ["| load (kg) | controller | run through | overshoot (%) | t95 (s) | steady error (mm) | IAE (mm s) "
              f"| command ripple, last {RIPPLE_S:g} s (bar) | settled | hold of {100 * lo:g} cm before the step: "
              "x peak-to-peak (mm) | hold error (mm) |",
              "|---:|---|---|---:|---:|---:|---:|---:|---|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['load_kg']:g} | {r['controller']} | {r['harness']} | {r['overshoot_pct']:.2f} | "
                     f"{_cell(r['t95_s'], '.2f')} | {r['steady_error_mm']:+.2f} | {r['iae_mm_s']:.1f} | "
                     f"{r['ripple_bar']:.3f} | "
                     f"{'yes' if r['settled'] else 'no'} | {r['hold_ptp_mm']:.1f} | {r['hold_error_mm']:+.2f} |")
    path = out / "results.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def plot_steps(rows: list[dict], out: Path) -> Path:
    """``steps.png``: contraction (cm) and pressure command (bar) of each controller, one column per load."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(EVAL_LOADS), sharex=True, sharey="row", figsize=(12, 6), squeeze=False)
    styles = {"mk.simulate (twin_step)": ("C0", "-"), "environment": ("C0", ":"),
              "environment (numpy forward)": ("C3", "-"), "mk.simulate (PolicyController)": ("C1", "--")}
    for j, load in enumerate(EVAL_LOADS):
        ax_x, ax_p = axes[0, j], axes[1, j]
        for r in (r for r in rows if r["load_kg"] == load):
            res, (color, ls) = r["run"], styles[r["harness"]]
            label = f"{r['controller']}, {r['harness']}"
            ax_x.plot(res.t, 100 * np.asarray(res.x), color=color, ls=ls, lw=1.2, label=label)
            ax_p.plot(res.t, command_bar(res), color=color, ls=ls, lw=1.2)
        ax_x.plot(res.t, 100 * np.asarray(res.x_ref), color="k", lw=0.6)
        ax_x.set_title(f"{load:g} kg")
        ax_p.set_xlabel("t (s)")
    axes[0, 0].set_ylabel("contraction x (cm)")
    axes[1, 0].set_ylabel("pressure command (bar)")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = out / "steps.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_summary(rows: list[dict], info: dict, out: Path) -> Path:
    """``summary.json``: the training's numbers and every row's metrics (no curves)."""
    data = dict(training=info, train_env={k: v for k, v in TRAIN_ENV.items()}, hidden=list(HIDDEN),
                rows=[{k: v for k, v in r.items() if k != "run"} for r in rows])
    path = out / "summary.json"
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=2_000_000, help="training budget, environment steps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=16, help="parallel episodes (rows of the native vector env)")
    ap.add_argument("--action-weight", type=float, default=ACTION_WEIGHT, help="training's penalty on a**2")
    ap.add_argument("--smooth-weight", type=float, default=SMOOTH_WEIGHT, help="training's penalty on (a - a_prev)**2")
    ap.add_argument("--out", type=Path, default=Path("out/sb3"), help="folder of results.md, steps.png, ...")
    ap.add_argument("--policy-out", type=Path, default=None, help="also copy the policy file here")
    ap.add_argument("--evaluate", type=Path, default=None, help="skip training: evaluate this policy file")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "policy.npz"
    if args.evaluate is None:
        model, venv, info = train(args.timesteps, args.seed, args.n_envs, args.action_weight,
                                  args.smooth_weight)
        arrays = export_policy(model, venv)
        np.savez(path, **arrays)
        info["export_error_bar"] = export_error(model, venv, read_policy(path))
        print(f"trained {info['timesteps']} steps in {info['wall_s']:.1f} s ({info['steps_per_s']:.0f} steps/s); "
              f"export error {info['export_error_bar']:.1e} bar")
    else:
        shutil.copyfile(args.evaluate, path)
        info = dict(evaluated=str(args.evaluate))
    if args.policy_out is not None:
        args.policy_out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, args.policy_out)
    rows = evaluate(read_policy(path), path)
    for p in (write_table(rows, info, args.out), plot_steps(rows, args.out), write_summary(rows, info, args.out)):
        print("wrote", p)
    print((args.out / "results.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
