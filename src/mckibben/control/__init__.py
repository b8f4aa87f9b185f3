"""Controllers and position references."""

from .integral import LAG_TARGETS, ControllerState, IntegralController
from .pressure import GAIN_READINGS, PressureController, paper_gain
from .reference import (
    ArrayReference,
    CallableReference,
    Sinusoid,
    Step,
    StepSequence,
    as_reference,
    parse_reference,
)

__all__ = [
    "IntegralController",
    "ControllerState",
    "LAG_TARGETS",
    "PressureController",
    "paper_gain",
    "GAIN_READINGS",
    "Step",
    "StepSequence",
    "Sinusoid",
    "ArrayReference",
    "CallableReference",
    "as_reference",
    "parse_reference",
]
