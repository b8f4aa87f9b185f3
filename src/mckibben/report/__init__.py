"""Figures and reports drawn from experiment data."""

from .figures import plot_panel, plot_result
from .reproduce import reproduce

__all__ = ["plot_panel", "plot_result", "reproduce"]
