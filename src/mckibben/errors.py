"""Exceptions raised by mckibben.

Every exception derives from :class:`MckibbenError`; each subclass also
inherits the builtin it resembles, so ``except ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["MckibbenError", "ParameterError", "SimulationError"]


class MckibbenError(Exception):
    """Base class of every error raised on purpose by this library."""


class ParameterError(MckibbenError, ValueError):
    """An argument is outside the range the model or the solver accepts."""


class SimulationError(MckibbenError, RuntimeError):
    """A simulation could not be carried out (e.g. the state diverged)."""
