"""
Co-contraction stiffens the joint while the controller holds its angle
======================================================================

The ideal ``laas-elbow`` joint (both pressures following their commands
through the preset's lag) under the single integral action on the pressure
difference, ``dP = k_I int (theta_d - theta) dt``, with ``P1 = P0 + dP`` and
``P2 = P0 - dP``. The same 0.2 rad step at three co-contraction pressures
``P0``: the controller brings the angle to the same place every time, while
the joint's stiffness ``S = -d tau / d theta`` (closed form; ``2 K2 (P0 - P_th)
+ G cos(theta_s - theta_g)`` at the symmetric angle ``theta_s``) grows with ``P0``. One gain for all three: a third of the
smallest Routh-Hurwitz bound on ``k_I`` (bar/(rad s)) over them. With one
gain the stiffer joint is the slower one: the loop's time constant is about
``S / (k_I B)``, ``B = d tau / d(dP)``.

Left: the angle (rad) against time (s); right: the stiffness (N m/rad) at the
step's target under the pressures that hold it, against ``P0`` (bar), the
three ``P0`` of the runs marked. Prints each run's
95 % time (s) and final error (mrad) and the stiffness there.

Run: ``python examples/joint_cocontraction.py [OUT_DIR]`` (the figure goes to
a temporary folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import mckibben as mk
from mckibben.analysis import step_metrics
from mckibben.analysis.joint_stability import ki_max_closed_form
from mckibben.experiments import joint as ej

BAR = 1e5  # Pa per bar
PRESET = "laas-elbow"
spec = ej.joint_preset(PRESET)
P0_BAR = [f * spec.p_max_bar for f in (0.3, 0.5, 0.7)]
low, high = ej.scenario(PRESET, (0.0,)).steps[0]  # a 0.2 rad step in the angles the joint holds, rad
plants = [ej.joint_twin(p0, preset=PRESET, pressure="lag") for p0 in P0_BAR]

# one gain for every P0: a third of the smallest closed-form bound (at the step's target)
k_bar = min(ki_max_closed_form(p, high) for p in plants) / BAR / 3.0
print(f"k_I = {k_bar:.2f} bar/(rad s)")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
stiffness = []
for p0, plant in zip(P0_BAR, plants):
    ctl = mk.IntegralController(k_i=plant.controller_gain(k_bar * BAR), lag=0.0)
    res = mk.simulate(plant, ctl, mk.Step(high, t0=0.5, x0=low), t_end=8.0, dt=1e-3)
    m = step_metrics(res)
    _, u = plant.equilibrium_start(high)
    s = float(plant.joint.stiffness(high, *plant.pressures(u)))
    stiffness.append(s)
    print(f"P0 = {p0:.1f} bar: t95 {m.t95_s:.2f} s, final error {(high - res.x[-1]) * 1e3:+.3f} mrad, "
          f"stiffness at {high:.3f} rad {s:.2f} N m/rad")
    ax1.plot(res.t, res.x, label=f"P0 = {p0:.1f} bar")
ax1.plot(res.t, res.x_ref, "k--", lw=0.8, label="theta_d")
ax1.set_xlabel("time (s)")
ax1.set_ylabel("angle theta (rad)")
ax1.set_title(f"{PRESET}, ideal joint: the same step at three P0")
ax1.legend(fontsize=8)

def holding_stiffness(p0_bar):
    """S (N m/rad) at the target under the pressures that hold it at P0 (bar); nan where a muscle is slack
    (below its threshold pressure) or clipped, or none can hold it."""
    plant = ej.joint_twin(p0_bar, preset=PRESET, pressure="lag")
    try:
        _, u = plant.equilibrium_start(high)
    except mk.ParameterError:
        return np.nan
    p1, p2 = plant.pressures(u)
    if not all(plant.joint.pressure_threshold < p < plant.p_max for p in (p1, p2)):
        return np.nan
    return float(plant.joint.stiffness(high, p1, p2))


p0_grid = np.linspace(0.1, 0.9, 41) * spec.p_max_bar
ax2.plot(p0_grid, [holding_stiffness(p) for p in p0_grid], "k-", label=f"closed form, held at {high:.3f} rad, both muscles pulling")
ax2.plot(P0_BAR, stiffness, "o", label=f"held at {high:.3f} rad (the runs)")
ax2.set_xlabel("co-contraction pressure P0 (bar)")
ax2.set_ylabel("joint stiffness S (N m/rad)")
ax2.set_title("co-contraction stiffens the joint")
ax2.legend(fontsize=8)
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig.savefig(out / "joint_cocontraction.png")
print("plot:", out / "joint_cocontraction.png")
