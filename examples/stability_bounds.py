"""Which integral gain is stable? The paper's bounds, the exact one, the simulated one.

Run: python examples/stability_bounds.py
"""

import mckibben as mk
from mckibben.analysis import ki_lim_eq18, ki_max_eq17, ki_max_linear, ki_max_simulated, linearise

X_D = 0.07  # m

for r_M in (0.05, 0.1, 0.2):
    plant = mk.MusclePlant.from_ratios(friction="viscous", load_ratio=r_M)
    ctl = mk.IntegralController(k_i=10.0, lag=0.05)
    sim = ki_max_simulated(plant, ctl, X_D)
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
