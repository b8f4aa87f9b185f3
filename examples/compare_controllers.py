"""
A fair comparison in small
==========================

The integral action of Tondu 2014 (Eq. (7)) against a PI law, each tuned by
the same optimiser with the same budget of 16 batch simulations on the
nominal plant, for the same objective (IAE over the step size plus an
overshoot penalty, per step segment) and the same gain margin (the loop
gains times 1.5 must neither diverge nor hunt). Two plants: Fig. 1d's
textile case (stiction, Eq. (6)) and the rayon twin at 5 kg; the paper's
up and down steps, nominal and with the friction doubled and a 20 ms loop
delay, the gains kept. Prints the tuned gains, the simulations each tuning
spent and the verdict computed from the table; plots the nominal steps.

The whole study (ten plants, five contenders, six tasks, nine conditions):
``mckibben compare --out compare-out``; see the guide's "Controller
comparison" page.

Run:  ``python examples/compare_controllers.py [OUT_DIR]``.
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from mckibben.experiments.compare import run_study
from mckibben.report.compare import verdict

study = run_study(plants=("textile", "rayon-5kg"), contenders=("integral", "pi"), tasks=("steps",),
                  conditions=("nominal", "friction_x2", "delay_20ms"), budget=16, seed=0)
g = study.gains
for plant, c, gains, n in zip(g["plant"], g["contender"], g["gains"], g["simulations"]):
    print(f"{plant:10s} {c:9s} {n:3d} simulations  {gains}")
r = study.results
for i in range(len(study)):
    print(f"{r['plant'][i]:10s} {r['contender'][i]:9s} {r['condition'][i]:12s} J = {r['score'][i]:6.3f} s  "
          f"overshoot {r['overshoot_pct'][i]:5.2f} %  hunting {'yes' if r['hunting'][i] else 'no'}")
print()
print("\n".join(verdict(study)))

fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
for ax, plant in zip(axes, ("textile", "rayon-5kg")):
    for name, (t, x, x_ref) in study.overlays[plant].items():
        ax.plot(t, x * 100, label=name)
    ax.plot(t, x_ref * 100, "k:", lw=0.8, label="reference")
    ax.set_title(f"{plant}: nominal steps")
    ax.set_xlabel("t (s)")
axes[0].set_ylabel("x (cm)")
axes[0].legend(fontsize=8)
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
out.mkdir(parents=True, exist_ok=True)
fig.savefig(out / "compare_controllers.png", dpi=110)
print("plot:", out / "compare_controllers.png")
