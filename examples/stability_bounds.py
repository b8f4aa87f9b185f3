"""
Stability bounds on the integral gain
=====================================

Which ``k_I`` (1/(m s)) is stable? For three load ratios ``r_M`` under viscous
damping: the paper's Eq. (17), the exact linearisation of the loop with its
0.05 s lag, and the largest gain whose simulated nonlinear step still settles;
then the load-free Eq. (18) and the poles (1/s) of the linearised loop at
``k_I = 10``. The figure plots the three bounds against ``r_M``.

Run: ``python examples/stability_bounds.py [OUT_DIR]`` (the figure goes to a
temporary folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import mckibben as mk
from mckibben.analysis import ki_lim_eq18, ki_max_eq17, ki_max_linear, ki_max_simulated, linearise

X_D = 0.07  # m
LOAD_RATIOS = (0.05, 0.1, 0.2)
bounds = {"paper, Eq. (17)": [], "exact linear, with lag": [], "simulated": []}

for r_M in LOAD_RATIOS:
    plant = mk.MusclePlant.from_ratios(friction="viscous", load_ratio=r_M)
    ctl = mk.IntegralController(k_i=10.0, lag=0.05)
    sim = ki_max_simulated(plant, ctl, X_D)
    for key, value in zip(bounds, (ki_max_eq17(plant, X_D), ki_max_linear(plant, ctl, X_D), sim.ki_max)):
        bounds[key].append(value)
    print(
        f"r_M = {r_M:4.2f}: Eq. (17) {ki_max_eq17(plant, X_D):6.1f}, "
        f"exact linear with lag {ki_max_linear(plant, ctl, X_D):6.1f}, "
        f"simulated {sim.ki_max:6.1f} 1/(m s)"
    )

plant = mk.MusclePlant.from_ratios(friction="viscous")
print(f"Eq. (18), load-free: {ki_lim_eq18(plant):.2f} 1/(m s)")
lin = linearise(plant, mk.IntegralController(k_i=10.0, lag=0.05), X_D)
for p, zeta in zip(lin.poles, lin.damping_ratios):
    print(f"pole {p:.4g} 1/s, damping ratio {zeta:.3f}")

fig, ax = plt.subplots(figsize=(6, 4))
for (label, values), marker in zip(bounds.items(), "os^"):
    ax.plot(LOAD_RATIOS, values, marker=marker, label=label)
ax.set_xlabel("load ratio r_M = M g / F_max")
ax.set_ylabel("largest stable k_I (1/(m s))")
ax.set_title(f"viscous damping, x_d = {X_D * 100:g} cm")
ax.legend()
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig.savefig(out / "stability_bounds.png")
print("plot:", out / "stability_bounds.png")
