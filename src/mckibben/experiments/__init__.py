"""The paper's scenarios; each returns data (results and metrics), never plots.

Its public names are imported on first use: a command that runs one scenario loads only
what that scenario needs.
"""

from .._lazy import lazy_attributes

_LAZY = {
    "fig1": ".", "identification": ".", "section3": ".", "stability": ".", "sweep": ".", "twin": ".",
    "joint": ".", "joint_data": ".", "compare": ".", "offline_tune": ".", "paper_targets": ".", "calibration_data": ".",
    "SECTION22": ".fig1", "Curve": ".fig1", "Figure1Panel": ".fig1", "fig1a": ".fig1", "fig1b": ".fig1",
    "fig1c": ".fig1", "fig1d": ".fig1", "figure1": ".fig1",
    "BoundRow": ".stability", "Section23Numbers": ".stability", "StabilityMap": ".stability",
    "bound_table": ".stability", "near_paper_bound": ".stability", "section23_numbers": ".stability",
    "stability_map": ".stability",
}
"""Public names, each imported on first use as ``from WHERE import NAME`` (``"."``: a module of this package)."""

__all__ = [
    "SECTION22",
    "Curve",
    "Figure1Panel",
    "fig1a",
    "fig1b",
    "fig1c",
    "fig1d",
    "figure1",
    "stability",
    "twin",
    "section3",
    "sweep",
    "identification",
    "joint",
    "joint_data",
    "compare",
    "offline_tune",
    "paper_targets",
    "calibration_data",
    "BoundRow",
    "Section23Numbers",
    "StabilityMap",
    "bound_table",
    "near_paper_bound",
    "section23_numbers",
    "stability_map",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__, globals())
