"""Identify the sleeve friction law (Eq. 6) and the static model from logged data.

Here the data are synthesised by the twin's models with realistic noise; with
your own rig, write the same columns to CSV and call the same functions (or
`mckibben identify friction|static FILE.csv`).

Run: python examples/identify_sleeve.py
"""

import warnings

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
