"""Analysis: step metrics, stability bounds (Section 2.3), identification from data (Section 3.1)."""

from . import identification
from .identification import DataError, FrictionFit, StaticFit, fit_friction, fit_static, read_columns
from .metrics import SETTLING_BAND, StepMetrics, step_metrics
from .simbound import SettlingCriterion, SettlingRun, SimulatedBound, ki_max_simulated, settles
from .stability import (
    Linearisation,
    OptionalDependencyError,
    cubic_routh_hurwitz,
    equilibrium_activation,
    ki_lim_eq18,
    ki_lim_eq22,
    ki_max_eq17,
    ki_max_eq21,
    ki_max_linear,
    linearise,
    paper_equilibrium_activation,
    paper_polynomial,
    rhp_root_count,
    routh_array,
    routh_hurwitz,
)

__all__ = [
    "identification",
    "DataError",
    "FrictionFit",
    "StaticFit",
    "fit_friction",
    "fit_static",
    "read_columns",
    "StepMetrics",
    "step_metrics",
    "SETTLING_BAND",
    "Linearisation",
    "OptionalDependencyError",
    "linearise",
    "ki_max_linear",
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
]
