"""Closed-loop simulation of a muscle plant under the integral controller."""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import write_csv
from .._validate import validate_choice, validate_interval, validate_positive
from ..control.integral import IntegralController
from ..control.reference import as_reference, check_range
from ..errors import ParameterError, SimulationWarning
from ..models.plant import MusclePlant
from ..models.rig import TwinPlant
from . import _kernels, _twin

__all__ = [
    "simulate",
    "SimulationResult",
    "SimulationWarning",
    "METHODS",
    "MODE_NAMES",
    "DEFAULT_DT",
]

METHODS = ("hybrid", "moreau")
"""Engines of :func:`simulate`: exact event-driven hybrid, or first-order Moreau-Jean."""
MODE_NAMES = {0: "slip", 1: "stick", 2: "rest", 3: "hard-stop", -1: "diverged"}
"""Meaning of the codes in ``SimulationResult.mode``."""
DEFAULT_DT = 1e-3
"""Default output (and continuous-control) step, s."""

_STIFF_TARGET = 0.5


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Trajectory of one closed-loop simulation, sampled every ``dt``.

    Attributes
    ----------
    t : ndarray, shape (n+1,)
        Time, s.
    x, v : ndarray, shape (n+1,)
        Contraction (m) and its rate (m/s).
    u : ndarray, shape (n+1,)
        Activation applied to the muscle, in [0, 1].
    z : ndarray, shape (n+1,)
        Controller integral ``int (x_d - x) dt``, m s.
    x_ref : ndarray, shape (n+1,)
        Reference as seen by the integral (after the reference lag, if any), m.
    mode : ndarray of int8, shape (n+1,)
        0 slip, 1 stick, 2 resting on the rest stop, 3 at the hard stop x_max.
    counters : dict
        Event counts (``stick_slip_transitions``, ``hard_stop_contacts``,
        ``rest_landings``, ``lift_offs``, ``reversals``, ``events``,
        ``substeps``, ``event_storms``).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    u: np.ndarray
    z: np.ndarray
    x_ref: np.ndarray
    mode: np.ndarray
    counters: dict
    plant: MusclePlant
    controller: IntegralController
    method: str
    dt: float
    diverged_at: float | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
    extras: dict = field(default_factory=dict)
    """Plant-specific columns (name with unit -> array), e.g. pressures of the twin."""

    @property
    def stick_slip_transitions(self) -> int:
        """Number of stick -> slip and slip -> stick switches mid-stroke."""
        return int(self.counters["stick_slip_transitions"])

    @property
    def limit_contact(self) -> bool:
        """True if the hard stop x_max was hit or the muscle fell back onto its rest stop."""
        return bool(self.counters["hard_stop_contacts"] or self.counters["rest_landings"])

    @property
    def command(self) -> np.ndarray:
        """Unclipped controller command ``k_I * z`` (dimensionless)."""
        return self.controller.k_i * self.z

    @property
    def saturated(self) -> bool:
        """True if the command reached the upper bound u = 1 at any sample."""
        return bool(np.any(self.command >= 1.0))

    @property
    def diverged(self) -> bool:
        """True if the state became non-finite."""
        return self.diverged_at is not None

    def columns(self) -> dict[str, np.ndarray]:
        """The trajectory as named columns (SI units in the names)."""
        return {
            "t_s": self.t,
            "x_ref_m": self.x_ref,
            "x_m": self.x,
            "v_mps": self.v,
            "u": self.u,
            "integral_ms": self.z,
            **self.extras,
            "mode": self.mode.astype(int),
        }

    def to_csv(self, path) -> Path:
        """Write the trajectory to a CSV file; returns its path."""
        return write_csv(self.columns(), path)


def _grid(t_end: float, dt: float) -> tuple[np.ndarray, int]:
    t_end = validate_positive("t_end", t_end, "s")
    dt = validate_positive("dt", dt, "s")
    if dt > t_end:
        raise ParameterError(f"`dt` must be <= t_end = {t_end:g} s; got {dt:g}")
    n = int(math.ceil(t_end / dt - 1e-9))
    if n > 50_000_000:
        raise ParameterError(
            f"`t_end / dt` must be <= 5e7 output samples; got {n} (t_end={t_end:g} s, dt={dt:g} s)"
        )
    return np.arange(n + 1) * dt, n


def _sample_reference(ref, t: np.ndarray, x_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference at the left and right ends of the output intervals ``t`` (s), m, checked against the stroke."""
    ra = np.asarray(ref.value(t[:-1]), dtype=float)
    rb = np.asarray(ref.value(np.nextafter(t[1:], -np.inf)), dtype=float)
    check_range(ref, np.concatenate([ra, rb]), x_max=x_max)
    return ra, rb


def _lag_prefilter(ra: np.ndarray, rb: np.ndarray, dt: float, lag: float, w0: float):
    """Exact first-order response to the piecewise-linear reference, at the grid.

    Over each interval ``w_{k+1} = e w_k + b_k`` with ``e = exp(-dt/T)``, a
    linear recurrence that ``lfilter`` runs in compiled code.
    """
    from scipy.signal import lfilter  # imported here: scipy.signal is slow to import

    e = math.exp(-dt / lag)
    slope = (rb - ra) / dt
    p0 = ra - lag * slope
    b = p0 + slope * dt - e * p0
    w, _ = lfilter([1.0], [1.0, -e], b, zi=[e * w0])
    return np.concatenate(([w0], w))


def _substeps(plant: MusclePlant, controller: IntegralController, dt: float) -> int:
    """RK4 substeps per output step from a bound on the field's fastest rate."""
    p = plant.kernel_parameters()
    G, cv, rs, rk, vk = p[1], p[4], p[5], p[6], p[7]
    rate = G * cv + math.sqrt(G / plant.x_max)
    law = int(p[3])
    if law == 2:
        rate += G * abs(rk - rs) / vk
    if controller.lag > 0.0 and not controller.sampled:
        rate += 1.0 / controller.lag
    if not math.isfinite(rate):
        return 1  # the kernel will flag the non-finite state itself
    return max(1, int(math.ceil(dt * rate / _STIFF_TARGET)))


def simulate(
    plant: MusclePlant,
    controller: IntegralController,
    reference,
    *,
    t_end: float,
    dt: float = DEFAULT_DT,
    method: str = "hybrid",
    x0: float = 0.0,
    external_force=None,
) -> SimulationResult:
    """Simulate the closed loop of ``plant`` under ``controller`` tracking ``reference``.

    Parameters
    ----------
    plant : MusclePlant
    controller : IntegralController
        Continuous (``period=None``) or sampled; ``period`` must be a whole
        multiple of ``dt`` and shorter than ``t_end``.
    reference : reference object, float (m) or callable t -> x (m)
        Must stay within [0, x_max]; a :class:`Step` target within (0, x_max).
    t_end : float
        Horizon, s. The last output sample is the first multiple of ``dt``
        at or after ``t_end`` (``t_end=1, dt=0.3`` ends at 1.2 s).
    dt : float
        Output step, s. The hybrid engine resolves events inside a step
        exactly; the Moreau-Jean engine is first order in ``dt``.
    method : {"hybrid", "moreau"}
    x0 : float
        Initial contraction, m, at rest (v = 0).
    external_force : callable t -> N, optional
        A force on the load (N, positive upward: it helps the muscle), e.g.
        an operator catching the load. Read at the start of each output
        step and held over it. TwinPlant only.

    Returns
    -------
    SimulationResult

    Warns
    -----
    SimulationWarning
        If the state becomes non-finite (an unstable gain: the samples after
        ``diverged_at`` are NaN) or the event guard trips (more than 200
        stick/slip events inside one output step; the rest of that step is
        skipped). Both are results, not failures: the stability bounds
        bisect on divergence, so neither raises :class:`SimulationError`.

    Notes
    -----
    The reference is taken as linear between output samples (a step inside
    an interval is spread over that interval). With ``lag_on="reference"``
    in continuous mode the reference is pre-filtered exactly at the samples.

    References
    ----------
    Tondu 2014, Eq. (3)-(7).
    """
    from ..control.pressure import PressureController

    if isinstance(plant, TwinPlant):
        if isinstance(controller, PressureController):
            controller = controller.normalised(plant)
        elif isinstance(controller, IntegralController) and controller.period is None:
            controller = dataclasses.replace(controller, period=plant.mechanics.period)
    elif not isinstance(plant, MusclePlant):
        raise ParameterError(f"`plant` must be a MusclePlant or a TwinPlant; got {type(plant).__name__}")
    if isinstance(controller, PressureController):
        raise ParameterError("a PressureController (bar) drives a TwinPlant only; use IntegralController here")
    if not isinstance(controller, IntegralController):
        raise ParameterError(
            f"`controller` must be an IntegralController; got {type(controller).__name__}"
        )
    method = validate_choice("method", method, METHODS)
    if isinstance(plant, TwinPlant) and method != "hybrid":
        raise ParameterError(f"`method` must be 'hybrid' for a TwinPlant; got {method!r}")
    ref = as_reference(reference)
    t, n = _grid(t_end, dt)
    x_max = plant.x_max
    x0 = validate_interval("x0", x0, 0.0, x_max, unit="m")

    t_left = t[:-1]
    ra, rb = _sample_reference(ref, t, x_max)

    per = _steps_per_period(controller, dt, t_end)

    state0 = controller.init(x0)
    if isinstance(plant, TwinPlant):
        fe = _external_force(external_force, t_left)
        return _simulate_twin(plant, controller, ra, fe, t, n, dt, per, x0, state0)
    if external_force is not None:
        raise ParameterError("`external_force` is supported for a TwinPlant only")
    lag = controller.lag
    x_ref_seen = np.append(ra, rb[-1])
    if controller.lag_on == "reference" and lag > 0.0 and not controller.sampled:
        wgrid = _lag_prefilter(ra, rb, dt, lag, state0.w)
        ra = wgrid[:-1].copy()
        rb = wgrid[1:].copy()
        x_ref_seen = wgrid
        lag_kernel = 0.0
    else:
        lag_kernel = lag

    p = plant.kernel_parameters()
    c = _controller_array(controller, lag_kernel, per)
    xs = np.empty(n + 1)
    vs = np.empty(n + 1)
    zs = np.empty(n + 1)
    ws = np.empty(n + 1)
    us = np.empty(n + 1)
    modes = np.empty(n + 1, dtype=np.int8)
    cnt = np.zeros(9, dtype=np.int64)
    w0 = state0.w
    if method == "hybrid":
        _kernels.simulate_hybrid(
            p, c, ra, rb, dt, _substeps(plant, controller, dt), x0, state0.z, w0,
            xs, vs, zs, ws, us, modes, cnt,
        )
    else:
        _kernels.simulate_moreau(p, c, ra, rb, dt, x0, state0.z, w0, xs, vs, zs, ws, us, modes, cnt)

    return _finish(plant, controller, method, dt, t, xs, vs, us, zs, x_ref_seen, modes, cnt,
                   event_limit=_kernels._MAX_EVENTS_PER_INTERVAL)


def _steps_per_period(controller: IntegralController, dt: float, t_end: float, name: str = "controller") -> int:
    """Output steps per controller sample (1 for continuous control).

    The period must be a whole multiple of ``dt`` (s) and shorter than the
    horizon ``t_end`` (s): a controller that never updates after t = 0
    holds its first output over the whole run, which is no closed loop.
    """
    if not controller.sampled:
        return 1
    if not controller.period < t_end:
        raise ParameterError(
            f"`{name}.period` must be shorter than t_end = {t_end:g} s (at least one update after t = 0); "
            f"got {controller.period:g} s"
        )
    ratio = controller.period / dt
    per = int(round(ratio))
    if per < 1 or abs(ratio - per) > 1e-9 * max(1.0, ratio):
        raise ParameterError(
            f"`{name}.period` must be a whole multiple of dt = {dt:g} s; got {controller.period:g} s"
        )
    return per


def _twin_substeps(plant: TwinPlant, dt: float) -> int:
    """RK4 substeps per output step of the twin, from its fastest rate."""
    return max(1, int(math.ceil(dt * plant.fastest_rate() / _STIFF_TARGET)))


def _controller_array(controller: IntegralController, lag_kernel: float, per: int) -> np.ndarray:
    """The controller parameter array ``c`` of the kernels."""
    return np.array(
        [
            controller.k_i,
            lag_kernel,
            1.0 if controller.lag_on == "reference" else 0.0,
            1.0 if controller.anti_windup else 0.0,
            1.0 if controller.sampled else 0.0,
            controller.period if controller.sampled else 0.0,
            float(per),
        ]
    )


def _external_force(fn, t_left: np.ndarray) -> np.ndarray:
    if fn is None:
        return np.zeros(t_left.size)
    if not callable(fn):
        raise ParameterError(f"`external_force` must be a callable t -> N; got {type(fn).__name__}")
    fe = np.broadcast_to(np.asarray(fn(t_left), dtype=float), t_left.shape).copy()
    if not np.all(np.isfinite(fe)):
        raise ParameterError("`external_force` must be finite; it returned NaN or infinite values")
    return fe


def _simulate_twin(plant: TwinPlant, controller, ra, fe, t, n, dt, per, x0, state0) -> SimulationResult:
    """The rig twin through the twin kernel; same result type, plus pressure columns."""
    q = plant.kernel_parameters()
    c = _controller_array(controller, controller.lag, per)
    nsub = _twin_substeps(plant, dt)
    xs, vs, zs, ws, us, ps, pcs = (np.empty(n + 1) for _ in range(7))
    modes = np.empty(n + 1, dtype=np.int8)
    cnt = np.zeros(9, dtype=np.int64)
    _twin.simulate_twin(q, c, ra, fe, dt, nsub, x0, 0.0, state0.z, state0.w, xs, vs, zs, ws, us, ps, pcs, modes, cnt)
    x_ref_seen = np.append(ra, ra[-1])
    return _finish(
        plant, controller, "hybrid", dt, t, xs, vs, us, zs, x_ref_seen, modes, cnt,
        extras={"p_muscle_bar": ps / 1e5, "p_converter_bar": pcs / 1e5},
        event_limit=_twin._MAX_EVENTS_PER_INTERVAL,
    )


def _finish(plant, controller, method, dt, t, xs, vs, us, zs, x_ref_seen, modes, cnt, *,
            extras=None, event_limit) -> SimulationResult:
    counters = {
        "stick_slip_transitions": int(cnt[0]),
        "hard_stop_contacts": int(cnt[1]),
        "rest_landings": int(cnt[2]),
        "lift_offs": int(cnt[3]),
        "reversals": int(cnt[4]),
        "events": int(cnt[5]),
        "substeps": int(cnt[6]),
        "event_storms": int(cnt[7]),
    }
    notes: list[str] = []
    diverged_at = None
    if cnt[8] >= 0:
        diverged_at = float(t[int(cnt[8])])
        notes.append(f"state became non-finite at t = {diverged_at:g} s; samples after it are NaN")
    if cnt[7] > 0:
        notes.append(
            f"event guard tripped in {int(cnt[7])} output step(s): more than "
            f"{event_limit} stick/slip events inside one step"
        )
    for msg in notes:
        warnings.warn(msg, SimulationWarning, stacklevel=3)
    return SimulationResult(
        t=t,
        x=xs,
        v=vs,
        u=us,
        z=zs,
        x_ref=x_ref_seen,
        mode=modes,
        counters=counters,
        plant=plant,
        controller=controller,
        method=method,
        dt=float(dt),
        diverged_at=diverged_at,
        warnings=tuple(notes),
        extras=extras or {},
    )


