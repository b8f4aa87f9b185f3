"""A 10 s closed-loop run: mckibben's hybrid engine vs scipy solve_ivp (LSODA, Radau).

All in one process, side by side. Each solver's error is its largest
deviation in x from a fine reference on the 1 ms output grid:

* viscous law: solve_ivp LSODA at rtol 1e-12 (an independent integrator);
* textile law: the Moreau-Jean stepper at dt = 2 us (first order, an
  independent method; its own error is below 1 um). solve_ivp cannot
  represent stiction, so it runs the law regularised with tanh(v/eps).

"Matched accuracy": among the solve_ivp settings tried, the fastest whose
error is no larger than ours. If none reaches it, the most accurate one is
used and the line says so.

Run:  python benchmarks/bench_single_run.py [--quick]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import mckibben as mk
from mckibben.sim.scipy_baseline import solve_ivp_step_response

T_END = 10.0
X_D = 0.07
OUR_DTS = (1e-3, 5e-3, 1e-2)


def best_time(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run_case(friction, quick):
    plant = mk.MusclePlant.from_ratios(friction=friction)
    ctl = mk.IntegralController(k_i=10.0)
    ref_step = mk.Step(X_D)
    mk.simulate(plant, ctl, ref_step, t_end=T_END)  # compile / load cache
    t_grid = np.arange(int(round(T_END / 1e-3)) + 1) * 1e-3
    if friction == "viscous":
        x_fine, _ = solve_ivp_step_response(plant, ctl, X_D, t_grid, method="LSODA",
                                            rtol=1e-12, atol=1e-15)
        fine_name = "solve_ivp LSODA rtol=1e-12"
    else:
        fine = mk.simulate(plant, ctl, ref_step, t_end=T_END, dt=2e-6, method="moreau")
        x_fine = fine.x[::500]
        fine_name = "Moreau-Jean dt=2e-6 s"
    print(f"\n== {friction} law, 10 s step response (reference: {fine_name})")
    ours = []
    for dt in OUR_DTS:
        stride = int(round(dt / 1e-3))
        t_o, res = best_time(lambda: mk.simulate(plant, ctl, ref_step, t_end=T_END, dt=dt), 20)
        err = float(np.max(np.abs(res.x - x_fine[::stride])))
        ours.append((dt, t_o, err, stride))
        print(f"  mckibben hybrid dt={dt:.0e}       time {t_o * 1e3:9.3f} ms   error {err * 1e6:10.4f} um"
              f"   substeps {res.counters['substeps']}")
    rtols = [1e-3, 1e-5, 1e-7, 1e-9] if not quick else [1e-4, 1e-7]
    epss = [None] if friction == "viscous" else ([1e-3, 1e-4] if not quick else [1e-3])
    rows = []
    for method in ("LSODA", "Radau"):
        for eps in epss:
            for rtol in rtols:
                kw = dict(method=method, rtol=rtol, atol=rtol * 1e-3)
                if eps is not None:
                    kw["eps"] = eps
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        t_s, (x_s, nfev) = best_time(
                            lambda: solve_ivp_step_response(plant, ctl, X_D, t_grid, **kw), 1 if quick else 2
                        )
                except RuntimeError as exc:
                    print(f"  {method:5s} rtol={rtol:.0e}{'' if eps is None else f' eps={eps:.0e}'}: failed ({exc})")
                    continue
                tag = "" if eps is None else f" eps={eps:.0e}"
                errs = {st: float(np.max(np.abs(x_s[::st] - x_fine[::st]))) for _, _, _, st in ours}
                print(f"  {method:5s} rtol={rtol:.0e}{tag:10s}  time {t_s * 1e3:9.1f} ms   error {errs[1] * 1e6:10.4f} um"
                      f"   rhs evals {nfev}")
                rows.append((method, rtol, eps, t_s, errs))
    best_ratio = 0.0
    for dt, t_o, err, st in ours:
        matched = [r for r in rows if r[4][st] <= max(err, 1e-9)]
        if matched:
            b = min(matched, key=lambda r: r[3])
            ratio = b[3] / t_o
            best_ratio = max(best_ratio, ratio)
            print(f"  -> ours dt={dt:.0e} ({err * 1e6:.3f} um): fastest solve_ivp at matched accuracy is "
                  f"{b[0]} rtol={b[1]:.0e}{'' if b[2] is None else f' eps={b[2]:.0e}'} "
                  f"({b[4][st] * 1e6:.3f} um, {b[3] * 1e3:.1f} ms): ratio {ratio:.0f}x")
        else:
            b = min(rows, key=lambda r: r[4][st])
            ratio = b[3] / t_o
            best_ratio = max(best_ratio, ratio)
            print(f"  -> ours dt={dt:.0e} ({err * 1e6:.3f} um): NO solve_ivp setting reaches it; its most "
                  f"accurate is {b[0]} rtol={b[1]:.0e}{'' if b[2] is None else f' eps={b[2]:.0e}'} "
                  f"({b[4][st] * 1e6:.1f} um, {b[3] * 1e3:.1f} ms): ratio {ratio:.0f}x at far better accuracy")
    return best_ratio


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings (CI smoke run)")
    args = ap.parse_args()
    ratios = {f: run_case(f, args.quick) for f in ("viscous", "textile")}
    print("\nsummary (best ratio at matched accuracy over our step sizes): "
          + ", ".join(f"{f} {r:.0f}x" for f, r in ratios.items()) + " (target >= 100x)")


if __name__ == "__main__":
    main()
