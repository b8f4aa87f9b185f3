"""The paper's scenarios; each returns data (results and metrics), never plots."""

from .fig1 import SECTION22, Curve, Figure1Panel, fig1a, fig1b, fig1c, fig1d, figure1

__all__ = ["SECTION22", "Curve", "Figure1Panel", "fig1a", "fig1b", "fig1c", "fig1d", "figure1"]
