"""Quick start: the textile-friction closed loop of Fig. 1d, with metrics and a plot.

Run:  MPLBACKEND=Agg python examples/quickstart.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import mckibben as mk
from mckibben.analysis import step_metrics
from mckibben.report import plot_result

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
print("plot:", plot_result(result, out / "quickstart.png", title="textile friction, k_I = 10"))
print("csv: ", result.to_csv(out / "quickstart.csv"))
