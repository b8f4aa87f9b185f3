"""Batch throughput against the physical-limit proxy, scaling with N and with cores.

* Throughput: RK4 substeps per second per core of the batch engine (viscous
  law, 10 s step, default dt = 1 ms, metrics only) versus a minimal compiled
  loop that does only the arithmetic of one RK4 step of the same model
  (four derivative evaluations, no events, no output, no metrics).
* 10^4 runs of 10 s, timed (target: within 2 minutes on 2 cores).
* Scaling: time for N = 1 .. 10^5 runs (cost per run should stay flat), and
  with 1 and all threads.

Run: python benchmarks/bench_batch.py [--quick]
"""

import argparse
import math
import time

import numba
import numpy as np
from numba import njit, prange

import mckibben as mk
from mckibben.sim.batch import simulate_batch


@njit(cache=True)
def _minimal_rk4(steps, h, G, cv, rM, xmax, ki, lag, xd):
    """Only the arithmetic of RK4 on (x, v, z, w) of the viscous closed loop."""
    x = 0.0
    v = 0.0
    z = 0.0
    w = 0.0
    for _ in range(steps):
        k1x = v
        k1v = G * (w * (1.0 - x / xmax) - cv * v - rM)
        k1z = xd - x
        k1w = (min(max(ki * z, 0.0), 1.0) - w) / lag
        x2, v2, z2, w2 = x + 0.5 * h * k1x, v + 0.5 * h * k1v, z + 0.5 * h * k1z, w + 0.5 * h * k1w
        k2x = v2
        k2v = G * (w2 * (1.0 - x2 / xmax) - cv * v2 - rM)
        k2z = xd - x2
        k2w = (min(max(ki * z2, 0.0), 1.0) - w2) / lag
        x3, v3, z3, w3 = x + 0.5 * h * k2x, v + 0.5 * h * k2v, z + 0.5 * h * k2z, w + 0.5 * h * k2w
        k3x = v3
        k3v = G * (w3 * (1.0 - x3 / xmax) - cv * v3 - rM)
        k3z = xd - x3
        k3w = (min(max(ki * z3, 0.0), 1.0) - w3) / lag
        x4, v4, z4, w4 = x + h * k3x, v + h * k3v, z + h * k3z, w + h * k3w
        k4x = v4
        k4v = G * (w4 * (1.0 - x4 / xmax) - cv * v4 - rM)
        k4z = xd - x4
        k4w = (min(max(ki * z4, 0.0), 1.0) - w4) / lag
        c = h / 6.0
        x += c * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += c * (k1v + 2 * k2v + 2 * k3v + k4v)
        z += c * (k1z + 2 * k2z + 2 * k3z + k4z)
        w += c * (k1w + 2 * k2w + 2 * k3w + k4w)
    return x


@njit(parallel=True, cache=True)
def _minimal_batch(steps, h, G, cv, rM, xmax, ki, lag, xd, out):
    for i in prange(ki.size):
        out[i] = _minimal_rk4(steps, h, G, cv, rM, xmax, ki[i], lag, xd)


def _runs(n, rng):
    plants = [mk.MusclePlant.from_ratios(load_ratio=r) for r in rng.uniform(0.05, 0.2, n)]
    ctls = [mk.IntegralController(k) for k in rng.uniform(2.0, 20.0, n)]
    return plants, ctls


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller N (CI smoke run)")
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    cores = numba.config.NUMBA_NUM_THREADS
    n_tp = 200 if args.quick else 2000
    plants, ctls = _runs(n_tp, rng)
    simulate_batch(plants[:4], ctls[:4], 0.07, t_end=10.0)  # compile / load the cache
    t0 = time.perf_counter()
    res = simulate_batch(plants, ctls, 0.07, t_end=10.0)
    el = time.perf_counter() - t0
    steps = float(np.sum(res.table["substeps"]))
    ours = steps / el / cores
    p0 = plants[0].kernel_parameters()
    per_run = int(round(steps / n_tp))
    h = 10.0 / per_run
    kis = np.array([c.k_i for c in ctls])
    out = np.empty(n_tp)
    _minimal_batch(10, h, p0[1], p0[4], p0[2], p0[0], kis[:4].copy(), 0.05, 0.07, out[:4])
    t0 = time.perf_counter()
    _minimal_batch(per_run, h, p0[1], p0[4], p0[2], p0[0], kis, 0.05, 0.07, out)
    el_min = time.perf_counter() - t0
    minimal = per_run * n_tp / el_min / cores
    print(f"threads: {cores}")
    print(f"throughput, batch engine   : {ours / 1e6:8.2f} M RK4 steps/s/core ({n_tp} runs, {per_run} steps each)")
    print(f"throughput, minimal loop   : {minimal / 1e6:8.2f} M RK4 steps/s/core (arithmetic only)")
    print(f"ratio batch / minimal      : {ours / minimal * 100:6.1f} %   (target >= 50 %)")

    n_big = 1000 if args.quick else 10_000
    plants, ctls = _runs(n_big, rng)
    t0 = time.perf_counter()
    simulate_batch(plants, ctls, 0.07, t_end=10.0)
    el = time.perf_counter() - t0
    print(f"{n_big} runs of 10 s (viscous, dt = 1 ms): {el:.2f} s incl. building the runs "
          f"(target for 10^4: <= 120 s)")

    print("scaling with N (cost per run should be flat):")
    sizes = (1, 10, 100, 1000) if args.quick else (1, 10, 100, 1000, 10_000, 100_000)
    base = None
    for n in sizes:
        plants, ctls = _runs(n, rng)
        t0 = time.perf_counter()
        simulate_batch(plants, ctls, 0.07, t_end=10.0)
        el = time.perf_counter() - t0
        per = el / n
        base = base or per
        print(f"  N = {n:6d}: {el:8.3f} s, {per * 1e3:7.3f} ms per run")
    print("scaling with threads (N = 2000 or 200):")
    plants, ctls = _runs(n_tp, rng)
    times = {}
    for th in sorted({1, cores}):
        numba.set_num_threads(th)
        t0 = time.perf_counter()
        simulate_batch(plants, ctls, 0.07, t_end=10.0)
        times[th] = time.perf_counter() - t0
        print(f"  {th} thread(s): {times[th]:.3f} s")
    numba.set_num_threads(cores)
    if cores > 1:
        print(f"  speed-up {times[1] / times[cores]:.2f}x on {cores} threads")


if __name__ == "__main__":
    main()
