"""Simulation engines: event-driven hybrid (default), Moreau-Jean time-stepping, and the batch engine."""

from .batch import METRICS, BatchResult, simulate_batch
from .check import check_plant
from .replay import ReplayResult, ReplayRun, replay_batch
from .sensing import Sensor
from .stepper import PlantStepper
from .vector import VectorPlant
from .engine import (
    DEFAULT_DT,
    METHODS,
    MODE_NAMES,
    SimulationResult,
    SimulationWarning,
    simulate,
)

__all__ = ["check_plant", "Sensor", "PlantStepper", "VectorPlant", "ReplayRun", "ReplayResult", "replay_batch", "simulate_batch", "BatchResult", "METRICS", "simulate", "SimulationResult", "SimulationWarning", "METHODS", "MODE_NAMES", "DEFAULT_DT"]
