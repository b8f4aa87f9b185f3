"""Controllers and position references.

Every controller follows :mod:`mckibben.control.base` and is listed in
:mod:`mckibben.control.registry`. The public names load on first use
(importing ``mckibben.control.registry`` does not compile any law).
"""

from .._lazy import lazy_attributes

_LAZY = {
    "IntegralController": ".integral", "ControllerState": ".integral", "LAG_TARGETS": ".integral",
    "PIController": ".pid", "PIDController": ".pid", "SlidingModeController": ".smc",
    "CONTROLLERS": ".registry", "controller_names": ".registry", "controller_class": ".registry",
    "make_controller": ".registry", "check_controller": ".check", "Controller": ".base",
    "PressureController": ".pressure", "paper_gain": ".pressure", "GAIN_READINGS": ".pressure",
    "Step": ".reference", "StepSequence": ".reference", "Sinusoid": ".reference",
    "ArrayReference": ".reference", "CallableReference": ".reference", "as_reference": ".reference",
    "parse_reference": ".reference",
    "cocontraction": ".", "CoContraction": ".cocontraction",
    "PolicyController": ".policy", "Policy": ".policy", "save_policy": ".policy", "load_policy": ".policy",
}
"""Public names imported on first use, as ``from WHERE import NAME``."""

__all__ = list(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__, globals())
