"""Analysis of closed-loop runs: metrics (stability and identification follow)."""

from .metrics import SETTLING_BAND, StepMetrics, step_metrics

__all__ = ["StepMetrics", "step_metrics", "SETTLING_BAND"]
