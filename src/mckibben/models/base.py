"""The plant protocol: what a plant tells the engine about itself.

A plant is a frozen dataclass of SI parameters mixing in :class:`Plant`. It
packs itself into named layouts and names its compiled pieces; the engine
(``mckibben.sim``) never asks which plant it has.

* ``PARAMS``/``STATE`` (or :meth:`Plant.layouts` where a plug-in, such as
  a friction law with a state, extends them): :class:`~mckibben.layout.Layout`
  of the parameter and state arrays; the state has at least ``x``, ``v`` and ``mode``;
* :meth:`pack` and :meth:`initial_state`: those arrays;
* ``KERNELS``: the import path of the module of its compiled pieces
  (``start``, ``measure``, ``advance`` for the engine's one driver, and
  ``field`` for the linearisation), and :meth:`kernel_bindings`: the
  plug-ins that module is specialised with (e.g. the friction law's pieces);
* ``CONTINUOUS``: the controllers (by registry name) the plant can run in
  continuous time with an exact kernel of its own; any other controller is
  sampled (``period``), or takes :attr:`default_period` where the plant has one;
* :meth:`substeps`: RK4 substeps per output step; :meth:`state_columns`:
  extra recorded states.

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..layout import Layout

__all__ = ["Plant"]


class Plant:
    """Mixin for plant dataclasses (see the module docstring for the protocol)."""

    KERNELS: ClassVar[str] = ""
    CONTINUOUS: ClassVar[tuple[str, ...]] = ()
    PARAMS: ClassVar[Layout] = Layout()
    STATE: ClassVar[Layout] = Layout()
    EXTERNAL_FORCE: ClassVar[bool] = False
    """True if the plant's ``advance`` takes an external force on the load (N; a torque, N m, on a joint)."""
    PRESSURE_COMMANDS: ClassVar[int] = 0
    """Number of pressure commands (Pa) the plant's kernel can take directly instead of ``u``
    (its ``advance_pressures`` piece; 2 on the antagonistic joint); 0: the command ``u`` only."""
    POSITION_UNIT: ClassVar[str] = "m"
    """Unit of the position ``x`` the sensor reads and the reference gives ("m"; "rad" on a joint)."""
    EQUILIBRIUM_START: ClassVar[bool] = False
    """True if a run starts at rest at the equilibrium of its initial reference (:meth:`equilibrium_start`),
    the controller in the state that holds it; False: at rest at ``x0``, vented, the controller empty."""

    @property
    def x_min(self) -> float:
        """Lower end of the position range (0 m for a muscle: its rest stop)."""
        return 0.0

    @property
    def rest_position(self) -> float:
        """Where the plant rests undriven: 0 m for a muscle (its rest stop); a joint's equal-pressure equilibrium."""
        return 0.0

    def equilibrium_start(self, x: float) -> tuple[np.ndarray, float]:
        """``(state, u)``: the state at rest at ``x`` and the command holding it (plants with ``EQUILIBRIUM_START``)."""
        raise NotImplementedError

    @property
    def methods(self) -> tuple[str, ...]:
        """Engines of :func:`~mckibben.sim.simulate` this plant runs on (``"hybrid"``, the driver, always)."""
        return ("hybrid",)

    @property
    def default_period(self) -> float | None:
        """The sampling period a continuous controller takes on this plant, s (None: must be given)."""
        return None

    def layouts(self) -> tuple[Layout, Layout]:
        """``(params, state)`` layouts of this plant instance (with its plug-ins' slots)."""
        return self.PARAMS, self.STATE

    def kernel_bindings(self) -> dict[str, str]:
        """Plug-ins the ``KERNELS`` module is specialised with: name -> ``"module:attr"``."""
        return {}

    def pack(self) -> np.ndarray:
        """The parameter array (layout ``layouts()[0]``)."""
        raise NotImplementedError

    def initial_state(self, x0: float = 0.0) -> np.ndarray:
        """The state array at rest at ``x0`` (m) (layout ``layouts()[1]``)."""
        raise NotImplementedError

    def fastest_rate(self) -> float:
        """A bound on the plant's fastest rate, 1/s (sets the RK4 substep: at most 0.5 / rate)."""
        raise NotImplementedError

    def substeps(self, dt: float, extra_rate: float = 0.0) -> int:
        """RK4 substeps per output step ``dt`` (s), given an extra rate (1/s) of the controller."""
        raise NotImplementedError

    def state_columns(self) -> dict[str, tuple[str, float]]:
        """Recorded states beyond x, v, mode: column name -> (state name, divisor to the column unit)."""
        return {}
