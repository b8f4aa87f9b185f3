"""Synthetic records from the twin's models, for identification (Section 3.1, Fig. 4).

The paper's own data are not published, so Fig. 4a is reproduced as a
method: a 40 kg mobile support carrying a flattened rayon sleeve sample is
dragged over a fixed one by a muscle at a series of speeds; the record
(time, position, force) gets realistic noise (load cell, encoder) and is
analysed exactly as the paper describes. Seeds are fixed.

References
----------
Tondu 2014, Section 3.1, Fig. 3-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._io import write_csv
from ..analysis.identification import FrictionFit, fit_friction
from ..models.mckibben import BAR, TonduLopezMuscle
from ..models.mechanics import STANDARD_GRAVITY
from ..models.rig import SleeveFriction

__all__ = [
    "SLEEVE_SAMPLE",
    "FrictionRecord",
    "synth_friction_record",
    "StaticRecord",
    "synth_static_data",
    "Figure4",
    "fig4",
    "write_csv",
]

SLEEVE_SAMPLE = SleeveFriction(f_s=70.0, f_k=259.0, v_k=0.12)
"""Flattened rayon sleeve under a 40 kg support: F_k/F_s = 3.7, v_k a little above 0.1 m/s
(Section 3.1); the level (mu_s = 0.18 under 40 kg) is our assumption."""


@dataclass(frozen=True)
class FrictionRecord:
    """A dragging record: ``t`` (s), ``x`` (m), ``force_N`` (N), and the truth behind it."""

    t: np.ndarray
    x: np.ndarray
    force_N: np.ndarray
    truth: SleeveFriction
    mass_kg: float

    def columns(self) -> dict[str, np.ndarray]:
        """As CSV columns."""
        return {"t": self.t, "x": self.x, "force_N": self.force_N}


def synth_friction_record(
    friction: SleeveFriction = SLEEVE_SAMPLE,
    *,
    speeds=(0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3, 0.45, 0.6),
    mass_kg: float = 40.0,
    rate_hz: float = 1000.0,
    ramp_s: float = 0.3,
    travel_m: float = 0.15,
    force_noise_N: float = 2.0,
    encoder_m: float = 5e-6,
    seed: int = 4,
) -> FrictionRecord:
    """Drag back and forth at each speed: smooth ramps, a constant-speed plateau, a pause.

    The plateau lasts ``travel_m / v`` (at most 1.5 s) so the stroke stays
    short; the force is ``m a + F(v)`` at the sample's pressure reference
    (the friction law at ``p_ref``), plus Gaussian load-cell noise; the
    position is quantised to ``encoder_m``.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    vs = []
    direction = 1.0
    for v in speeds:
        n_r = int(ramp_s * rate_hz)
        n_p = int(min(1.5, travel_m / v) * rate_hz)
        ramp = 0.5 * (1 - np.cos(np.linspace(0, np.pi, n_r)))
        prof = np.concatenate([ramp, np.ones(n_p), ramp[::-1], np.zeros(int(0.2 * rate_hz))])
        vs.append(direction * v * prof)
        direction = -direction
    vel = np.concatenate([np.zeros(int(0.2 * rate_hz))] + vs)
    t = np.arange(vel.size) * dt
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt)])
    acc = np.gradient(vel, dt)
    p_ref = friction.p_ref_bar * BAR
    f = mass_kg * acc + friction.force(p_ref, vel)
    f = f + rng.normal(0.0, force_noise_N, f.size)
    xq = np.round(x / encoder_m) * encoder_m if encoder_m > 0 else x
    return FrictionRecord(t, xq, f, friction, mass_kg)


@dataclass(frozen=True)
class StaticRecord:
    """Static test points: ``pressure_bar``, ``contraction``, ``force_N``, and the true muscle."""

    pressure_bar: np.ndarray
    contraction: np.ndarray
    force_N: np.ndarray
    truth: TonduLopezMuscle

    def columns(self) -> dict[str, np.ndarray]:
        """As CSV columns."""
        return {"pressure_bar": self.pressure_bar, "contraction": self.contraction, "force_N": self.force_N}


def synth_static_data(
    muscle: TonduLopezMuscle | None = None,
    *,
    pressures_bar=(1.0, 2.0, 3.0, 4.0, 5.0),
    points_per_pressure: int = 12,
    force_noise_N: float = 1.0,
    seed: int = 7,
) -> StaticRecord:
    """Isobaric force-contraction curves of ``muscle`` (default: rayon geometry with k = 1.15), with noise."""
    m = muscle or TonduLopezMuscle(length=0.36, radius=0.008, braid_angle_deg=23.0, k=1.15)
    rng = np.random.default_rng(seed)
    ps, es = [], []
    for p in pressures_bar:
        e = np.linspace(0.0, 0.9 * m.eps_max, points_per_pressure)
        ps.append(np.full(e.size, p))
        es.append(e)
    p = np.concatenate(ps)
    e = np.concatenate(es)
    f = m.force(p * BAR, e) + rng.normal(0.0, force_noise_N, p.size)
    return StaticRecord(p, e, f, m)


@dataclass(frozen=True)
class Figure4:
    """Fig. 4a as a method: the record, its segments and the fitted law (friction coefficient vs speed)."""

    record: FrictionRecord
    fit: FrictionFit
    normal_force_N: float

    @property
    def coefficient_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(speed m/s, kinetic friction coefficient) of each segment."""
        v = np.array([s.speed for s in self.fit.segments])
        f = np.array([s.force for s in self.fit.segments])
        return v, f / self.normal_force_N


def fig4(*, seed: int = 4) -> Figure4:
    """Synthesise the Section 3.1 record and identify Eq. (6) from it."""
    rec = synth_friction_record(seed=seed)
    fit = fit_friction(rec.t, rec.x, rec.force_N, mass_kg=None)
    return Figure4(rec, fit, rec.mass_kg * STANDARD_GRAVITY)
