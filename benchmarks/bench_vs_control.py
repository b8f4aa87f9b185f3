"""One 10 s viscous step: our engine against scipy solve_ivp and python-control's
input_output_response, at matched accuracy, side by side in one process.

Same model (Section 2.2, lag T = 0.05 s on the control, k_I = 10), same
two phases (at rest on the stop until lift-off, then free), error measured
against LSODA at rtol 1e-12 on a 1 ms grid.

Run: python benchmarks/bench_vs_control.py [--quick]
"""

import argparse
import math
import time
import warnings

import numpy as np
from scipy.optimize import brentq

import mckibben as mk
from mckibben.sim.scipy_baseline import solve_ivp_step_response

X_D = 0.07


def best(fn, repeat):
    out, t_best = None, math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        t_best = min(t_best, time.perf_counter() - t0)
    return out, t_best


def control_response(plant, ctl, t, method, rtol):
    """python-control: the free phase as a NonlinearIOSystem after an analytic rest phase."""
    import control

    p = plant.kernel_parameters()
    xmax, G, rM, cv = p[0], p[1], p[2], p[4]
    ki, T = ctl.k_i, ctl.lag

    def w_rest(s):  # T w' = ki x_d s - w, w(0) = 0, while ki z < 1
        return ki * X_D * (s - T * (1.0 - math.exp(-s / T)))

    t_lift = brentq(lambda s: w_rest(s) - rM, 1e-9, 5.0, xtol=1e-15)

    def upd(_t, y, _u, _params):
        x, v, z, w = y
        uc = min(max(ki * z, 0.0), 1.0)
        return [v, G * (w * max(0.0, 1.0 - x / xmax) - cv * v - rM), X_D - x, (uc - w) / T]

    sys = control.nlsys(upd, None, inputs=0, states=4, outputs=4, name="muscle")
    mask = t > t_lift
    tt = np.concatenate(([t_lift], t[mask]))
    y0 = [0.0, 0.0, X_D * t_lift, w_rest(t_lift)]
    r = control.input_output_response(sys, tt, 0.0, y0, solve_ivp_method=method,
                                      solve_ivp_kwargs=dict(rtol=rtol, atol=rtol * 1e-3))
    x = np.zeros_like(t)
    x[mask] = r.states[0][1:]
    return x


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    plant = mk.MusclePlant.from_ratios(friction="viscous")
    ctl = mk.IntegralController(10.0, lag=0.05)
    t = np.arange(10001) * 1e-3
    ref, _ = solve_ivp_step_response(plant, ctl, X_D, t, method="LSODA", rtol=1e-12, atol=1e-15)
    rep = 3 if args.quick else 20
    rows = []
    mk.simulate(plant, ctl, mk.Step(X_D), t_end=10.0)  # warm the compiled kernels
    for dt in (1e-3, 1e-2):
        res, el = best(lambda: mk.simulate(plant, ctl, mk.Step(X_D), t_end=10.0, dt=dt), rep)
        err = float(np.max(np.abs(res.x - ref[:: int(round(dt / 1e-3))])))
        rows.append((f"mckibben hybrid dt={dt:g}", el, err))
    rtols = (1e-4, 1e-7, 1e-9) if args.quick else (1e-4, 1e-6, 1e-8, 1e-9, 1e-10)
    import control  # noqa: F401  (imported here so a missing extra fails clearly)

    for method in ("RK45", "LSODA"):
        for rtol in rtols:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x, el = best(lambda: control_response(plant, ctl, t, method, rtol), 1 if args.quick else 2)
            rows.append((f"python-control {method} rtol={rtol:g}", el, float(np.max(np.abs(x - ref)))))
    for method in ("LSODA",):
        for rtol in rtols:
            (x, _), el = best(lambda: solve_ivp_step_response(plant, ctl, X_D, t, method=method, rtol=rtol,
                                                              atol=rtol * 1e-3), 1 if args.quick else 2)
            rows.append((f"scipy solve_ivp {method} rtol={rtol:g}", el, float(np.max(np.abs(x - ref)))))
    print(f"{'solver':36s} {'time':>10s} {'max error':>12s}")
    for name, el, err in rows:
        print(f"{name:36s} {el * 1e3:8.2f} ms {err * 1e6:9.4f} um")
    ours = [r for r in rows if r[0].startswith("mckibben")]
    for family in ("python-control", "scipy solve_ivp"):
        others = [r for r in rows if r[0].startswith(family)]
        for name, el, err in ours:
            ok = [o for o in others if o[2] <= max(err, 1e-9)]
            if ok:
                o = min(ok, key=lambda r: r[1])
                print(f"-> {name} ({err * 1e6:.4f} um) vs fastest {family} at matched accuracy, {o[0]} "
                      f"({o[2] * 1e6:.4f} um, {o[1] * 1e3:.1f} ms): {o[1] / el:.0f}x")
            else:
                o = min(others, key=lambda r: r[2])
                print(f"-> {name} ({err * 1e6:.4f} um): no {family} setting is as accurate; its best "
                      f"({o[0]}, {o[2] * 1e6:.4f} um, {o[1] * 1e3:.1f} ms) is {o[1] / el:.0f}x slower")


if __name__ == "__main__":
    main()
