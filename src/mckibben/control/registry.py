"""The controllers by name: one line each, imported only when asked for.

A new controller is one module of ``mckibben.control`` (a frozen dataclass
following :mod:`mckibben.control.base`) plus one line in
:data:`CONTROLLERS`; the CLI (``--controller NAME``), the simulator, the
batch and the stability analysis find it here. Each class may carry
``OPTIONS``, a mapping of CLI flag names to ``(field, help with unit)``,
from which a command line builds its flags.
"""

from __future__ import annotations

import dataclasses
import importlib

from .._validate import validate_choice
from ..errors import ParameterError

__all__ = ["CONTROLLERS", "controller_names", "controller_class", "make_controller"]

CONTROLLERS: dict[str, str] = {
    "integral": "mckibben.control.integral:IntegralController",
    "pi": "mckibben.control.pid:PIController",
    "pid": "mckibben.control.pid:PIDController",
    "smc": "mckibben.control.smc:SlidingModeController",
    "policy": "mckibben.control.policy:PolicyController",
}
"""Registry name -> ``"module:Class"`` (imported lazily)."""


def controller_names() -> tuple[str, ...]:
    """The registered controller names, in registry order."""
    return tuple(CONTROLLERS)


def controller_class(name: str) -> type:
    """The controller class registered as ``name`` (imported on first use)."""
    validate_choice("name", name, controller_names())
    module, _, attr = CONTROLLERS[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def make_controller(name: str, **params):
    """The controller ``name`` built from keyword ``params`` (its dataclass fields, SI units).

    Unknown or missing parameters raise :class:`~mckibben.errors.ParameterError`
    naming the allowed fields; values are validated by the class itself.
    """
    cls = controller_class(name)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    allowed = [f.name for f in fields]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ParameterError(
            f"`params` of controller {name!r} must be among {', '.join(allowed)}; got {', '.join(unknown)}"
        )
    missing = [
        f.name
        for f in fields
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.name not in params
    ]
    if missing:
        raise ParameterError(f"`params` of controller {name!r} must include {', '.join(missing)}; got none for them")
    return cls(**params)
