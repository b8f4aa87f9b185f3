"""
Damping laws compared
=====================

The same 7 cm step under each damping law (none, viscous Eq. (5), textile
Eq. (6), Coulomb), at a light and a normal load ratio ``r_M``, with
``k_I = 10`` 1/(m s): final position (cm), overshoot (%), 95 % time (s),
stick-slip switches and hard-stop contact. Without damping the loop has no
dissipation and hunts; a light load under stiction hunts by stick-slip.

Run:  ``python examples/compare_friction_laws.py [OUT_DIR]`` (the figure goes
to a temporary folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import mckibben as mk
from mckibben.analysis import step_metrics

fig, axes = plt.subplots(1, 2, sharey=True, figsize=(9, 3.8))
ax_of = dict(zip((0.01, 0.1), axes))

controller = mk.IntegralController(k_i=10.0)
print(f"{'law':8s} {'r_M':>5s} {'final x (cm)':>13s} {'overshoot %':>12s} {'t95 (s)':>8s} "
      f"{'stick-slip':>10s} {'limit':>6s}")
for friction in ("none", "viscous", "textile", "coulomb"):
    for load_ratio in (0.01, 0.1):
        plant = mk.MusclePlant.from_ratios(friction=friction, load_ratio=load_ratio)
        res = mk.simulate(plant, controller, mk.Step(0.07), t_end=20.0)
        ax_of[load_ratio].plot(res.t, res.x * 100, label=friction)
        m = step_metrics(res, x_target=0.07)
        t95 = f"{m.t95_s:8.2f}" if m.t95_s is not None else "   never"
        print(f"{friction:8s} {load_ratio:5.2f} {m.final_x_m * 100:13.3f} {m.overshoot_pct:12.2f} "
              f"{t95} {m.stick_slip_transitions:10d} {str(m.limit_contact):>6s}")

for load_ratio, ax in ax_of.items():
    ax.axhline(7.0, color="k", ls="--", lw=0.8)
    ax.set_title(f"r_M = {load_ratio:g}")
    ax.set_xlabel("time (s)")
axes[0].set_ylabel("contraction (cm)")
axes[1].legend(loc="lower right")
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig.savefig(out / "compare_friction_laws.png")
print("plot:", out / "compare_friction_laws.png")
