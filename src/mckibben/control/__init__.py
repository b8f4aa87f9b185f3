"""Controllers and position references."""

from .integral import LAG_TARGETS, ControllerState, IntegralController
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
    "Step",
    "StepSequence",
    "Sinusoid",
    "ArrayReference",
    "CallableReference",
    "as_reference",
    "parse_reference",
]
