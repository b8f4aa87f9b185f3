"""
Calibrating the twin from its own logs
======================================

A rayon muscle rig lifting 5 kg whose six default calibration parameters (the
converter's lag in s, the supply orifice's sonic conductance in m^3/(s Pa),
the bladder's stiffness in N/m, the sleeve's static friction in N at 5 bar,
its kinetic-over-static ratio and the muscle's end-effect correction ``k``)
are not the preset's. Three logs of ordinary runs (a pressure staircase, 20 s
at 100 Hz) are recorded from it with the position's noise and the encoder's
quantisation, and the measured pressure's noise; the twin is fitted to two of
them from the preset's values (Tondu 2014, Eq. (1)-(6)) and judged on the
third, which it never saw.

Here the logs are synthesised by a twin with known parameters, so the fitted
values can be checked against the truth; with your own rig, record runs with
``mckibben run`` and call ``mckibben calibrate LOG... --out fitted.toml``.

Run: ``python examples/calibrate_from_logs.py [OUT_DIR]`` (the figure goes to a temporary folder when no
folder is given).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import mckibben.analysis.calibration as cal
from mckibben.models.mckibben import BAR

TRUTH = {"converter_lag": 0.07, "orifice_conductance": 3e-9, "bladder_stiffness": 900.0, "friction_fs": 22.0,
         "friction_fk_ratio": 3.0, "k": 1.1}
start = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"load": 5.0})  # the preset at 5 kg
truth = start.with_values(TRUTH)
rng = np.random.default_rng(7)


def recorded_run(seed):
    """A 20 s log of the true rig: 1 s vented, then ten random pressure levels (bar), held 2 s each."""
    t = np.arange(2000) * 0.01
    levels = np.random.default_rng(seed).uniform(0.8, 4.5, 10)
    p = np.where(t < 1.0, 0.0, levels[np.minimum((t / 2.0).astype(int), 9)]) * BAR
    cmd = p[:, None]
    blank = cal.CalibrationLog("blank", "muscle", t, cmd, np.zeros(t.size), np.zeros((t.size, 1)), "muscle-log")
    sim = cal.simulate_logs(truth, [blank])[0][0]
    x = np.round((sim["output"] + 2e-5 * rng.standard_normal(t.size)) / 6.3e-6) * 6.3e-6  # 20 um noise, encoder
    pm = sim["pressures"] + 300.0 * rng.standard_normal(sim["pressures"].shape)  # 300 Pa noise
    return cal.CalibrationLog(f"run {seed}", "muscle", t, cmd, x, pm, "muscle-log")


fit_logs, held_out = [recorded_run(1), recorded_run(2)], recorded_run(3)
fit = cal.calibrate(fit_logs, start, starts=1, baseline=False)
print(f"{fit.simulations} simulations in {fit.batch_calls} batch calls, {fit.time_s:.1f} s")
print(f"{'parameter':20s} {'start':>10s} {'fitted':>10s} {'95 % interval':>26s} {'true':>10s}")
for name in fit.free:
    lo, hi = fit.intervals[name]
    print(f"{name:20s} {fit.start_values[name]:10.4g} {fit.values[name]:10.5g} {lo:12.5g} to {hi:<11.5g} "
          f"{TRUTH[name]:10.4g}" + ("" if fit.pinned[name] else "  (not pinned)"))
for note in fit.notes:
    print("note:", note)

before = cal.validate(start, [held_out], baseline=None)
after = cal.validate(fit.spec, [held_out], baseline=None)
print(f"held-out rms: preset {before.pooled['rms_m'] * 1e3:.3f} mm, calibrated {after.pooled['rms_m'] * 1e3:.4f} mm")

tr, tr0 = after.traces[held_out.name], before.traces[held_out.name]
fig, (ax, axr) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, height_ratios=(2, 1))
ax.plot(tr["t_s"], tr["measured"] * 1e3, color="0.7", lw=3.0, label="measured (held out)")
ax.plot(tr0["t_s"], tr0["model"] * 1e3, color="C1", lw=0.9, ls="--", label="preset")
ax.plot(tr["t_s"], tr["model"] * 1e3, color="C0", lw=0.9, label="calibrated")
ax.set_ylabel("contraction x (mm)")
ax.set_title(f"held-out run: rms {before.pooled['rms_m'] * 1e3:.2f} mm (preset), "
             f"{after.pooled['rms_m'] * 1e3:.3f} mm (calibrated)", fontsize=9)
ax.legend(fontsize=8)
axr.plot(tr["t_s"], (tr["model"] - tr["measured"]) * 1e3, color="C0", lw=0.7)
axr.set_ylabel("calibrated - measured (mm)")
axr.set_xlabel("t (s)")
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
out.mkdir(parents=True, exist_ok=True)
fig.savefig(out / "calibrate_from_logs.png")
print("plot:", out / "calibrate_from_logs.png")
