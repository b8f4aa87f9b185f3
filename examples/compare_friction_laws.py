"""The same step under each damping law, and the stick-slip hunting of a light load.

Run:  python examples/compare_friction_laws.py
"""

import mckibben as mk
from mckibben.analysis import step_metrics

controller = mk.IntegralController(k_i=10.0)
print(f"{'law':8s} {'r_M':>5s} {'final x (cm)':>13s} {'overshoot %':>12s} {'t95 (s)':>8s} "
      f"{'stick-slip':>10s} {'limit':>6s}")
for friction in ("none", "viscous", "textile", "coulomb"):
    for load_ratio in (0.01, 0.1):
        plant = mk.MusclePlant.from_ratios(friction=friction, load_ratio=load_ratio)
        res = mk.simulate(plant, controller, mk.Step(0.07), t_end=20.0)
        m = step_metrics(res, x_target=0.07)
        t95 = f"{m.t95_s:8.2f}" if m.t95_s is not None else "   never"
        print(f"{friction:8s} {load_ratio:5.2f} {m.final_x_m * 100:13.3f} {m.overshoot_pct:12.2f} "
              f"{t95} {m.stick_slip_transitions:10d} {str(m.limit_contact):>6s}")
