"""The controller comparison's cost (issue 17: the whole study in under 2 minutes on two cores).

Two measurements, in one process:

1. The whole study (``mckibben.experiments.compare.run_study``, the settings of
   ``mckibben compare``: every plant, task, condition and contender, budget 96,
   the learned policy of ``examples/optional`` when present): first on an empty
   kernel cache in a fresh process (compiling every plant and controller pair;
   not with ``--quick``), then the first call of this process (which loads them
   from the cache) apart, then the same study repeated (3 times, ``--quick`` 2,
   quick study) with medians and minima of the total, the tuning and the test
   matrix, and the number of simulations.
2. Batch against serial on the same runs: the test matrix of one plant and one
   task (every contender and condition) through one ``simulate_batch`` call
   with traces, and through ``simulate`` one run at a time (the independent
   reference: the serial engine), the same output grid (1 ms) and repeats in
   turns; the error is the largest difference of the positions (m).

Run: python benchmarks/bench_compare.py [--quick] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
POLICY = HERE.parent / "examples" / "optional" / "muscle_lift_policy.npz"


def _study(quick: bool):
    from mckibben.experiments.compare import run_study

    policy = POLICY if POLICY.exists() else None
    t0 = time.perf_counter()
    st = run_study(quick=quick, policy=policy)
    return time.perf_counter() - t0, st


def _cold(quick: bool) -> float:
    """Seconds of one study in a fresh process on an empty kernel cache (compilation included)."""
    code = ("import time; from pathlib import Path; import sys; sys.path.insert(0, %r); import bench_compare as b; "
            "t, _ = b._study(%r); print(t)") % (str(HERE), quick)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, MCKIBBEN_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    return float(out.stdout.split()[-1])


def _runs(plant_name: str, task: str):
    """The matrix of one plant and task with the quick budget's gains: (plants, controllers, sensors)."""
    from mckibben.experiments import compare as C
    from mckibben.sim import Sensor

    sp = C.study_plant(plant_name)
    tuned = {c: C.tune(sp, c, budget=16) for c in C.TUNED}
    plants, ctls, sensors = [], [], []
    for c in C.TUNED:
        for cond in C.CONDITIONS:
            lf, ff, period, sensor = C.condition_setup(sp, cond)
            plants.append(sp.plant(lf, ff))
            ctls.append(C.make_contender(c, tuned[c].gains, sp, period=period))
            sensors.append(sensor if sensor is not None else Sensor())
    return sp, C.task_setup(sp, task), plants, ctls, sensors


def _batch_vs_serial(repeats: int) -> list[str]:
    from mckibben import simulate, simulate_batch
    from mckibben.experiments.compare import DT
    from mckibben.errors import SimulationWarning

    sp, (ref, t_end, x0), plants, ctls, sensors = _runs("rayon-5kg", "steps")
    warnings.simplefilter("ignore", SimulationWarning)

    def batch():
        return simulate_batch(plants, ctls, reference=ref, t_end=t_end, dt=DT, x0=x0, sensor=sensors,
                              traces=("x",)).traces["x"]

    def serial():
        return np.stack([simulate(p, c, ref, t_end=t_end, dt=DT, x0=x0, sensor=s).x
                         for p, c, s in zip(plants, ctls, sensors)])

    first = {}
    for name, fn in (("batch", batch), ("serial", serial)):
        t0 = time.perf_counter()
        fn()
        first[name] = time.perf_counter() - t0
    times = {"batch": [], "serial": []}
    for _ in range(repeats):
        for name, fn in (("batch", batch), ("serial", serial)):
            t0 = time.perf_counter()
            out = fn()
            times[name].append(time.perf_counter() - t0)
            if name == "batch":
                xb = out
            else:
                xs = out
    err = float(np.nanmax(np.abs(xb - xs)))
    n = len(plants)
    lines = [f"## Batch against serial: {n} runs of the steps task on {sp.name} ({t_end:g} s, 1 ms grid), "
             f"{repeats} repeats", "",
             "| contender | first call (s) | median (s) | min (s) | runs/s (median) | max abs error vs serial (m) |",
             "|---|---:|---:|---:|---:|---:|"]
    for name in ("batch", "serial"):
        med, mn = statistics.median(times[name]), min(times[name])
        e = "0 (reference)" if name == "serial" else f"{err:.3g}"
        lines.append(f"| {name} | {first[name]:.2f} | {med:.3f} | {mn:.3f} | {n / med:.0f} | {e} |")
    return lines + [""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick study, 2 repeats (CI's smoke run)")
    ap.add_argument("--out", help="also write the tables to this Markdown file")
    args = ap.parse_args()
    repeats = 2 if args.quick else 3
    cold = None if args.quick else _cold(args.quick)
    first, st = _study(args.quick)
    rows = []
    for _ in range(repeats):
        _, st = _study(args.quick)
        rows.append(st.meta)
    m = st.meta
    lines = [f"# bench_compare ({'quick' if args.quick else 'full'} study), {os.cpu_count()} CPUs", "",
             f"Plants {len(m['plants'])}, contenders {', '.join(m['contenders'])}, tasks {len(m['tasks'])}, "
             f"conditions {len(m['conditions'])}, budget {m['budget']} simulations per tuned contender and plant; "
             f"{m['simulations']} simulations per study ({m['tuning_simulations']} tuning, "
             f"{m['evaluation_simulations']} test matrix).", "",
             ("" if cold is None else f"On an empty kernel cache, in a fresh process (compiling every plant and "
              f"controller pair): {cold:.1f} s. ")
             + f"First call of this process (loading the compiled pairs from the cache): {first:.1f} s.", "",
             f"| phase | median (s) | min (s) | simulations/s (median) |", "|---|---:|---:|---:|"]
    for key, label, n in (("elapsed_s", "whole study", m["simulations"]),
                          ("tuning_s", "tuning", m["tuning_simulations"]),
                          ("evaluation_s", "test matrix", m["evaluation_simulations"])):
        vals = [r[key] for r in rows]
        med = statistics.median(vals)
        lines.append(f"| {label} | {med:.2f} | {min(vals):.2f} | {n / med:.0f} |")
    lines.append("")
    lines += _batch_vs_serial(repeats)
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
