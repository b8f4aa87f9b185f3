"""Figures of a calibration: measured against simulated per log, the residuals, and the linear baseline.

References
----------
Tondu 2014, Eq. (1)-(6); see :mod:`mckibben.analysis.calibration`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..errors import ParameterError
from .figures import _save_with_data, _stack

__all__ = ["figure_validation"]


def _log_rows(name: str, tr: dict) -> dict:
    n = tr["t_s"].size
    base = tr.get("baseline", np.full(n, np.nan))
    return {"log": np.full(n, name), "t_s": tr["t_s"], "measured": tr["measured"], "model": tr["model"],
            "baseline": base}


def figure_validation(validation, path, *, title: str = "") -> Path:
    """Measured and simulated output of every log (and the linear baseline's, where known) above the
    residuals; PNG at ``path`` and the drawn data as CSV beside it (same stem).

    Parameters
    ----------
    validation : Validation
        From :func:`mckibben.analysis.calibration.validate` (its ``traces``).
    path : path
        The PNG to write.
    title : str
        The figure's title.

    References
    ----------
    Tondu 2014, Eq. (1)-(6).
    """
    traces = getattr(validation, "traces", None)
    if not isinstance(traces, dict) or not traces:
        raise ParameterError(f"`validation` must be a Validation with traces; got {type(validation).__name__}")
    names = list(traces)
    fig = Figure(figsize=(11.0, 2.6 * len(names) + 0.6))
    axes = fig.subplots(len(names), 2, squeeze=False, width_ratios=(3, 1.3))
    unit = validation.unit
    rms = {r["log"]: r for r in validation.logs}
    for (ax, axr), name in zip(axes, names):
        tr = traces[name]
        ax.plot(tr["t_s"], tr["measured"], color="0.2", lw=0.9, label="measured")
        ax.plot(tr["t_s"], tr["model"], color="C0", lw=0.9, label="calibrated model")
        if "baseline" in tr:
            ax.plot(tr["t_s"], tr["baseline"], color="C1", lw=0.8, ls="--", label="linear baseline")
        r = rms[name]
        extra = (f"; baseline {r['baseline'][f'rms_{unit}']:.3g}" if "baseline" in r else "")
        ax.set_title(f"{name}: rms {r[f'rms_{unit}']:.3g} {unit}{extra}", fontsize=9)
        ax.set_ylabel(unit)
        axr.plot(tr["t_s"], tr["model"] - tr["measured"], color="C0", lw=0.7, label="model")
        if "baseline" in tr:
            axr.plot(tr["t_s"], tr["baseline"] - tr["measured"], color="C1", lw=0.6, ls="--", label="baseline")
        axr.axhline(0.0, color="0.5", lw=0.5)
        axr.set_title("simulated - measured", fontsize=9)
    axes[0][0].legend(fontsize=8, loc="best")
    axes[-1][0].set_xlabel("t (s)")
    axes[-1][1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save_with_data(fig, _stack([_log_rows(n, traces[n]) for n in names]), path)
