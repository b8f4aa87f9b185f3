"""Environment steps per second of the learning environments (issue 16, section 4).

Contenders, for each setting (the twin muscle, ``MuscleLift-v0``'s default; the
phenomenological muscle with Eq. (6)'s textile friction; the antagonistic joint,
``AntagonisticJoint-v0``'s default), all at their default arguments:

* the single environment (``MuscleLiftEnv`` / ``AntagonisticJointEnv``) stepped in a loop;
* our vector environment, made by ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``,
  at N = 1, 64, 1024, 4096 (``--quick``: 1, 4);
* gymnasium's ``SyncVectorEnv`` over N single environments, at the same N.

Method: at a given N both vector contenders get the same seeded action
sequence (uniform in the action box, one generator), the same number of
steps per call and the same repeats (7, ``--quick`` 3), timed in turns
(ours, Sync, ours, Sync, ...); tables show the median and the minimum.
The kernels are compiled (or loaded from numba's cache) once per setting
before any contender is built, and that time is printed apart; building
the environments with their first ``reset`` and the first call are timed
apart too. A call
steps on from where the last one left off (autoreset as the
environments do it). Steps per second = N x steps per call / time per call.

Error against an independent reference: gymnasium's own ``SyncVectorEnv``
over the single environments, seeded alike (``reset(seed=SEED)``: row i
gets ``SEED + i`` in both), is the reference. Over the first call's steps
(the same actions) the largest absolute difference of the observations
(and of the rewards) between each contender and it is reported; the
single environment is compared with row 0 of the N = 1 reference. The
vector environment is built to equal it to the bit: 0 is the expected value.

Goal (issue 16): at least 10^6 environment steps per second for the vector
muscle environment on the project's two-core machine; PASS/FAIL per muscle
plant, at the best N measured. numba's threads and the load average are
printed: timings on a loaded machine are upper bounds of the cost.

Run: python benchmarks/bench_envs.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SEED = 2024
"""Seed of the environments (row i: SEED + i) and of the action generator."""
GOAL = 1e6
"""Issue 16's goal for the vector muscle environment, environment steps per second."""
FULL = {"sizes": (1, 64, 1024, 4096), "steps": {1: 2000, 64: 200, 1024: 20, 4096: 10}}
QUICK = {"sizes": (1, 4), "steps": {1: 50, 4: 20}}
SETTINGS = (
    ("muscle, plant twin (default)", "mckibben/MuscleLift-v0", "MuscleLiftEnv", {}),
    ("muscle, plant phenomenological (friction textile)", "mckibben/MuscleLift-v0", "MuscleLiftEnv",
     {"plant": "phenomenological", "friction": "textile"}),
    ("antagonistic joint (default: laas-elbow)", "mckibben/AntagonisticJoint-v0", "AntagonisticJointEnv", {}),
)


def md_table(title: str, header: list[str], rows: list[list[str]]) -> None:
    """Print a Markdown table under a bold title line."""
    print(f"\n**{title}**\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" if j == 0 else "---:" for j in range(len(header))) + "|")
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


class Contender:
    """One environment (single or vector) with its action sequence, timed call by call.

    ``call()`` takes ``steps`` steps under the stored actions; the first call
    records the observations and rewards (for the comparison with the reference).
    The single environment is reset, without a seed, in place of the step after
    its episode ended: Gymnasium's ``NEXT_STEP`` autoreset, which the vector
    environments apply to each row.
    """

    def __init__(self, name: str, make, actions: np.ndarray, single: bool) -> None:
        self.name, self.actions, self.single = name, actions, single
        t0 = time.perf_counter()
        self.env = make()
        self.env.reset(seed=SEED)
        self.done = False
        self.build = time.perf_counter() - t0
        self.obs, self.rew = [], []
        t0 = time.perf_counter()
        self._run(record=True)
        self.first = time.perf_counter() - t0
        self.times: list[float] = []

    def _run(self, record: bool = False) -> None:
        step = self.env.step
        for a in self.actions:
            if self.single and self.done:  # Gymnasium's NEXT_STEP autoreset, as SyncVectorEnv does it
                (obs, _), rew, self.done = self.env.reset(), 0.0, False
            elif self.single:
                obs, rew, term, trunc, _ = step(a[0])
                self.done = term or trunc
            else:
                obs, rew, *_ = step(a)
            if record:
                self.obs.append(np.array(obs, dtype=np.float64).reshape(-1, self.env.observation_space.shape[-1]))
                self.rew.append(np.array(rew, dtype=np.float64).reshape(-1))

    def call(self) -> None:
        t0 = time.perf_counter()
        self._run()
        self.times.append(time.perf_counter() - t0)

    def error(self, ref: "Contender") -> tuple[float, float]:
        """Largest |obs - obs_ref| (each column in its SI unit: m, m/s, Pa, ...) and |reward - reward_ref|,
        over the first call's steps."""
        o, r = np.stack(self.obs), np.stack(self.rew)
        return float(np.max(np.abs(o - np.stack(ref.obs)))), float(np.max(np.abs(r - np.stack(ref.rew))))

    def rate(self, n: int, fn=statistics.median) -> float:
        """Environment steps per second from the median (or ``fn``) of the timed calls."""
        return n * len(self.actions) / fn(self.times)


def actions_for(space, steps: int, n: int) -> np.ndarray:
    """``steps`` seeded actions for ``n`` rows, uniform in the (single) action box: shape (steps, n, dim), float32."""
    rng = np.random.default_rng(SEED)
    lo, hi = space.low.astype(np.float64), space.high.astype(np.float64)
    return rng.uniform(lo, hi, size=(steps, n, lo.size)).astype(np.float32)


def warm_up(gym, env_id: str, kwargs: dict, cfg: dict) -> float:
    """Compile (or load) the kernels every contender will use, so no contender's first call pays for it; s."""
    from mckibben.sim.vector import PARALLEL_MIN_ROWS

    t0 = time.perf_counter()
    for n in sorted({1} | ({PARALLEL_MIN_ROWS} if max(cfg["sizes"]) >= PARALLEL_MIN_ROWS else set())):
        env = gym.make_vec(f"mckibben.envs:{env_id}", num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
        env.reset(seed=SEED)
        env.step(env.action_space.sample())
    return time.perf_counter() - t0


def kernel_ceiling(task, n: int, steps: int, repeats: int) -> tuple[float, float]:
    """The compiled plant step alone (``VectorPlant.step``, no environment around it) at ``n`` rows.

    Every row holds half the full-scale pressure from rest; ``steps``
    control periods per call, ``repeats`` calls. Returns (plant steps per
    second from the median call, RK4 substeps per row and period): the
    ceiling of the vector environment's rate.
    """
    from mckibben.sim.counters import COUNTERS
    from mckibben.sim.vector import VectorPlant

    vp = VectorPlant(task.nominal, n, x0=task.rest_position)
    # the plant's own command: u = 0.5 (one muscle), or both pressures at half scale (Pa, the joint)
    cmd = np.full(n, 0.5) if task.n_pressures == 1 else np.full((n, 2), 0.5 * task.p_max)
    vp.step(cmd, task.period)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            vp.step(cmd, task.period)
        times.append(time.perf_counter() - t0)
    sub = vp.cnt[:, COUNTERS.index("substeps")].sum() / (n * steps * (repeats + 1))
    return n * steps / statistics.median(times), float(sub)


def ceiling_line(task, n: int, steps: int, repeats: int) -> float:
    """Print the compiled step's rate alone at 1 thread and at numba's threads; returns the latter (steps/s)."""
    import numba

    top = numba.get_num_threads()
    rates = {}
    for th in sorted({1, top}):
        numba.set_num_threads(th)
        rates[th] = kernel_ceiling(task, n, steps, repeats)
    numba.set_num_threads(top)
    shown = ", ".join(f"{r:,.0f} at {th} thread(s)" for th, (r, _) in rates.items())
    print(f"\nthe compiled plant step alone (VectorPlant.step, N = {n}, half pressure held from rest, "
          f"{rates[top][1]:.1f} RK4 substeps per row and {task.period * 1e3:g} ms period): {shown} "
          "plant steps/s (medians)")
    return rates[top][0]


def in_turns(contenders: list[Contender], repeats: int) -> None:
    """Time every contender ``repeats`` times, in turns (a change of the machine's load hits all alike)."""
    for _ in range(repeats):
        for c in contenders:
            c.call()


def row(c: Contender, n: int, err: tuple[float, float] | None) -> list[str]:
    """A table row: timings (s per call), steps per second (median, min), errors against the reference."""
    errors = ["(reference)"] * 2 if err is None else [f"{err[0]:.1e}", f"{err[1]:.1e}"]
    return [c.name, str(n), str(len(c.actions)), C.fmt_s(c.build), C.fmt_s(c.first),
            C.fmt_s(statistics.median(c.times)), C.fmt_s(min(c.times)), f"{c.rate(n):,.0f}",
            f"{c.rate(n, min):,.0f}", *errors]


def setting(title: str, env_id: str, single_cls: str, kwargs: dict, cfg: dict, repeats: int) -> dict:
    """One table: the single environment, ours and Sync at every N. Returns N -> ours' (median, min) steps/s."""
    import gymnasium as gym
    import mckibben.envs as envs

    cls = getattr(envs, single_cls)
    probe = cls(**kwargs)
    print(f"\n{title}: kernels compiled or loaded from the cache in {warm_up(gym, env_id, kwargs, cfg):.2f} s "
          "(a vector env's reset and step, below and, if an N reaches it, at PARALLEL_MIN_ROWS; not in the tables)")
    rows, rates, sync_rates = [], {}, {}
    for n in cfg["sizes"]:
        acts = actions_for(probe.action_space, cfg["steps"][n], n)
        sync = Contender("SyncVectorEnv", lambda: gym.vector.SyncVectorEnv([lambda: cls(**kwargs)] * n), acts, False)
        ours = Contender("ours (vector)", lambda: gym.make_vec(f"mckibben.envs:{env_id}", num_envs=n,
                                                             vectorization_mode="vector_entry_point", **kwargs),
                         acts, False)
        timed = [ours, sync]
        if n == 1:
            single = Contender("single env", lambda: cls(**kwargs), acts, True)
            timed.append(single)
        in_turns(timed, repeats)
        if n == 1:
            rows.append(row(single, 1, single.error(sync)))
        rows.append(row(ours, n, ours.error(sync)))
        rows.append(row(sync, n, None))
        rates[n] = (ours.rate(n), ours.rate(n, min))
        sync_rates[n] = sync.rate(n)
    md_table(f"{title}: {repeats} repeats in turns, seed {SEED}",
             ["contender", "N", "steps/call", "build + reset", "first call", "median", "min",
              "env steps/s (median)", "(min)", "max abs obs err", "max abs reward err"], rows)
    best = max(rates, key=lambda k: rates[k][0])
    n_top = max(cfg["sizes"])
    ceiling = ceiling_line(probe.task, n_top, cfg["steps"][n_top], repeats)
    print(f"the vector env at N = {n_top} ran at {rates[n_top][0] / ceiling * 100:.0f} % of that rate (medians; "
          "its actions and episodes differ, so this is a guide to where the time goes, not a bound)")
    print("ours / SyncVectorEnv (medians): " + ", ".join(
        f"N = {n}: {rates[n][0] / sync_rates[n]:.1f}x" for n in cfg["sizes"]) + f"; best N for ours: {best}")
    return rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 1, 4, few steps, 3 repeats (CI smoke run)")
    args = ap.parse_args()
    import numba

    cfg = QUICK if args.quick else FULL
    repeats = C.QUICK_REPEATS if args.quick else C.REPEATS
    print(C.machine_line() + f"; numba.get_num_threads() = {numba.get_num_threads()}")
    verdicts = []
    for title, env_id, cls, kwargs in SETTINGS:
        rates = setting(title, env_id, cls, kwargs, cfg, repeats)
        if env_id.endswith("MuscleLift-v0"):
            best = max(rates, key=lambda k: rates[k][0])
            verdicts.append((title, best, *rates[best]))
    print(f"\nload average after the run (1, 5, 15 min): {C.load_text()}")
    if args.quick:
        print("(--quick: N too small for the goal; the verdicts below mean something only without --quick)")
    for title, n, med, mn in verdicts:
        C.target(f"vector muscle env steps/s, {title}, N = {n}", med, ">=", GOAL, f"{med:,.0f} steps/s", mn)


if __name__ == "__main__":
    main()
