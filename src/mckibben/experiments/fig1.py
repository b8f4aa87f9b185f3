"""The simulations of Fig. 1 (Tondu 2014, Section 2.2), returned as data."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis.metrics import StepMetrics, step_metrics
from ..control.integral import IntegralController
from ..control.reference import Step
from ..models.friction import TextileFriction
from ..models.plant import MusclePlant
from ..sim.engine import SimulationResult, simulate

__all__ = [
    "Curve",
    "Figure1Panel",
    "SECTION22",
    "fig1a",
    "fig1b",
    "fig1c",
    "fig1d",
    "figure1",
]

SECTION22 = dict(
    x_d=0.07,
    x_max=0.10,
    viscous_ratio=0.5,
    mass_ratio=0.05,
    load_ratio=0.1,
    fs_ratio=0.1,
    fk_ratio=0.7,
    vk=0.15,
    lag=0.05,
    k_i=10.0,
)
"""Parameters of Section 2.2 (m, s/m, dimensionless ratios, m/s, s, 1/(m s))."""

FIG1A_GAINS = (2.0, 5.0, 10.0, 20.0, 50.0)
FIG1B_LOADS = (0.01, 0.05, 0.1, 0.15, 0.2)


@dataclass(frozen=True, eq=False)
class Curve:
    """One simulated curve with its label, varied parameter and metrics (SI units, ``k_I`` in 1/(m s))."""

    label: str
    parameter: str
    value: float
    result: SimulationResult
    metrics: StepMetrics


@dataclass(frozen=True, eq=False)
class Figure1Panel:
    """A panel of Fig. 1: simulated curves, or (1c) a friction law sampled versus speed (m/s, force over F_max)."""

    name: str
    title: str
    curves: tuple[Curve, ...] = ()
    speed: np.ndarray | None = None
    friction_ratio: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def _run(friction: str, k_i: float, load_ratio: float, t_end: float, dt: float) -> tuple:
    q = SECTION22
    plant = MusclePlant.from_ratios(
        x_max=q["x_max"],
        load_ratio=load_ratio,
        mass_ratio=q["mass_ratio"],
        friction=friction,
        viscous_ratio=q["viscous_ratio"],
        fs_ratio=q["fs_ratio"],
        fk_ratio=q["fk_ratio"],
        vk=q["vk"],
    )
    ctl = IntegralController(k_i=k_i, lag=q["lag"])
    res = simulate(plant, ctl, Step(q["x_d"]), t_end=t_end, dt=dt)
    return res, step_metrics(res, x_target=q["x_d"])


def fig1a(*, gains=FIG1A_GAINS, t_end: float = 10.0, dt: float = 1e-3) -> Figure1Panel:
    """Fig. 1a: viscous law, r_M = 0.1, k_I in {2, 5, 10, 20, 50} 1/(m s); ``t_end``, ``dt`` in s."""
    curves = []
    for k in gains:
        res, met = _run("viscous", k, SECTION22["load_ratio"], t_end, dt)
        curves.append(Curve(f"k_I = {k:g}", "k_i", float(k), res, met))
    return Figure1Panel("fig1a", "Fig. 1a - viscous damping, effect of k_I (r_M = 0.1)", tuple(curves))


def fig1b(*, loads=FIG1B_LOADS, t_end: float = 10.0, dt: float = 1e-3) -> Figure1Panel:
    """Fig. 1b: viscous law, k_I = 10 1/(m s), r_M in {0.01, 0.05, 0.1, 0.15, 0.2}; ``t_end``, ``dt`` in s."""
    curves = []
    for r in loads:
        res, met = _run("viscous", SECTION22["k_i"], r, t_end, dt)
        curves.append(Curve(f"r_M = {r:g}", "load_ratio", float(r), res, met))
    return Figure1Panel("fig1b", "Fig. 1b - viscous damping, effect of the load (k_I = 10)", tuple(curves))


def fig1c(*, v_max: float = 1.0, n: int = 401) -> Figure1Panel:
    """Fig. 1c: the textile law ``F/F_max`` versus speed at u = 1 (F_s = 0.1, F_k = 0.7, v_k = 0.15 m/s)."""
    law = TextileFriction(f_s=SECTION22["fs_ratio"], f_k=SECTION22["fk_ratio"], v_k=SECTION22["vk"])
    v = np.linspace(-v_max, v_max, n)
    f = law.force(1.0, v)
    return Figure1Panel(
        "fig1c",
        "Fig. 1c - textile static-kinetic friction (u = 1)",
        speed=v,
        friction_ratio=f,
        extra={"static_ratio": law.f_s, "kinetic_ratio": law.f_k, "vk": law.v_k},
    )


def fig1d(*, t_end: float = 10.0, dt: float = 1e-3) -> Figure1Panel:
    """Fig. 1d: the closed loop with the textile law at k_I = 10 1/(m s), r_M = 0.1; ``t_end``, ``dt`` in s."""
    res, met = _run("textile", SECTION22["k_i"], SECTION22["load_ratio"], t_end, dt)
    return Figure1Panel(
        "fig1d",
        "Fig. 1d - textile friction, k_I = 10 (the case MATLAB could not converge on)",
        (Curve("textile, k_I = 10", "k_i", SECTION22["k_i"], res, met),),
    )


def figure1(*, t_end: float = 10.0, dt: float = 1e-3) -> tuple[Figure1Panel, ...]:
    """All four panels of Fig. 1 (Tondu 2014, Section 2.2); ``t_end``, ``dt`` in s."""
    return (fig1a(t_end=t_end, dt=dt), fig1b(t_end=t_end, dt=dt), fig1c(), fig1d(t_end=t_end, dt=dt))
