"""
Four controllers, one engine
============================

Every hand-designed controller of the registry (the integral law of Tondu 2014,
Eq. (7), and the PI, PID and sliding-mode laws built on the same protocol; the
registry's learned ``policy`` needs a weights file and is left out, see
``examples/optional/train_policy_sb3.py``) on the same
7 cm step of the textile case of Fig. 1d, each with its documented defaults
(the integral law with k_I = 10 1/(m s), continuous; the others sampled at
1 ms). Each is first run through ``check_controller``, the plant through
``check_plant``; then the exact linearisation gives each loop's largest stable
gain. Prints the 95 % time (s), overshoot (%), steady-state error (mm) and
that bound; plots x(t) and u(t).

This is a showcase of the protocol, not a fair comparison: the gains are the
defaults, not tuned to a common criterion.

Run:  ``python examples/controllers.py [OUT_DIR]`` (the figure goes to a
temporary folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import mckibben as mk
from mckibben.analysis import gain_max_linear, step_metrics
from mckibben.control.registry import controller_names, make_controller

plant = mk.MusclePlant.from_ratios(friction="textile")
mk.check_plant(plant)
fig, (ax_x, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
print(f"{'controller':10s} {'t95 (s)':>8s} {'overshoot %':>12s} {'error (mm)':>11s}  largest stable gain")
for name in controller_names():
    if name == "policy":  # a learned policy: it needs its weights file (examples/optional)
        continue
    ctl = make_controller(name, k_i=10.0) if name == "integral" else make_controller(name)
    mk.check_controller(ctl)
    res = mk.simulate(plant, ctl, mk.Step(0.07), t_end=8.0)
    m = step_metrics(res, x_target=0.07)
    bound = gain_max_linear(plant, ctl, 0.07)
    t95 = f"{m.t95_s:8.3f}" if m.t95_s is not None else "   never"
    print(f"{name:10s} {t95} {m.overshoot_pct:12.3f} {m.steady_state_error_m * 1e3:11.3f}  "
          f"{ctl.GAIN} < {bound:.4g}")
    ax_x.plot(res.t, res.x * 100, label=name)
    ax_u.plot(res.t, res.u)
ax_x.axhline(7.0, color="k", lw=0.6, ls=":")
ax_x.set_ylabel("x (cm)")
ax_x.legend(fontsize=8)
ax_u.set_ylabel("u")
ax_u.set_xlabel("t (s)")
ax_x.set_title("Fig. 1d textile case: four controllers, defaults")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
out.mkdir(parents=True, exist_ok=True)
fig.savefig(out / "controllers.png", dpi=110)
print("plot:", out / "controllers.png")
