"""Figures and reports drawn from experiment data."""

from . import compare
from .compare import compare_lines, verdict, write_compare
from .figures import plot_panel, plot_result
from .reproduce import reproduce

__all__ = ["plot_panel", "plot_result", "reproduce", "compare", "write_compare", "compare_lines", "verdict"]
