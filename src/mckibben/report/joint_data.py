"""The real-data figure of the antagonistic joint: the LAAS elbow's settled angles against the static model.

References
----------
Tondu 2014, Section 4; data: gkharish/pneumaticarm_dentification (LAAS-CNRS), see experiments.joint_data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .figures import PaperFigure, _note, _save_with_data, _stack, _subplots

__all__ = ["STATIC_MAP_FIGURE", "figure_static_map"]

STATIC_MAP_FIGURE = PaperFigure(
    "joint_static_map", "", "LAAS elbow: settled angles, up and down branches, against the static model"
)
"""The figure :func:`figure_static_map` draws (not a figure of the paper)."""

_PANELS = (("difference", "P1 - P2 (bar), P1 + P2 held"), ("p0", "P0 = (P1 + P2) / 2 (bar), P1 - P2 held"))
_MARKERS = {"up": ("^", "measured, way up"), "down": ("v", "measured, way back")}


def _check(points, model_points) -> None:
    need = {"file", "driver", "x_bar", "p1_bar", "p2_bar", "theta_rad"}
    for name, table in (("points", points), ("model_points", model_points)):
        if not isinstance(table, dict) or not need <= set(table):
            raise ParameterError(f"`{name}` must be a table (dict of arrays) with columns {', '.join(sorted(need))}"
                                 f" (experiments.joint_data); got {type(table).__name__}")
    if "branch" not in points:
        raise ParameterError("`points` must have a `branch` column (experiments.joint_data.settled_points)")


def _panel(ax, points, model_points, driver: str, label: str) -> list[dict]:
    parts = []
    for name in dict.fromkeys(model_points["file"][model_points["driver"] == driver]):
        sel = model_points["file"] == name
        line, = ax.plot(model_points["x_bar"][sel], model_points["theta_rad"][sel], lw=1.0, alpha=0.8)
        parts.append(_rows(model_points, sel, "model"))
        for branch, (marker, text) in _MARKERS.items():
            got = (points["file"] == name) & (points["branch"] == branch)
            ax.plot(points["x_bar"][got], points["theta_rad"][got], marker, color=line.get_color(), ms=6,
                    mfc="none" if branch == "down" else line.get_color(), ls="none")
            parts.append(_rows(points, got, f"measured_{branch}"))
    ax.set_xlabel(label)
    ax.set_ylabel("theta (rad, the logs' frame)")
    ax.grid(alpha=0.3)
    return parts


def _rows(table, sel, series: str) -> dict:
    cols = ("file", "x_bar", "p1_bar", "p2_bar", "theta_rad")
    out = {"series": np.full(int(np.count_nonzero(sel)), series)}
    out.update({c: np.asarray(table[c])[sel] for c in cols})
    return out


def figure_static_map(points, model_points, path, *, note: str = "") -> Path:
    """Settled angles (rad) of the logs, up and down branches, against the model's equilibrium; PNG and CSV.

    Parameters
    ----------
    points : dict of arrays
        Measured plateaus (``experiments.joint_data.settled_points`` / ``compare_static(...).points``).
    model_points : dict of arrays
        The model along the same pressure paths (``experiments.joint_data.model_paths``), rad.
    path : path-like
        The PNG; the data drawn go beside it as CSV (columns ``series``, ``file``, ``x_bar``, ``p1_bar``,
        ``p2_bar``, ``theta_rad``).
    note : str
        A line under the axes (e.g. the rms errors and the hysteresis).

    References
    ----------
    Tondu 2014, Section 4.
    """
    _check(points, model_points)
    fig, axes = _subplots(1, 2, figsize=(11, 4.6))
    parts = []
    for ax, (driver, label) in zip(axes, _PANELS):
        parts += _panel(ax, points, model_points, driver, label)
    for marker, text in _MARKERS.values():
        axes[0].plot([], [], marker, color="k", mfc="none" if "back" in text else "k", ls="none", label=text)
    axes[0].plot([], [], "-", color="k", label="model equilibrium")
    axes[0].legend(fontsize=8, loc="upper left")
    axes[0].set_title("pressure steps (simwithinitpres*)", fontsize=10)
    axes[1].set_title("compliance tests (compliancetest*)", fontsize=10)
    fig.suptitle(STATIC_MAP_FIGURE.title, fontsize=11)
    _note(fig, note)
    parts = [p for p in parts if p["series"].size]
    if not parts:
        raise ParameterError("`points` and `model_points` have nothing to draw")
    return _save_with_data(fig, _stack(parts), path)
