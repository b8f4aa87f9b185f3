"""Section 2.3 as experiments: the paper's gain bounds against exact and simulated ones.

Everything returns data; :mod:`mckibben.report` draws it.

References
----------
Tondu 2014, Section 2.3, Eq. (17), (18), (21), (22).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..analysis.simbound import SettlingCriterion, SimulatedBound, ki_max_simulated
from ..analysis.stability import (
    ki_lim_eq18,
    ki_lim_eq22,
    ki_max_eq17,
    ki_max_eq21,
    ki_max_linear,
)
from ..control.integral import IntegralController
from ..control.reference import Step
from ..models.plant import MusclePlant
from ..sim.engine import SimulationResult, SimulationWarning, simulate
from .fig1 import SECTION22

__all__ = [
    "PAPER_LOAD_RATIOS",
    "Section23Numbers",
    "section23_numbers",
    "BoundRow",
    "StabilityMap",
    "bound_row",
    "bound_table",
    "stability_map",
    "near_paper_bound",
]

PAPER_LOAD_RATIOS = (0.05, 0.1, 0.15, 0.2)
"""Load ratios at which the simulated and linear bounds are compared side by side."""

Progress = Callable[[str], None]


def _plant(friction: str, **overrides) -> MusclePlant:
    kw = dict(
        x_max=SECTION22["x_max"],
        load_ratio=SECTION22["load_ratio"],
        mass_ratio=SECTION22["mass_ratio"],
        viscous_ratio=SECTION22["viscous_ratio"],
        fs_ratio=SECTION22["fs_ratio"],
        fk_ratio=SECTION22["fk_ratio"],
        vk=SECTION22["vk"],
    )
    kw.update(overrides)
    return MusclePlant.from_ratios(friction=friction, **kw)


@dataclass(frozen=True)
class Section23Numbers:
    """The paper's four bounds at the Section 2.2 parameters, and the exact ones.

    All in 1/(m s). ``eq17``, ``eq18``, ``eq21``, ``eq22``: the paper's
    formulas (it states about 363, 24.5, about 9.8; Eq. (21) it does not
    evaluate). ``linear_*``: the exact linearisation's bound, without lag
    and with the paper's lag T on the control.
    """

    eq17: float
    eq18: float
    eq21: float
    eq22: float
    linear_viscous_no_lag: float
    linear_viscous_lag: float
    linear_textile_no_lag: float
    linear_textile_lag: float
    lag: float

    @property
    def lag_reduction_viscous(self) -> float:
        """Fraction by which the lag lowers the viscous linear bound."""
        return 1.0 - self.linear_viscous_lag / self.linear_viscous_no_lag


def section23_numbers(*, lag: float = SECTION22["lag"]) -> Section23Numbers:
    """Compute Eq. (17), (18), (21), (22) and the exact bounds (1/(m s)) at the Section 2.2 parameters; ``lag`` in s."""
    x_d = SECTION22["x_d"]
    pv, pt = _plant("viscous"), _plant("textile")
    no_lag = IntegralController(k_i=10.0, lag=0.0)
    with_lag = IntegralController(k_i=10.0, lag=lag)
    return Section23Numbers(
        eq17=ki_max_eq17(pv, x_d),
        eq18=ki_lim_eq18(pv),
        eq21=ki_max_eq21(pt, x_d),
        eq22=ki_lim_eq22(pt),
        linear_viscous_no_lag=ki_max_linear(pv, no_lag, x_d),
        linear_viscous_lag=ki_max_linear(pv, with_lag, x_d),
        linear_textile_no_lag=ki_max_linear(pt, no_lag, x_d),
        linear_textile_lag=ki_max_linear(pt, with_lag, x_d),
        lag=lag,
    )


@dataclass(frozen=True)
class BoundRow:
    """The gain bounds at one parameter point, all in 1/(m s).

    Attributes
    ----------
    friction : str
    load_ratio : float
        ``r_M``.
    x_d : float
        m.
    ki_paper : float
        Eq. (17) (viscous) or Eq. (21) (textile, Coulomb).
    ki_linear_no_lag : float
        Exact linearisation, T = 0 (equals Eq. (17) for viscous).
    ki_linear : float
        Exact linearisation with the lag ``T``.
    simulated : SimulatedBound or None
        Bisection on the nonlinear simulation with the lag ``T``.
    """

    friction: str
    load_ratio: float
    x_d: float
    ki_paper: float
    ki_linear_no_lag: float
    ki_linear: float
    simulated: SimulatedBound | None

    @property
    def ki_simulated(self) -> float | None:
        """Simulated bound, 1/(m s), or None if not simulated."""
        return None if self.simulated is None else self.simulated.ki_max

    @property
    def sim_vs_linear(self) -> float | None:
        """``ki_simulated / ki_linear - 1`` (relative departure), or None."""
        if self.simulated is None or not self.ki_linear:
            return None
        return self.simulated.ki_max / self.ki_linear - 1.0


def bound_row(
    friction: str,
    *,
    load_ratio: float,
    x_d: float,
    lag: float = SECTION22["lag"],
    simulate_bound: bool = True,
    criterion: SettlingCriterion | None = None,
) -> BoundRow:
    """All bounds (1/(m s)) at one point of the Section 2.2 model with ``r_M``, ``x_d`` (m) changed; ``lag`` in s."""
    plant = _plant(friction, load_ratio=load_ratio)
    paper = ki_max_eq17(plant, x_d) if friction == "viscous" else ki_max_eq21(plant, x_d)
    ctl = IntegralController(k_i=10.0, lag=lag)
    lin0 = ki_max_linear(plant, dataclasses.replace(ctl, lag=0.0), x_d)
    lin = ki_max_linear(plant, ctl, x_d)
    sim = ki_max_simulated(plant, ctl, x_d, criterion=criterion) if simulate_bound else None
    return BoundRow(friction, float(load_ratio), float(x_d), paper, lin0, lin, sim)


def bound_table(
    friction: str = "viscous",
    *,
    load_ratios=PAPER_LOAD_RATIOS,
    x_d: float = SECTION22["x_d"],
    lag: float = SECTION22["lag"],
    criterion: SettlingCriterion | None = None,
) -> tuple[BoundRow, ...]:
    """Paper, linear and simulated bounds (1/(m s)) side by side for several load ratios; ``x_d`` in m, ``lag`` in s."""
    return tuple(
        bound_row(friction, load_ratio=r, x_d=x_d, lag=lag, criterion=criterion) for r in load_ratios
    )


@dataclass(frozen=True)
class StabilityMap:
    """Gain bounds against ``r_M`` (at fixed ``x_d``) and against ``x_d`` (at fixed ``r_M``).

    Attributes
    ----------
    friction : str
    lag : float
        s.
    x_d : float
        Target of the ``r_M`` sweep, m.
    load_ratio : float
        Load of the ``x_d`` sweep.
    versus_load : tuple of BoundRow
    versus_xd : tuple of BoundRow
    """

    friction: str
    lag: float
    x_d: float
    load_ratio: float
    versus_load: tuple[BoundRow, ...]
    versus_xd: tuple[BoundRow, ...]

    CURVES = ("ki_paper", "ki_linear_no_lag", "ki_linear", "ki_simulated")

    def curve(self, sweep: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(parameter values, bound values)`` of one curve; sweep is "load" or "xd"."""
        rows = self.versus_load if sweep == "load" else self.versus_xd
        xs = np.array([r.load_ratio if sweep == "load" else r.x_d for r in rows])
        ys = np.array([np.nan if getattr(r, name) is None else getattr(r, name) for r in rows])
        return xs, ys

    def increasing(self, sweep: str, name: str) -> bool:
        """The paper's claim on one curve: the bound grows along the sweep."""
        _, ys = self.curve(sweep, name)
        ys = ys[np.isfinite(ys)]
        return bool(ys.size > 1 and np.all(np.diff(ys) > 0.0))


def stability_map(
    friction: str = "viscous",
    *,
    load_ratios=None,
    x_ds=None,
    x_d: float = SECTION22["x_d"],
    load_ratio: float = SECTION22["load_ratio"],
    lag: float = SECTION22["lag"],
    simulate_bound: bool = True,
    criterion: SettlingCriterion | None = None,
    progress: Progress | None = None,
) -> StabilityMap:
    """The stability map of one damping law: bounds versus ``r_M`` and versus ``x_d``.

    Default sweeps stay where the load can be held at the target on the
    slip branch (``u_d < 1``): ``r_M`` from 0.02 to 0.28 (viscous) or 0.18
    (textile, whose friction ``u F_s`` also resists the lift) at
    ``x_d = 7 cm``; ``x_d`` from 1 to 8.5 cm (viscous) or 7.5 cm (textile)
    at ``r_M = 0.1``.
    """
    stiction = friction in ("textile", "coulomb")
    if load_ratios is None:
        load_ratios = np.round(np.linspace(0.02, 0.18 if stiction else 0.28, 9 if stiction else 14), 4)
    if x_ds is None:
        x_ds = np.round(np.linspace(0.01, 0.075 if stiction else 0.085, 14 if stiction else 16), 4)
    rows_l, rows_x = [], []
    for r in load_ratios:
        if progress:
            progress(f"{friction} r_M={r:g}")
        rows_l.append(
            bound_row(friction, load_ratio=r, x_d=x_d, lag=lag, simulate_bound=simulate_bound, criterion=criterion)
        )
    for xd in x_ds:
        if progress:
            progress(f"{friction} x_d={xd:g}")
        rows_x.append(
            bound_row(friction, load_ratio=load_ratio, x_d=xd, lag=lag, simulate_bound=simulate_bound, criterion=criterion)
        )
    return StabilityMap(friction, lag, float(x_d), float(load_ratio), tuple(rows_l), tuple(rows_x))


def near_paper_bound(*, t_end: float = 20.0) -> dict[str, SimulationResult]:
    """Step responses at the paper's k_I = Eq. (17) ≈ 363, with and without the lag.

    Shows what happens at the gain the paper says "induces some
    intermediate x values exceeding the maximum of 10 cm": in this model u
    is clipped to [0, 1] and the muscle force vanishes at ``x_max``, so x
    stays below it; with the lag the loop is unstable there and settles on
    a saturated limit cycle.
    """
    plant = _plant("viscous")
    k = ki_max_eq17(plant, SECTION22["x_d"])
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationWarning)
        for label, lag in ((f"T = {SECTION22['lag']:g} s", SECTION22["lag"]), ("no lag", 0.0)):
            ctl = IntegralController(k_i=k, lag=lag)
            out[label] = simulate(plant, ctl, Step(SECTION22["x_d"]), t_end=t_end)
    return out
