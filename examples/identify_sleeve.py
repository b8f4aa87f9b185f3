"""
Identifying the sleeve friction and the static model
====================================================

Fit the sleeve friction law (Tondu 2014, Eq. (6), Section 3.1) to a dragging
record (time in s, position in m, force in N), then the Tondu-Lopez static
model (``r0`` in m, ``alpha0`` in degrees, ``k``) to isobaric force curves,
first with every parameter free and then with ``r0`` measured.

Here the data are synthesised by the twin's models with realistic noise; with
your own rig, write the same columns to CSV and call the same functions (or
``mckibben identify friction|static FILE.csv``).

Run: ``python examples/identify_sleeve.py [OUT_DIR]`` (the figure goes to a
temporary folder when no folder is given).
"""

import sys
import tempfile
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from mckibben.analysis import fit_friction, fit_static
from mckibben.analysis.identification import IdentificationWarning
from mckibben.experiments import identification as ei

rec = ei.synth_friction_record()  # 40 kg support dragged at 10 speeds, 2 N load-cell noise
fit = fit_friction(rec.t, rec.x, rec.force_N)
print(f"F_s = {fit.fs_N:.1f} N (true {rec.truth.f_s:g}), F_k = {fit.fk_N:.1f} N (true {rec.truth.f_k:g}), "
      f"v_k = {fit.vk_mps:.3f} m/s (true {rec.truth.v_k:g}), from {len(fit.segments)} segments")

data = ei.synth_static_data(force_noise_N=3.0)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always", IdentificationWarning)
    free = fit_static(data.pressure_bar, data.contraction, data.force_N, length_m=0.36)
print(f"all free: r0 = {free.r0_m * 1e3:.2f} mm, alpha0 = {free.alpha0_deg:.2f} deg, k = {free.k:.3f} "
      f"({len(caught)} warnings, corr(r0, alpha0) = {free.correlation[('r0_m', 'alpha0_deg')]:+.4f})")
fixed = fit_static(data.pressure_bar, data.contraction, data.force_N, length_m=0.36, fix={"r0_m": 0.008})
print(f"r0 measured (8 mm): alpha0 = {fixed.alpha0_deg:.2f} deg (true 23), k = {fixed.k:.3f} (true 1.15)")

fig, (ax_f, ax_s) = plt.subplots(1, 2, figsize=(10, 4))
speeds = np.array([seg.speed for seg in fit.segments])
ax_f.plot(speeds, [seg.force for seg in fit.segments], "o", label="segment means")
grid = np.linspace(0.0, speeds.max(), 200)
ax_f.plot(grid, fit.force(grid), label="fitted Eq. (6)")
ax_f.set_xlabel("speed (m/s)")
ax_f.set_ylabel("friction force (N)")
ax_f.legend()
ax_s.plot(data.contraction, data.force_N, ".", label="data (1 to 5 bar)")
ax_s.plot(data.contraction, fixed.force(data.pressure_bar, data.contraction), "x", ms=4,
          label="fit, r0 fixed")
ax_s.set_xlabel("contraction ratio")
ax_s.set_ylabel("force (N)")
ax_s.legend()
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
fig.savefig(out / "identify_sleeve.png")
print("plot:", out / "identify_sleeve.png")
