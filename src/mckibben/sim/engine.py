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
from ..control.base import Controller
from ..control.reference import ArrayReference, Step, StepSequence, as_reference, check_range
from ..errors import ParameterError, SimulationWarning
from ..models.base import Plant
from .counters import C_DIVERGED_AT, COUNTERS, MAX_EVENTS_PER_INTERVAL
from . import _continuous
from .kernels import driver_for
from .sensing import Sensor, pack_sensor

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
_LOOKUP_REFERENCES = (Step, StepSequence, ArrayReference)
"""References whose ``value`` is a pure lookup per time (where/searchsorted/interp): sampled in one call."""
_COUNTER_SLOTS = tuple((j, name) for j, name in enumerate(COUNTERS.names) if j != C_DIVERGED_AT)
"""The counters reported by name (every slot but ``diverged_at``), computed once."""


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
        Controller integral ``int (x_d - x) dt``, m s (NaN for a controller without one).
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
    plant: Plant
    controller: Controller
    method: str
    dt: float
    diverged_at: float | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
    extras: dict = field(default_factory=dict)
    """Plant-specific columns (name with unit -> array), e.g. pressures of the twin."""
    states: dict = field(default_factory=dict)
    """Every recorded state by name (plant states, then the controller's), arrays of shape (n+1,)."""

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
        """Unclipped controller command (dimensionless; ``k_I * z`` for the integral controller)."""
        return self.controller.unclipped({"z": self.z, **self.states}, self.u)

    @property
    def saturated(self) -> bool:
        """True if the unclipped command reached the top of the controller's output range at any sample."""
        return bool(np.any(self.command >= self.controller.output_range[1]))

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


def _sample_reference(ref, t: np.ndarray, x_max: float, x_min: float = 0.0,
                      unit: str = "m") -> tuple[np.ndarray, np.ndarray]:
    """The reference at the left and right ends of the output intervals ``t`` (s), m, checked against the stroke."""
    n = t.size - 1
    if type(ref) in _LOOKUP_REFERENCES:  # exactly elementwise (a lookup): one call on both ends
        ends = np.empty(2 * n)
        ends[:n] = t[:-1]
        np.nextafter(t[1:], -np.inf, out=ends[n:])
        both = np.asarray(ref.value(ends), dtype=float)
        ra, rb = both[:n], both[n:]
    else:  # a user's function or a SIMD-evaluated one: called as before, once per end
        ra = np.asarray(ref.value(t[:-1]), dtype=float)
        rb = np.asarray(ref.value(np.nextafter(t[1:], -np.inf)), dtype=float)
        both = np.concatenate([ra, rb])
    check_range(ref, both, x_max=x_max, x_min=x_min, unit=unit)
    return ra, rb


def lag_prefilter(ra: np.ndarray, rb: np.ndarray, dt: float, lag: float, w0: float):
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




def prepare(plant, controller, dt: float | None = None) -> tuple[Plant, Controller]:
    """Check the pair and bring the controller to the plant's terms.

    A controller with a ``normalised(plant)`` method (the pressure
    controller in bar) is converted; a controller without ``period`` takes
    the plant's :attr:`~mckibben.models.base.Plant.default_period` unless the
    plant runs it in continuous time (``plant.CONTINUOUS``); a plant with no
    default period but ``SAMPLES_AT_DT`` (the ideal joint) samples it at the
    output step ``dt`` (s).
    """
    if not isinstance(plant, Plant):
        raise ParameterError(f"`plant` must follow the Plant protocol (models.base.Plant); got {type(plant).__name__}")
    if hasattr(controller, "normalised") and not isinstance(controller, Controller):
        controller = controller.normalised(plant)
    if not isinstance(controller, Controller):
        raise ParameterError(
            f"`controller` must follow the Controller protocol (control.base.Controller); got {type(controller).__name__}"
        )
    if controller.period is None and controller.name not in plant.CONTINUOUS:
        period = plant.default_period
        if period is None and dt is not None and getattr(plant, "SAMPLES_AT_DT", False):
            period = float(dt)
        if period is None:
            raise ParameterError(
                f"`controller.period` must be set: the {controller.name!r} controller has no continuous-time form "
                f"on a {type(plant).__name__} (continuous: {', '.join(plant.CONTINUOUS) or 'none'}); "
                "e.g. period = dt"
            )
        controller = dataclasses.replace(controller, period=period)
    return plant, controller


def simulate(
    plant,
    controller,
    reference,
    *,
    t_end: float,
    dt: float = DEFAULT_DT,
    method: str = "hybrid",
    x0: float | None = None,
    external_force=None,
    sensor: Sensor | None = None,
) -> SimulationResult:
    """Simulate the closed loop of ``plant`` under ``controller`` tracking ``reference``.

    Parameters
    ----------
    plant : Plant
        A :class:`~mckibben.models.plant.MusclePlant`, a
        :class:`~mckibben.models.rig.TwinPlant` or any plant following
        :mod:`mckibben.models.base`.
    controller : Controller
        Any controller of :mod:`mckibben.control` (see its registry).
        Sampled controllers (``period`` set) run through the engine's one
        compiled driver; ``period`` must be a whole multiple of ``dt`` and
        shorter than ``t_end``. Without ``period``, a controller the plant
        runs in continuous time (the integral law on the muscle plant) uses
        the plant's exact continuous kernel; any other takes the plant's
        default period (the twin's) or is refused.
    reference : reference object, float (m) or callable t -> x (m)
        Must stay within [0, x_max]; a :class:`Step` target within (0, x_max).
    t_end : float
        Horizon, s. The last output sample is the first multiple of ``dt``
        at or after ``t_end`` (``t_end=1, dt=0.3`` ends at 1.2 s).
    dt : float
        Output step, s. The hybrid engine resolves events inside a step
        exactly; the Moreau-Jean engine is first order in ``dt``.
    method : {"hybrid", "moreau"}
        ``"moreau"``: the independent first-order oracle, for the integral
        controller on the muscle plant only.
    x0 : float or None
        Initial position at rest (v = 0): contraction in m (default 0, the
        muscle vented, the controller empty). On a plant with
        ``EQUILIBRIUM_START`` (the joint: angle in rad) the run starts at
        rest at the equilibrium of ``x0`` (default: a step's level before
        the step, else the reference at t = 0),
        with the pressures and the controller state that hold it there.
    external_force : callable t -> N, optional
        A force on the load (N, positive upward: it helps the muscle), e.g.
        an operator catching the load; on a joint a torque (N m, positive
        raising the angle). Read at the start of each output step and held
        over it; plants whose kernels take it (the twins, the joint).
    sensor : Sensor, optional
        The sensor chain of a sampled loop (:class:`~mckibben.sim.Sensor`):
        noise and resolution of the position the controller reads, and a
        dead time (whole output steps) before its command reaches the plant.
        ``u`` then holds the command applied to the plant. None (or an idle
        sensor): the ideal loop. Refused with a continuous controller.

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
    plant, controller = prepare(plant, controller, dt)
    method = validate_choice("method", method, METHODS)
    ref = as_reference(reference)
    t, n = _grid(t_end, dt)
    ra, rb = _sample_reference(ref, t, plant.x_max, plant.x_min, plant.POSITION_UNIT)
    if x0 is None:
        x0 = initial_level(ref, ra) if plant.EQUILIBRIUM_START else 0.0
    x0 = validate_interval("x0", x0, plant.x_min, plant.x_max, unit=plant.POSITION_UNIT)
    per = steps_per_period(controller, dt, t_end)
    continuous = controller.period is None
    if method == "moreau" and not ("moreau" in plant.methods and controller.name in plant.CONTINUOUS):
        raise ParameterError(
            f"`method` must be 'hybrid' for a {type(plant).__name__} with a {controller.name!r} controller "
            f"(the Moreau-Jean oracle runs {', '.join(plant.CONTINUOUS) or 'no controller'} on plants with "
            f"a memoryless friction law); got {method!r}"
        )
    if external_force is not None and not plant.EXTERNAL_FORCE:
        raise ParameterError(
            "`external_force` is supported for the twins and the joint only (plants whose kernels take a force); "
            f"got a {type(plant).__name__}"
        )
    sense = pack_sensor(sensor, dt)
    if continuous or method == "moreau":
        check_sensor_sampled(sensor, controller, method)
        return _run_continuous(plant, controller, ra, rb, t, n, dt, per, x0, method)
    fe = _external_force(external_force, t[:-1])
    return _run_driver(plant, controller, ra, rb, fe, sense, t, n, dt, per, x0)


def check_sensor_sampled(sensor, controller, method: str = "hybrid", name: str = "sensor") -> None:
    """Refuse a sensor that acts (noise, resolution or dead time) on a run without the driver's sampled loop."""
    if sensor is None or sensor.idle:
        return
    what = (f"a continuous {controller.name!r} controller (period None)" if controller.period is None
            else f"method {method!r}")
    raise ParameterError(
        f"`{name}` needs a sampled controller (period set) run by the hybrid engine; got {what}"
    )


def steps_per_period(controller, dt: float, t_end: float, name: str = "controller") -> int:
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


def _external_force(fn, t_left: np.ndarray) -> np.ndarray:
    if fn is None:
        return np.zeros(t_left.size)
    if not callable(fn):
        raise ParameterError(f"`external_force` must be a callable t -> N; got {type(fn).__name__}")
    fe = np.broadcast_to(np.asarray(fn(t_left), dtype=float), t_left.shape).copy()
    if not np.all(np.isfinite(fe)):
        raise ParameterError("`external_force` must be finite; it returned NaN or infinite values")
    return fe


def initial_level(ref, ra: np.ndarray) -> float:
    """Where a run on a plant with ``EQUILIBRIUM_START`` begins: a step's level before it (``Step.x0``, a
    sequence's first level), else the reference at t = 0 (m, or rad on a joint)."""
    if isinstance(ref, Step):
        return float(ref.x0)
    if isinstance(ref, StepSequence):
        return float(ref.levels[0])
    return float(ra[0])


def start_states(plant, controller, x0: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``(plant state, controller state, command)`` at the start of a run at ``x0`` (m, or rad on a joint).

    At rest and vented with an empty controller (command 0); on a plant with
    ``EQUILIBRIUM_START`` at rest at the equilibrium of ``x0``, with the
    controller in the state that holds the equilibrium command (its
    ``equilibrium_state``), and that command.

    Warns
    -----
    SimulationWarning
        Where the controller has no state that holds the command (a law
        without integral action, or a clipped command): it then starts
        empty, so the run does not start at rest (command 0 recorded).
    """
    if not plant.EQUILIBRIUM_START:
        return plant.initial_state(x0), controller.initial_state(x0), 0.0
    ps, u = plant.equilibrium_start(x0)
    try:
        cs = np.asarray(controller.equilibrium_state(x0, u), dtype=np.float64)
    except ParameterError as exc:
        warnings.warn(
            f"the {controller.name!r} controller cannot hold the start at x0 = {x0:g} {plant.POSITION_UNIT} "
            f"(command {u:.4g}: {exc}); it starts empty, so the run does not start at rest",
            SimulationWarning, stacklevel=4,
        )
        return ps, controller.initial_state(x0), 0.0
    return ps, cs, float(u)


def _run_driver(plant, controller, ra, rb, fe, sense, t, n, dt, per, x0) -> SimulationResult:
    """A sampled controller on any plant, through the one compiled driver."""
    p_layout, s_layout = plant.layouts()
    ps, cs, u0 = start_states(plant, controller, x0)
    rec_p = np.empty((n + 1, ps.size))
    rec_c = np.empty((n + 1, cs.size))
    us = np.empty(n + 1)
    cnt = np.zeros(COUNTERS.size, dtype=np.int64)
    hsub = dt / plant.substeps(dt)
    driver_for(plant, controller).drive(
        plant.pack(), ps, controller.pack(), cs, ra, fe, dt, per, float(controller.period), hsub, sense,
        rec_p, rec_c, us, cnt,
    )
    us[0] = u0  # the command that holds the state the run starts from (the driver records 0)
    states = {name: rec_p[:, j] for j, name in enumerate(s_layout.names)}
    states.update({name: rec_c[:, j] for j, name in enumerate(controller.STATE.names)})
    return _finish(plant, controller, "hybrid", dt, t, states, us, np.append(ra, rb[-1]), cnt)


def _run_continuous(plant, controller, ra, rb, t, n, dt, per, x0, method) -> SimulationResult:
    """The plant's own exact kernel for a controller it runs in continuous time (or its oracle)."""
    states, us, x_ref_seen, cnt, modes = _continuous.run(
        plant, controller, ra, rb, t, n, dt, per, x0, method
    )
    return _finish(plant, controller, method, dt, t, states, us, x_ref_seen, cnt, modes)


def _finish(plant, controller, method, dt, t, states, us, x_ref_seen, cnt, modes=None) -> SimulationResult:
    """Wrap a run's arrays; ``modes``: the int8 mode codes where the kernel gave them (else from ``states``)."""
    counts = cnt.tolist()
    counters = {name: counts[j] for j, name in _COUNTER_SLOTS}
    notes: list[str] = []
    diverged_at = None
    if counts[C_DIVERGED_AT] >= 0:
        diverged_at = float(t[counts[C_DIVERGED_AT]])
        notes.append(f"state became non-finite at t = {diverged_at:g} s; samples after it are NaN")
    if counters["event_storms"] > 0:
        notes.append(
            f"event guard tripped in {counters['event_storms']} output step(s): more than "
            f"{MAX_EVENTS_PER_INTERVAL} stick/slip events inside one step"
        )
    for msg in notes:
        warnings.warn(msg, SimulationWarning, stacklevel=4)
    if modes is None:
        mode = states["mode"]
        modes = np.where(np.isfinite(mode), mode, -1).astype(np.int8)
    z = states["z"] if "z" in states else np.full(t.size, np.nan)
    extras = {col: states[name] / div for col, (name, div) in plant.state_columns().items()}
    return SimulationResult(
        t=t, x=states["x"], v=states["v"], u=us, z=z, x_ref=x_ref_seen, mode=modes,
        counters=counters, plant=plant, controller=controller, method=method, dt=float(dt),
        diverged_at=diverged_at, warnings=tuple(notes), extras=extras, states=states,
    )
