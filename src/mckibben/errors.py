"""Every exception and warning class of mckibben, in one place.

Every exception derives from :class:`MckibbenError`; each class also
inherits the builtin it resembles, so ``except ValueError`` (or
``except RuntimeError``, ``except ImportError``) keeps working. The two
warning classes derive from :class:`MckibbenError` as well, so where a caller
turns warnings into errors (``warnings.simplefilter("error", SimulationWarning)``)
one ``except MckibbenError`` still catches everything the library raises.

The tree::

    MckibbenError (Exception)
    ├── ParameterError (ValueError)        an argument outside what is accepted
    │   ├── DataError                      a data file or array that cannot be used
    │   └── PresetError                    a malformed or impossible muscle/rig file
    ├── LogError (ValueError)              a run log that cannot be read
    ├── RigError (RuntimeError)            a rig that cannot be used
    ├── SimulationError (RuntimeError)     a run that cannot give a trustworthy result
    ├── OptionalDependencyError (ImportError)
    ├── OutputError (OSError)              an output path that cannot be written
    ├── ProtocolError (AssertionError)     a plug-in that breaks its protocol (check_controller)
    ├── SimulationWarning (RuntimeWarning) a result that needs care
    ├── IdentificationWarning (UserWarning) a fit whose parameters are poorly determined
    ├── AliasingWarning (UserWarning)      a reference faster than its sampling
    └── DisplayWarning (UserWarning)       a window asked for on a machine without a display

    SweepInterrupted (KeyboardInterrupt)   Ctrl-C in a sweep: not an error, so outside the
                                           tree (``except Exception`` must not swallow it)

The modules that raise them re-export them under their old names
(``from mckibben.rig import RigError`` keeps working).
"""

from __future__ import annotations

__all__ = [
    "MckibbenError",
    "ParameterError",
    "DataError",
    "PresetError",
    "LogError",
    "RigError",
    "SimulationError",
    "OptionalDependencyError",
    "SimulationWarning",
    "IdentificationWarning",
    "OutputError",
    "AliasingWarning",
    "DisplayWarning",
    "ProtocolError",
    "SweepInterrupted",
]


class MckibbenError(Exception):
    """Base class of every error and warning raised on purpose by this library."""


class ParameterError(MckibbenError, ValueError):
    """An argument is outside the range the model or the solver accepts."""


class DataError(ParameterError):
    """A data file or array cannot be used (missing column, non-numeric, too short, ...)."""


class PresetError(ParameterError):
    """A muscle or rig file is malformed or physically impossible."""


class LogError(MckibbenError, ValueError):
    """A run log file cannot be read."""


class RigError(MckibbenError, RuntimeError):
    """The rig cannot be used: not open, connection lost, device error."""


class SimulationError(MckibbenError, RuntimeError):
    """A run cannot give a trustworthy result (the ODE solver gave up, a sweep's chunks miss runs).

    Divergence of the closed loop is *not* an error: it is a result (an
    unstable gain), reported by :class:`SimulationWarning` and
    ``SimulationResult.diverged_at``.
    """


class OptionalDependencyError(MckibbenError, ImportError):
    """A feature needs an optional package that is not installed; the message names the extra."""


class SimulationWarning(MckibbenError, RuntimeWarning):
    """A simulation finished but its result needs care (divergence, event storm)."""


class IdentificationWarning(MckibbenError, UserWarning):
    """A fit converged but its parameters are poorly determined."""


class OutputError(MckibbenError, OSError):
    """An output path cannot be used: a folder where a file is wanted, a file where a folder is, unwritable."""


class AliasingWarning(MckibbenError, UserWarning):
    """A reference changes faster than the output or the controller samples it."""


class DisplayWarning(MckibbenError, UserWarning):
    """A picture was asked for a screen this machine does not have (``render_mode="human"`` headless)."""


class ProtocolError(MckibbenError, AssertionError):
    """A plug-in (controller, plant, friction law) breaks the protocol it claims to follow.

    Raised by the conformance checks such as
    :func:`mckibben.control.check_controller`; the message names the class
    and the rule it broke. An :class:`AssertionError`, as the verdict of a
    check (Gymnasium's ``check_env`` and :func:`mckibben.rig.check_rig` raise
    that builtin too), so ``except AssertionError`` keeps working.
    """


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; the message says how many chunks were saved and how to resume.

    A :class:`KeyboardInterrupt`, not a :class:`MckibbenError`: an interrupt
    must travel past ``except Exception`` handlers.
    """
