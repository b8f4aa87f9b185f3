"""Calibration of the twin (a muscle on its rig, or the antagonistic joint) from recorded runs.

:func:`calibrate` fits named parameters of a model file to logs by
simulation-based least squares; :func:`validate` judges the result on logs it
did not see, beside a linear black-box baseline
(:mod:`mckibben.analysis.baseline`). See :mod:`.logs` for the logs it reads,
:mod:`.parameters` for the names, :mod:`.fit` for the method.

References
----------
Tondu 2014, Eq. (1)-(6), Sections 3-4.
"""

from .fit import Calibration, calibrate, commands_of, simulate_logs
from .logs import LAYOUTS, CalibrationLog, log_from_columns, noise_level, read_csv_log
from .parameters import (DEFAULT_FREE, PARAMETERS, ModelSpec, Parameter, check_calibration, check_free,
                         parameter_names)
from .validate import Validation, baseline_of, validate

__all__ = ["Calibration", "calibrate", "commands_of", "simulate_logs", "LAYOUTS", "CalibrationLog",
           "log_from_columns", "noise_level", "read_csv_log", "DEFAULT_FREE", "PARAMETERS", "ModelSpec",
           "Parameter", "check_calibration", "check_free", "parameter_names", "Validation", "baseline_of", "validate"]
