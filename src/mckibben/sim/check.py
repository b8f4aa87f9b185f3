"""``check_plant``: what every plant must satisfy to run in the engine (like Gymnasium's ``check_env``).

References
----------
Tondu 2014, Eq. (3)-(6).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ProtocolError
from ..models.base import Plant
from .stepper import PlantStepper

__all__ = ["check_plant"]

_PIECES = ("start", "measure", "advance", "friction_power")


def check_plant(plant, *, horizon: float = 4.0) -> None:
    """Verify that ``plant`` follows the plant protocol of :mod:`mckibben.models.base`.

    Checks, each raising :class:`~mckibben.errors.ProtocolError` with what failed:

    * it is a :class:`~mckibben.models.base.Plant`; its layouts name every
      slot once, the state has ``x``, ``v`` and ``mode``, and ``pack()`` and
      ``initial_state()`` have the layouts' sizes, finite values;
    * the packed parameters round-trip through their layout (by name) and
      packing twice gives the same array;
    * its kernels module names the engine's pieces (``start``, ``measure``, ``advance``);
    * at rest on the rest stop with no drive (u = 0) it stays at rest for ``horizon`` s
      (a plant with ``EQUILIBRIUM_START``, the joint: at rest at its equilibrium at
      ``rest_position`` under the holding command, it stays there within 1e-9 of its range);
    * friction dissipates energy: the power its compiled friction takes
      (piece ``friction_power``) is >= 0 at every activation and speed tried,
      and under a held command from rest at mid-stroke the swing of x about
      its final value never grows from one second to the next.

    Parameters
    ----------
    plant : Plant
    horizon : float
        Duration of each stepped check, s.
    """
    if not isinstance(plant, Plant):
        raise ProtocolError(f"`plant` must be a models.base.Plant; got {type(plant).__name__}")
    params, state = _check_layouts(plant)
    _check_pieces(plant)
    _check_friction_power(plant)
    _check_rest(plant, horizon)
    _check_dissipation(plant, horizon)


def _check_layouts(plant):
    params, state = plant.layouts()
    p = plant.pack()
    s0 = plant.initial_state(0.0)
    for need in ("x", "v", "mode"):
        if need not in state:
            raise ProtocolError(f"the state layout must name {need!r}; it has {state.names}")
    if p.shape != (params.size,) or s0.shape != (state.size,):
        raise ProtocolError(
            f"pack() and initial_state() must match the layouts' sizes {params.size} and {state.size}; "
            f"got {p.shape} and {s0.shape}"
        )
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(s0))):
        raise ProtocolError("pack() and initial_state() must be finite")
    again = params.pack(params.unpack(p))
    if not np.array_equal(again, p) or not np.array_equal(plant.pack(), p):
        raise ProtocolError("the packed parameters must round-trip through their layout, and pack() be repeatable")
    return params, state


def _check_pieces(plant) -> None:
    from .kernels import plant_kernels

    kern = plant_kernels(plant)
    missing = [name for name in _PIECES if not callable(getattr(kern, name, None))]
    if missing:
        raise ProtocolError(f"{plant.KERNELS} must define the engine's pieces; missing {', '.join(missing)}")


def _check_friction_power(plant, samples: int = 400) -> None:
    from .kernels import plant_kernels

    power = plant_kernels(plant).friction_power
    p = plant.pack()
    rng = np.random.default_rng(0)
    for u, v in zip(rng.uniform(0.0, 1.0, samples), rng.uniform(-1.0, 1.0, samples)):
        w = power(p, u, v)
        if not w >= 0.0:
            raise ProtocolError(f"friction must dissipate energy: at u = {u:.3g}, v = {v:.3g} m/s it gives power {w:.3g}")


def _check_rest(plant, horizon: float) -> None:
    x0 = plant.rest_position
    st = PlantStepper(plant, x0=x0)
    if not plant.EQUILIBRIUM_START:
        st.command(0.0)
    st.advance(horizon)
    x, v = st.state("x"), st.state("v")
    tol = 1e-9 * (plant.x_max - plant.x_min) if plant.EQUILIBRIUM_START else 0.0
    if st.diverged or abs(x - x0) > tol or abs(v) > tol:
        raise ProtocolError(
            f"a plant at rest with no drive must stay at rest: after {horizon:g} s, x = {x:g} {plant.POSITION_UNIT}, "
            f"v = {v:g} {plant.POSITION_UNIT}/s"
        )


def _check_dissipation(plant, horizon: float) -> None:
    st = PlantStepper(plant, x0=0.5 * (plant.x_min + plant.x_max), equilibrium=False)
    st.command(0.5)
    n = max(2, int(round(horizon)))
    xs = []
    for _ in range(n):
        window = []
        for _ in range(100):
            st.advance(0.01)
            window.append(st.position)
        xs.append(window)
    if st.diverged:
        raise ProtocolError("the free response under a held command must stay finite")
    final = xs[-1][-1]
    swings = [max(abs(x - final) for x in w) for w in xs]
    tol = 1e-6 * (plant.x_max - plant.x_min)
    for a, b in zip(swings, swings[1:]):
        if b > a * 1.01 + tol:
            raise ProtocolError(
                f"friction must dissipate: the swing of x grew from {a:.3g} m to {b:.3g} m in one second"
            )
    if not math.isfinite(final):
        raise ProtocolError("the free response under a held command must stay finite")
