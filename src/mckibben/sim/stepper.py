"""Step any plant by arbitrary time increments under a held command: the simulated rigs' engine.

:class:`PlantStepper` runs the plant's own compiled ``advance`` piece (the
one the driver calls between samples), so the in-process and the served
simulated rigs integrate exactly what :func:`~mckibben.sim.simulate` does.

References
----------
Tondu 2014, Eq. (3)-(6); Section 3.2 (the rig).
"""

from __future__ import annotations

import numpy as np

from .counters import COUNTERS
from .kernels import plant_kernels

__all__ = ["PlantStepper"]


class PlantStepper:
    """Advances a plant under a held command ``u`` in [0, 1] and an external force (N).

    Parameters
    ----------
    plant : Plant
        Any plant of :mod:`mckibben.models` (it names its compiled pieces).
    x0 : float
        Start at rest at this contraction, m (or angle, rad, on a joint).
    max_step : float
        Longest single call of the compiled ``advance``, s (a long interval is split).
    equilibrium : bool
        On a plant with ``EQUILIBRIUM_START`` (the joint): start at rest at
        the equilibrium of ``x0`` with the holding command (default); False:
        its ``initial_state(x0)`` and the command 0.
    """

    def __init__(self, plant, *, x0: float = 0.0, max_step: float = 0.01, equilibrium: bool = True) -> None:
        self.plant = plant
        self._kern = plant_kernels(plant)
        self.layout = plant.layouts()[1]
        self.pp = plant.pack()
        u0 = 0.0
        if equilibrium and plant.EQUILIBRIUM_START:
            self.ps, u0 = plant.equilibrium_start(x0)
        else:
            self.ps = plant.initial_state(x0)
        self._kern.start(self.pp, self.ps)
        self.cnt = np.zeros(COUNTERS.size, dtype=np.int64)
        self.hsub = 0.5 / plant.fastest_rate()
        self.max_step = float(max_step)
        self.u = float(u0)
        self.force_n = 0.0
        self.t = 0.0
        self.diverged = False
        self._fresh = True
        self._x = self.layout.index("x")

    def command(self, u: float) -> None:
        """Hold the command ``u`` (clamped to [0, 1]) from now on."""
        self.u = min(max(float(u), 0.0), 1.0)
        self._fresh = True

    def set_external_force(self, force_n: float) -> None:
        """An upward force on the load, N (e.g. a hand holding it); on a joint a torque, N m."""
        self.force_n = float(force_n)

    def advance(self, dt: float) -> None:
        """Advance by ``dt`` s (in calls of at most ``max_step``)."""
        while dt > 1e-12 and not self.diverged:
            h = min(dt, self.max_step)
            ok = self._kern.advance(self.pp, self.ps, self.u, self.force_n, h, min(self.hsub, h), self._fresh, self.cnt)
            self._fresh = False
            self.diverged = not ok
            self.t += h
            dt -= h

    def state(self, name: str) -> float:
        """One state by its layout name (e.g. ``"x"`` in m, ``"p"`` in Pa for the twin)."""
        return float(self.ps[self.layout.index(name)])

    @property
    def position(self) -> float:
        """Contraction, m (angle, rad, on a joint)."""
        return float(self.ps[self._x])
