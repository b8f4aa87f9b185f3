"""
Quick start: a step under textile friction
==========================================

The textile-friction closed loop of Fig. 1d (Tondu 2014, Eqs. (3), (6), (7)):
a 7 cm step with ``k_I = 10`` 1/(m s) and the paper's 0.05 s lag, its step
metrics, a CSV of the run and a plot of ``x`` (m) and ``u``.

Run:  ``MPLBACKEND=Agg python examples/quickstart.py [OUT_DIR]`` (files go to a
temporary folder when no folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import mckibben as mk
from mckibben.analysis import step_metrics

plant = mk.MusclePlant.from_ratios(friction="textile", load_ratio=0.1, mass_ratio=0.05)
controller = mk.IntegralController(k_i=10.0, lag=0.05)  # 1/(m s), s
result = mk.simulate(plant, controller, mk.Step(0.07), t_end=10.0)

m = step_metrics(result, x_target=0.07)
print(f"final x            {m.final_x_m * 100:.3f} cm")
print(f"overshoot          {m.overshoot_pct:.2f} %")
print(f"95 % response time {m.t95_s:.3f} s")
print(f"steady-state error {m.steady_state_error_m * 1e3:.3f} mm")
print(f"stick-slip events  {m.stick_slip_transitions}")
assert m.settled and abs(m.steady_state_error_m) < 2e-4

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig, (ax_x, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), height_ratios=(3, 1.4))
ax_x.plot(result.t, result.x * 100, label="x")
ax_x.plot(result.t, result.x_ref * 100, "k--", lw=0.8, label="x_d")
ax_x.set_ylabel("contraction (cm)")
ax_x.set_title("textile friction, k_I = 10 1/(m s)")
ax_x.legend(loc="lower right")
ax_u.plot(result.t, result.u, color="C3")
ax_u.set_ylabel("u")
ax_u.set_xlabel("time (s)")
fig.tight_layout()
fig.savefig(out / "quickstart.png")
print("plot:", out / "quickstart.png")
print("csv: ", result.to_csv(out / "quickstart.csv"))
