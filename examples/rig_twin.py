"""The rayon prototype on the rig twin: one gain, four loads (Section 3.2, Fig. 6).

Run: python examples/rig_twin.py
"""

import mckibben as mk
from mckibben.analysis import step_metrics

rig = mk.load_preset("rayon")  # Table 1 geometry + rig parts, see models/presets/rayon.toml
m = rig.muscle
print(f"F_max at 5 bar: {m.f_max(5e5) / 10:.1f} daN, max contraction {m.eps_max:.3f}")

ctl = rig.controller()  # P = k_I * int(x_d - x) dt in bar, k_I tuned once at 1 kg
ref = mk.StepSequence((0.0, 8.0), (0.02, 0.09))  # hold 2 cm, then step to 9 cm
for load in (1.0, 5.0, 10.0, 15.0):
    res = mk.simulate(rig.plant(load), ctl, ref, t_end=20.0)
    met = step_metrics(res, x_target=0.09, x_start=0.02, t_step=8.0)
    p_end = res.extras["p_muscle_bar"][-1]
    print(f"{load:5.1f} kg: t95 {met.t95_s:.2f} s, overshoot {met.overshoot_pct:.2f} %, "
          f"error {met.steady_state_error_m * 1e3:+.3f} mm, final pressure {p_end:.2f} bar")
