"""The paper's scenarios; each returns data (results and metrics), never plots."""

from . import identification, section3, stability, sweep, twin
from .fig1 import SECTION22, Curve, Figure1Panel, fig1a, fig1b, fig1c, fig1d, figure1
from .stability import (
    BoundRow,
    Section23Numbers,
    StabilityMap,
    bound_table,
    near_paper_bound,
    section23_numbers,
    stability_map,
)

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
    "BoundRow",
    "Section23Numbers",
    "StabilityMap",
    "bound_table",
    "near_paper_bound",
    "section23_numbers",
    "stability_map",
]
