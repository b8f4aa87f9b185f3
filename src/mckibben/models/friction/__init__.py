"""Damping and friction laws of the muscle: a registry of modules, one law each.

Each law is one module of this package (its frozen SI dataclass, its layouts
and its compiled functions: see :mod:`~mckibben.models.friction.base` for the
protocol) and one line of :data:`FRICTION_LAWS`. Everything that takes a law
by name (``MusclePlant.from_ratios(friction=NAME)``, ``--friction NAME``, a
TOML ``[friction] law = "NAME"``) goes through this registry::

    make_friction("textile", f_s=100.0, f_k=700.0, v_k=0.15)   # SI parameters
    from_ratios("lugre", 1000.0, fs_ratio=0.1)                # F_max in N, Eq. (4) ratios

The laws: ``none`` (0 N), ``viscous`` (Eq. (5)), ``textile`` (Eq. (6), with
stiction), ``coulomb`` (Eq. (6) with ``F_k = F_s``) and ``lugre`` (a bristle
state; Canudas de Wit et al. 1995).

References
----------
Tondu 2014, Eq. (5), (6).
"""

from __future__ import annotations

import importlib
import inspect
from types import ModuleType
from typing import Union

from ..._validate import validate_choice
from ...errors import ParameterError
from .base import check_friction
from .coulomb import CoulombFriction
from .lugre import LuGreFriction
from .none import NoDamping
from .textile import TextileFriction
from .viscous import ViscousDamping

__all__ = [
    "FRICTION_LAWS",
    "friction_names",
    "friction_module",
    "friction_class",
    "friction_ratios",
    "make_friction",
    "from_ratios",
    "check_friction",
    "NoDamping",
    "ViscousDamping",
    "TextileFriction",
    "CoulombFriction",
    "LuGreFriction",
    "DampingLaw",
    "DAMPING_LAWS",
    "scale_forces",
]

FRICTION_LAWS = {
    "none": "mckibben.models.friction.none",
    "viscous": "mckibben.models.friction.viscous",
    "textile": "mckibben.models.friction.textile",
    "coulomb": "mckibben.models.friction.coulomb",
    "lugre": "mckibben.models.friction.lugre",
}
"""Registry: law name -> the module that defines it (one line per law)."""


def friction_names() -> tuple[str, ...]:
    """The registered law names, in registry order."""
    return tuple(FRICTION_LAWS)


def friction_module(name: str) -> ModuleType:
    """The module of the law ``name`` (its dataclass, layouts and compiled functions)."""
    name = validate_choice("friction", name, friction_names())
    return importlib.import_module(FRICTION_LAWS[name])


def friction_class(name: str) -> type:
    """The dataclass of the law ``name``: the one class of its module whose ``name`` is ``name``."""
    mod = friction_module(name)
    for obj in vars(mod).values():
        if isinstance(obj, type) and obj.__module__ == mod.__name__ and getattr(obj, "name", None) == name:
            return obj
    raise ParameterError(f"`friction` module {mod.__name__} defines no law class named {name!r}")


def friction_ratios(name: str) -> dict[str, float]:
    """The keyword ratios (and their defaults) the law's ``from_ratios`` accepts, beside ``f_max``."""
    sig = inspect.signature(friction_class(name).from_ratios)
    return {p.name: p.default for p in sig.parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def make_friction(name: str, **params):
    """The law ``name`` built from its SI parameters (the dataclass fields; units in its docstring)."""
    cls = friction_class(name)
    fields = tuple(cls.__dataclass_fields__)
    unknown = [k for k in params if k not in fields]
    if unknown:
        allowed = ", ".join(fields) or "none"
        raise ParameterError(f"`{unknown[0]}` is not a parameter of the {name!r} law; allowed: {allowed}")
    return cls(**params)


def from_ratios(name: str, f_max: float, **ratios):
    """The law ``name`` from ``F_max`` (N) and its normalised ratios (see :func:`friction_ratios`)."""
    allowed = friction_ratios(name)
    unknown = [k for k in ratios if k not in allowed]
    if unknown:
        names = ", ".join(allowed) or "none"
        raise ParameterError(f"`{unknown[0]}` is not a ratio of the {name!r} law; allowed: {names}")
    return friction_class(name).from_ratios(f_max, **ratios)


DAMPING_LAWS = tuple(friction_class(n) for n in FRICTION_LAWS)
"""Every registered law class (for ``isinstance``), derived from :data:`FRICTION_LAWS`."""
DampingLaw = Union[DAMPING_LAWS]
"""The type of any registered law."""


def scale_forces(law, factor: float):
    """The law ``law`` with its forces (every field named ``f_*``, N) multiplied by ``factor`` (>= 0).

    Works for every registered law and for the twin's
    :class:`~mckibben.models.rig.SleeveFriction`; ``None`` (no law) and a
    factor of 1 return ``law`` itself. A factor the law's own checks refuse
    (e.g. ``f_k < f_s`` where the law needs ``f_k >= f_s``) raises
    :class:`~mckibben.errors.ParameterError` naming it.

    References
    ----------
    Tondu 2014, Eq. (5), (6).
    """
    import dataclasses

    from ..._validate import validate_nonnegative

    factor = validate_nonnegative("factor", factor, "")
    if law is None or factor == 1.0:
        return law
    fields = {f.name: getattr(law, f.name) * factor for f in dataclasses.fields(law) if f.name.startswith("f_")}
    try:
        return dataclasses.replace(law, **fields)
    except ParameterError as exc:
        raise ParameterError(f"`factor` = {factor:g} gives a {type(law).__name__} it refuses: {exc}") from None
