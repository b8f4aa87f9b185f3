"""Performance measures of a run: integrated error, tracking error, recovery, air consumption.

Pure numpy over sampled trajectories: time ``t`` (s), position ``x`` and
reference ``x_ref`` (m on a muscle, rad on the joint; "unit" below), and
the plant's recorded states. A trajectory may hold NaN after a divergence:
the measures it touches are then NaN, never an exception; what is refused
(:class:`~mckibben.errors.ParameterError`) is a malformed argument.

* Integrals are trapezoids over the samples.
* Segments are cut as :func:`mckibben.analysis.metrics.segment_bounds`
  does (at every change of the reference; a segment spans from its change
  instant to the next one, both samples included, and its error is taken
  against its own level at both ends).
* The air in a muscle is the ideal-gas mass of its chamber (muscle plus
  dead volume, as the twin's kernel integrates it) at the chain's
  temperature; the air exhausted sums, each muscle apart, the mass that
  left between samples by the kernel's pressure equation (with an
  isothermal chain: the decreases of that mass), a lower bound at the
  sampling rate (a fill and a vent between two samples cancel).

References
----------
Tondu 2014, Section 3.2 (the 5 % recovery of Figs. 9b and 10d; the muscle volume).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import validate_vector, validate_finite, validate_nonnegative
from ..errors import ParameterError
from ..models.pneumatics import R_AIR
from .metrics import segment_bounds

__all__ = [
    "segment_iae",
    "iae",
    "tracking_error",
    "recovery",
    "half_wave_extrema",
    "air_mass",
    "exhausted_air",
]


def _run(t, x, x_ref) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, x, r = validate_vector("t", t), validate_vector("x", x), validate_vector("x_ref", x_ref)
    if t.size < 2 or x.shape != t.shape or r.shape != t.shape:
        raise ParameterError(
            f"`t`, `x` and `x_ref` must have the same length >= 2; got {t.size}, {x.size} and {r.size}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)):
        raise ParameterError("`t` must be finite and strictly increasing (s)")
    return t, x, r


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """``int y dt`` by trapezoids (``np.trapezoid`` is numpy >= 2 only)."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def segment_iae(t, x, x_ref) -> np.ndarray:
    """Integral of the absolute error over each segment of constant reference.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s (strictly increasing).
    x, x_ref : array_like, shape (n,)
        Position and reference, m (rad on the joint); ``x_ref`` finite.

    Returns
    -------
    ndarray, shape (segments,)
        ``int |x - level| dt`` over each segment, m s (rad s), in the order
        of :func:`~mckibben.analysis.metrics.segment_bounds`; empty for a
        reference that varies continuously; NaN where ``x`` is.
    """
    t, x, r = _run(t, x, x_ref)
    if not np.all(np.isfinite(r)):
        raise ParameterError("`x_ref` must be finite at every sample")
    bounds, _ = segment_bounds(r)
    if not bounds:
        return np.zeros(0)
    k0 = np.array([b[0] for b in bounds])
    k1 = np.array([b[1] for b in bounds])
    owner = np.full(t.size - 1, -1)  # the segment owning each interval [t_j, t_j+1]
    spans = k1 - k0
    owner[np.concatenate([np.arange(a, b) for a, b in zip(k0, k1)])] = np.repeat(np.arange(k0.size), spans)
    inside = owner >= 0
    level = r[k0][owner[inside]]
    j = np.nonzero(inside)[0]
    area = 0.5 * (np.abs(x[j] - level) + np.abs(x[j + 1] - level)) * np.diff(t)[j]
    return np.bincount(owner[inside], weights=area, minlength=k0.size)


def iae(t, x, x_ref, t0=0.0) -> float:
    """Integral of ``|x - x_ref|`` over the samples at ``t >= t0``, m s (rad s on the joint).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s.
    x, x_ref : array_like, shape (n,)
        Position and reference, m (rad). Unlike :func:`segment_iae`, the
        error at a change instant is against the new level.
    t0 : float
        Start of the integral, s (at least 2 samples at or after it).

    Returns
    -------
    float
        NaN where ``x`` or ``x_ref`` is non-finite.
    """
    t, x, r = _run(t, x, x_ref)
    keep = t >= validate_finite("t0", t0)
    if np.count_nonzero(keep) < 2:
        raise ParameterError(f"`t0` must leave at least 2 samples before the end {t[-1]:g} s; got {t0:g}")
    return _trapezoid(np.abs(x[keep] - r[keep]), t[keep])


def tracking_error(t, x, x_ref, t0, t1) -> tuple[float, float]:
    """RMS and largest absolute tracking error over the samples in ``[t0, t1]``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s.
    x, x_ref : array_like, shape (n,)
        Position and reference, m (rad on the joint).
    t0, t1 : float
        Window, s (``t0 < t1``, at least 2 samples inside).

    Returns
    -------
    rms : float
        ``sqrt(int e^2 dt / (t_last - t_first))`` over the window's samples
        (trapezoid, so unevenly spaced samples weigh their time), m (rad).
    max_abs : float
        ``max |e|``, m (rad).
        Both NaN where the error is non-finite.
    """
    t, x, r = _run(t, x, x_ref)
    t0, t1 = validate_finite("t0", t0), validate_finite("t1", t1)
    keep = (t >= t0) & (t <= t1)
    if t1 <= t0 or np.count_nonzero(keep) < 2:
        raise ParameterError(f"`t0`, `t1` must span at least 2 samples with t0 < t1 (s); got [{t0:g}, {t1:g}]")
    e = x[keep] - r[keep]
    tk = t[keep]
    rms = math.sqrt(_trapezoid(e * e, tk) / float(tk[-1] - tk[0]))
    return rms, float(np.max(np.abs(e)))


def recovery(t, x, level, t_release, band) -> tuple[float, float]:
    """Peak deviation after a release and the time until it stays inside a band.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time, s.
    x : array_like, shape (n,)
        Position, m (rad on the joint).
    level : float or array_like, shape (n,)
        What ``x`` should recover to: a constant, or a trajectory (the same
        run undisturbed), same unit.
    t_release : float
        Release instant, s (at least 1 sample at or after it).
    band : float
        Half-width of the recovery band, same unit (>= 0).

    Returns
    -------
    peak : float
        Largest ``|x - level|`` at ``t >= t_release``, same unit.
    recovery_s : float
        From ``t_release`` to the first sample after which ``|x - level|``
        stays within ``band`` to the end, s (0 if it never leaves it; NaN if
        it is outside at the last sample, or never back). A non-finite
        sample counts as outside.

    References
    ----------
    Tondu 2014, Section 3.2 (the load caught and released of Figs. 9b and 10d).
    """
    t, x = validate_vector("t", t), validate_vector("x", x)
    lev = validate_vector("level", level) if np.ndim(level) else np.full(x.shape, validate_finite("level", level))
    if t.shape != x.shape or lev.shape != x.shape:
        raise ParameterError(f"`t`, `x` (and an array `level`) must have the same length; got {t.size} and {x.size}")
    band = validate_nonnegative("band", band)
    after = t >= validate_finite("t_release", t_release)
    if not np.any(after):
        raise ParameterError(f"`t_release` must be at or before the last sample {t[-1]:g} s; got {t_release:g}")
    dev = np.abs(x[after] - lev[after])
    ta = t[after]
    peak = float(np.max(dev))  # NaN if any deviation is
    out = np.nonzero(~(dev <= band))[0]  # NaN counts as outside
    if out.size == 0:
        return peak, 0.0
    if out[-1] + 1 == dev.size:
        return peak, math.nan
    return peak, float(ta[out[-1] + 1] - t_release)


def half_wave_extrema(d) -> np.ndarray:
    """Signed extremum of each half-wave of ``d`` (the runs between its sign changes), in order.

    Parameters
    ----------
    d : array_like, shape (n,)
        A deviation (m or rad), finite; samples at exactly 0 join the half-wave before them (leading
        ones the first).

    Returns
    -------
    ndarray
        One value per half-wave, the sample of largest ``|d|`` in it, same unit.
    """
    d = validate_vector("d", d)
    if d.size == 0:
        return np.zeros(0)
    if not np.all(np.isfinite(d)):
        raise ParameterError("`d` must be finite")
    s = np.sign(d)
    nz = np.nonzero(s)[0]
    held = s[np.maximum.accumulate(np.where(s != 0, np.arange(d.size), 0))]  # zeros take the sign before
    if nz.size:
        held[:nz[0]] = s[nz[0]]  # leading zeros join the first half-wave
    starts = np.concatenate(([0], np.nonzero(np.diff(held) != 0)[0] + 1))
    ends = np.append(starts[1:], d.size)
    return np.array([d[a + int(np.argmax(np.abs(d[a:b])))] for a, b in zip(starts, ends)])


def _columns(plant, states) -> tuple[str, list[np.ndarray]]:
    """``(kind, [x, p, ...])``: the recorded columns the air of ``plant`` needs."""
    from ..models.joint_plant import JointPlant
    from ..models.rig import TwinPlant

    if isinstance(plant, TwinPlant):
        kind, names = "twin", ("x", "p")
    elif isinstance(plant, JointPlant):
        kind, names = "joint", ("x", "p1", "p2")
    else:
        raise ParameterError(
            f"`plant` ({type(plant).__name__}) has no chamber volume: the air mass needs a TwinPlant or a "
            "JointPlant of TonduLopezMuscle muscles"
        )
    try:
        cols = [validate_vector(f"states[{n!r}]", states[n]) for n in names]
    except (KeyError, TypeError):
        raise ParameterError(f"`states` must map {', '.join(map(repr, names))} to arrays (m or rad, Pa)") from None
    if any(c.shape != cols[0].shape for c in cols):
        raise ParameterError(f"`states` columns {names} must have the same length")
    return kind, cols


def air_mass(plant, states) -> np.ndarray:
    """Mass of the air in the muscle(s) at every recorded sample, kg.

    ``m = (p + p_atm) V / (R T)`` per chamber (the plant's ``air_mass``:
    :meth:`mckibben.models.rig.TwinPlant.air_mass`,
    :meth:`mckibben.models.joint_plant.JointPlant.air_mass`; ``V`` the
    chamber volume of the twin's kernel, muscle plus dead volume), summed
    over the joint's two muscles.

    Parameters
    ----------
    plant : TwinPlant or JointPlant
        A JointPlant needs Tondu-Lopez muscles (with a volume).
    states : dict of str to array_like
        Recorded states by name (``SimulationResult.states``): ``"x"`` (m)
        and ``"p"`` (Pa, gauge) for a TwinPlant; ``"x"`` (rad), ``"p1"``,
        ``"p2"`` (Pa) for a JointPlant.

    Returns
    -------
    ndarray, shape (n,)
        kg; NaN where a state is.

    Raises
    ------
    ParameterError
        A plant without a volume (MusclePlant, a joint of phenomenological
        muscles), or missing columns.

    References
    ----------
    Tondu 2014, Section 3 (the muscle's volume); the ideal gas law.
    """
    kind, cols = _columns(plant, states)
    m = plant.air_mass(*cols)
    return m if kind == "twin" else m[0] + m[1]


def _chambers(plant, kind: str, cols: list[np.ndarray]) -> tuple[list[tuple[np.ndarray, np.ndarray]], float, float]:
    """``([(p_abs, V), ...], n, R T)``: per chamber (Pa, m^3), the polytropic index and ``R T`` (J/kg)."""
    from ..models.pneumatics import PneumaticChain

    pn = plant.pneumatics or PneumaticChain()  # the ideal joint: a default chain's constants, as it packs
    n = pn.polytropic_index if plant.pneumatics is not None else 1.0
    volumes = (plant.chamber_volume(cols[0]),) if kind == "twin" else plant.chamber_volumes(cols[0])
    return [(p + pn.p_atm, v) for p, v in zip(cols[1:], volumes)], n, R_AIR * pn.temperature


def exhausted_air(plant, states) -> float:
    """Air let out of the muscle(s) over the run, kg, from the recorded pressures and volumes.

    Between two samples the mass that left a chamber is, by the pressure
    equation the twin's kernel integrates
    (``dp/dt = n (R T q - p dV/dt) / V``),
    ``-dm = -(V_mid dp + n p_mid dV) / (n R T)`` (midpoint values; counted
    where positive) and the run's total sums those, each muscle apart (on
    the joint one fills while the other vents). With ``n = 1`` this is the
    sum of the decreases of :func:`air_mass` exactly; with ``n > 1`` (the
    default chain's 1.2) the air cools as it expands, and the mass that left
    is ``1/n`` of the drop of ``p V / (R T)`` over a blocked vent. ``n`` is
    the chain's polytropic index (1 on the ideal joint, whose pressures
    follow a lag, with no thermodynamics). A lower bound at the sampling
    rate: a fill and a vent between two samples cancel.

    Parameters
    ----------
    plant : TwinPlant or JointPlant
    states : dict of str to array_like
        As :func:`air_mass`.

    Returns
    -------
    float
        kg (>= 0); NaN if a state is non-finite.

    References
    ----------
    Tondu 2014, Section 3 (the muscle's volume, the chain's pressure equation); the ideal gas law.
    """
    chambers, n, rt = _chambers(plant, *_columns(plant, states))
    total = 0.0
    for p, v in chambers:
        dm = (0.5 * (v[1:] + v[:-1]) * np.diff(p) + n * 0.5 * (p[1:] + p[:-1]) * np.diff(v)) / (n * rt)
        total += float(np.sum(np.where(dm < 0.0, -dm, 0.0))) if np.all(np.isfinite(dm)) else math.nan
    return total
