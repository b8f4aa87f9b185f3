"""The antagonistic joint's cost per control interval against the single muscle's (issue 14, section 7).

Contenders, all through the public API (``mckibben.simulate``), the same
sampled integral law at period = dt = 1 ms (no controller lag), the same
output grid (1 ms) and the same repeats (7, ``--quick`` 3) in turns:

* muscle, viscous: ``MusclePlant.from_ratios()`` (Section 2.2), step to 7 cm;
* muscle, textile: the same with Eq. (6);
* joint, viscous sleeves: the LAAS elbow geometry, ideal pressure lag 50 ms,
  a step 0 -> 0.3 rad from its equilibrium, k_I = 6 bar/(rad s);
* joint, textile sleeves (stiction);
* joint twin (pneumatic chains), textile, control at 10 ms, output 1 ms.

Cost per control interval: the slope of the call time between a 10 s and a
1 s horizon (so Python's per-call overhead drops out), medians and minima;
the first call (compilation or cache load) is shown apart. Target: joint
<= 3x the single muscle of the same friction law.

Error against an independent reference (the viscous cases): the same
sampled loop solved interval by interval with scipy ``solve_ivp`` (DOP853,
rtol 1e-11) under the held command, the controller stepped in Python from
the equations (``u = clip(k_I z, 0, 1)``), over the first 2 s; the muscle's
reference holds the rest stop while the net force is not positive.

Run: python benchmarks/bench_joint.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

DT = 1e-3
K_BAR = 6.0


def _joint(friction: str, twin: bool = False):
    from mckibben.models.friction import from_ratios
    from mckibben.models.joint import AntagonisticJoint
    from mckibben.models.joint_plant import JointPlant
    from mckibben.models.mckibben import BAR, TonduLopezMuscle
    from mckibben.models.pneumatics import PneumaticChain

    m = TonduLopezMuscle(0.185, 0.0085, 20.0, 1.25)
    j = AntagonisticJoint(m, 0.015, 0.15, 0.0036, link_mass=0.5, link_com=0.12, viscous=0.05)
    pn = PneumaticChain() if twin else None
    base = JointPlant(j, p0=2.0 * BAR, lag=0.05, pneumatics=pn)
    ratios = {"viscous": {"viscous_ratio": 0.02}, "textile": {"fs_ratio": 0.01, "fk_ratio": 0.02, "vk": 0.01}}
    law = from_ratios(friction, base.f_ref, **ratios[friction])
    return JointPlant(j, p0=2.0 * BAR, lag=0.05, pneumatics=pn, friction=law)


def contenders():
    """name -> (plant, controller, reference, output steps per control interval)."""
    import mckibben as mk
    from mckibben.models.mckibben import BAR

    out = {}
    for law in ("viscous", "textile"):
        out[f"muscle, {law}"] = (mk.MusclePlant.from_ratios(friction=law),
                                 mk.IntegralController(k_i=C.K_I, lag=0.0, period=DT), mk.Step(C.X_D), 1)
    for law in ("viscous", "textile"):
        p = _joint(law)
        out[f"joint, {law}"] = (p, mk.IntegralController(k_i=p.controller_gain(K_BAR * BAR), lag=0.0, period=DT),
                                mk.Step(0.3), 1)
    p = _joint("textile", twin=True)
    out["joint twin, textile (10 ms)"] = (
        p, mk.IntegralController(k_i=p.controller_gain(K_BAR * BAR), lag=0.0, period=0.01), mk.Step(0.3), 10)
    return out


def _zoh(rhs, y0, u_of, n, held_at_rest=None):
    """Interval-by-interval solve under a held command; ``u_of(x)`` steps the controller; returns x per sample."""
    y = np.array(y0, float)
    xs = [y[0]]
    for _ in range(n):
        u = u_of(y[0])
        if held_at_rest is not None and held_at_rest(y, u):
            xs.append(y[0])
            continue
        sol = solve_ivp(lambda t, s: rhs(s, u), (0.0, DT), y, method="DOP853", rtol=1e-11, atol=1e-13)
        y = sol.y[:, -1]
        xs.append(y[0])
    return np.array(xs)


def _integral_u(k, x_ref):
    z = [0.0]

    def u_of(x):
        z[0] += DT * (x_ref - x)
        return min(max(k * z[0], 0.0), 1.0)

    return u_of, z


def muscle_reference(plant, n):
    G, rm, xm = plant.accel_gain, plant.load_ratio, plant.x_max
    cv = plant.damping.c_v / plant.muscle.f_max if hasattr(plant.damping, "c_v") else C.C_V
    u_of, _ = _integral_u(C.K_I, C.X_D)

    def rhs(s, u):
        return [s[1], G * (u * max(0.0, 1.0 - s[0] / xm) - cv * s[1] - rm)]

    return _zoh(rhs, [0.0, 0.0], u_of, n, held_at_rest=lambda y, u: y[0] <= 0.0 and y[1] <= 0.0 and u <= rm)


def joint_reference(plant, n):
    from mckibben.models.mckibben import BAR

    j = plant.joint
    st, u_eq = plant.equilibrium_start(0.0)
    lay = plant.layouts()[1]
    k = plant.controller_gain(K_BAR * BAR)
    u_of, z = _integral_u(k, 0.3)
    z[0] = u_eq / k
    cv = plant.friction.f_v  # N s/m per muscle at full pressure
    r = j.pulley_radius

    def rhs(s, u):
        th, om, p1, p2 = s
        m1, m2 = plant.pressures(u)
        tau = float(j.torque(th, p1, p2, om)) - 2.0 * cv * r * r * om  # the viscous law is not scaled by u
        return [om, tau / j.total_inertia, (m1 - p1) / plant.lag, (m2 - p2) / plant.lag]

    return _zoh(rhs, [0.0, 0.0, st[lay.index("p1")], st[lay.index("p2")]], u_of, n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    import mckibben as mk

    repeats = C.QUICK_REPEATS if args.quick else C.REPEATS
    print(C.machine_line())
    runs = contenders()
    fns = {}
    for name, (p, c, ref, _) in runs.items():
        for t_end in (1.0, 10.0):
            fns[(name, t_end)] = (lambda p=p, c=c, ref=ref, t_end=t_end: mk.simulate(p, c, ref, t_end=t_end, dt=DT))
    res = C.interleaved(fns, repeats)
    rows, per = [], {}
    for name, (_, _, _, spi) in runs.items():
        a, b = res[(name, 1.0)], res[(name, 10.0)]
        intervals = 9.0 / (DT * spi)
        med = (b.median - a.median) / intervals
        mn = (b.minimum - a.minimum) / intervals
        per[name] = (med, mn)
        rows.append([name, C.fmt_s(b.first), C.fmt_s(b.median), C.fmt_s(b.minimum), C.fmt_s(med), C.fmt_s(mn)])
    C.table(f"Cost per control interval ({repeats} repeats in turns; slope 1 s -> 10 s)",
            ["contender", "first call", "10 s median", "10 s min", "per interval (median)", "(min)"], rows)
    n = int(round(2.0 / DT))
    err_rows = []
    for name, fn in (("muscle, viscous", muscle_reference), ("joint, viscous", joint_reference)):
        p, c, ref, _ = runs[name]
        x_ref = fn(p, n)
        x = mk.simulate(p, c, ref, t_end=2.0, dt=DT).x
        unit = "m" if name.startswith("muscle") else "rad"
        err_rows.append([name, f"{np.max(np.abs(x - x_ref)):.2e} {unit}", f"{np.ptp(x_ref):.3g} {unit}"])
    C.table("Error against the interval-by-interval solve_ivp reference (first 2 s, 1 ms grid)",
            ["contender", "max |x - x_ref|", "swing of x_ref"], err_rows)
    for law in ("viscous", "textile"):
        jm, jn = per[f"joint, {law}"]
        mm, mn = per[f"muscle, {law}"]
        ratio, ratio_min = jm / mm, jn / mn
        if math.isfinite(ratio):
            C.target(f"joint / muscle per control interval ({law})", ratio, "<=", 3.0, f"{ratio:.2f}x", ratio_min)


if __name__ == "__main__":
    main()
