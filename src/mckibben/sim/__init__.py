"""Simulation engines: event-driven hybrid (default) and Moreau-Jean time-stepping."""

from .engine import (
    DEFAULT_DT,
    METHODS,
    MODE_NAMES,
    SimulationResult,
    SimulationWarning,
    simulate,
)

__all__ = ["simulate", "SimulationResult", "SimulationWarning", "METHODS", "MODE_NAMES", "DEFAULT_DT"]
