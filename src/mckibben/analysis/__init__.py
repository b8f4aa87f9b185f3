"""Analysis: step metrics, stability bounds (Section 2.3), identification from data (Section 3.1), calibration of
the twin from recorded runs, hunting, performance measures (integrated and tracking error, recovery, air
consumption).

Its public names are imported on first use, so that reading the step metrics does not
load scipy (identification, stability) and the engine (the simulated bound).
"""

from .._lazy import lazy_attributes

_LAZY = {
    "baseline": ".", "calibration": ".", "hunting": ".", "identification": ".", "joint_stability": ".",
    "metrics": ".", "performance": ".", "simbound": ".", "stability": ".",
    "BaselineData": ".baseline", "LinearBaseline": ".baseline", "fit_baseline": ".baseline",
    "DataError": ".identification", "FrictionFit": ".identification", "StaticFit": ".identification",
    "fit_friction": ".identification", "fit_static": ".identification", "read_columns": ".identification",
    "SETTLING_BAND": ".metrics", "RunSegments": ".metrics", "SegmentMetrics": ".metrics",
    "SegmentSummary": ".metrics", "StepMetrics": ".metrics", "segment_metrics": ".metrics",
    "step_metrics": ".metrics",
    "Hunting": ".hunting", "detect_hunting": ".hunting", "hunting_cycles": ".hunting",
    "segment_iae": ".performance", "iae": ".performance", "tracking_error": ".performance",
    "recovery": ".performance", "half_wave_extrema": ".performance", "air_mass": ".performance",
    "exhausted_air": ".performance",
    "SettlingCriterion": ".simbound", "SettlingRun": ".simbound", "SimulatedBound": ".simbound",
    "ki_max_simulated": ".simbound", "settles": ".simbound",
    "Linearisation": ".stability", "OptionalDependencyError": ".stability", "cubic_routh_hurwitz": ".stability",
    "equilibrium_activation": ".stability", "ki_lim_eq18": ".stability", "ki_lim_eq22": ".stability",
    "ki_max_eq17": ".stability", "ki_max_eq21": ".stability", "ki_max_linear": ".stability",
    "gain_max_linear": ".stability", "stability_margins": ".stability",
    "linearise": ".stability", "paper_equilibrium_activation": ".stability", "paper_polynomial": ".stability",
    "rhp_root_count": ".stability", "routh_array": ".stability", "routh_hurwitz": ".stability",
}
"""Public names, each imported on first use as ``from WHERE import NAME`` (``"."``: a module of this package)."""

__all__ = [
    "baseline",
    "BaselineData",
    "LinearBaseline",
    "fit_baseline",
    "calibration",
    "hunting",
    "performance",
    "identification",
    "joint_stability",
    "DataError",
    "FrictionFit",
    "StaticFit",
    "fit_friction",
    "fit_static",
    "read_columns",
    "StepMetrics",
    "step_metrics",
    "SegmentMetrics",
    "SegmentSummary",
    "RunSegments",
    "segment_metrics",
    "SETTLING_BAND",
    "Linearisation",
    "OptionalDependencyError",
    "linearise",
    "ki_max_linear",
    "gain_max_linear",
    "stability_margins",
    "equilibrium_activation",
    "paper_equilibrium_activation",
    "paper_polynomial",
    "routh_array",
    "routh_hurwitz",
    "cubic_routh_hurwitz",
    "rhp_root_count",
    "ki_max_eq17",
    "ki_lim_eq18",
    "ki_max_eq21",
    "ki_lim_eq22",
    "SettlingCriterion",
    "SettlingRun",
    "SimulatedBound",
    "ki_max_simulated",
    "settles",
    "Hunting",
    "detect_hunting",
    "hunting_cycles",
    "segment_iae",
    "iae",
    "tracking_error",
    "recovery",
    "half_wave_extrema",
    "air_mass",
    "exhausted_air",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__, globals())
