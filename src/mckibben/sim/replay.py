"""Open-loop replays of recorded commands: many (plant, log) runs in one compiled call.

A calibration compares a plant's outputs with a log's under the log's own
commands: each candidate parameter set is driven open loop by the recorded
commands, and a finite-difference Jacobian needs many such runs at once.
:func:`replay_batch` takes any number of :class:`ReplayRun` (a plant, the
log's times and commands, a start), groups them by compiled kernel, pads
each group's logs to its longest and replays the whole group in one call of
a template specialised with the plant's own pieces (``advance``, or
``advance_pressures`` on a plant with ``PRESSURE_COMMANDS = 2``), exactly as
:class:`~mckibben.sim.vector.VectorPlant` is. Runs never interact: a run's
output is the same, to the bit, alone or in a batch, on one thread or many.

The commands of a run are those of the plant's kernel:

* one command (``PRESSURE_COMMANDS = 0``): the plant's ``u``; on the twin
  (:class:`~mckibben.models.rig.TwinPlant`) the converter's set pressure
  over its full scale, ``u = P_set / p_max`` in [0, 1]; on the
  phenomenological :class:`~mckibben.models.plant.MusclePlant` the
  activation, ``u F_max`` the muscle's force at rest length;
* two commands (the joint): the two muscles' pressure commands, Pa (the
  joint's ``P0`` schedule and clock play no part).

Command ``k`` is held over ``[t_k, t_{k+1})``. No external force acts (the
one-command kernels take ``fe = 0``; the slots of :data:`EXTERNAL_SLOTS`
of the packed parameters are set to 0). Each run takes RK4 substeps of
``hsub = dt_max / plant.substeps(dt_max)`` s, ``dt_max`` its longest
interval: the rule of ``experiments.joint_data.replay_log``, which this
replays to the bit.

References
----------
Tondu 2014, Eq. (3)-(6); Section 4 (the antagonistic pair).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import validate_finite, validate_vector
from ..errors import ParameterError, SimulationError
from ._specialise import specialise
from .counters import COUNTERS

__all__ = ["ReplayRun", "ReplayResult", "replay_batch", "replay_steps", "PARALLEL_MIN_RUNS", "EXTERNAL_SLOTS",
           "PRESSURE_STATES", "MAX_REPLAY_STEPS", "COMMAND_RANGE", "PRESSURE_RANGE_PA"]

MAX_REPLAY_STEPS = 100_000_000
"""Most RK4 substeps of one run (about 10-20 s of one core): a stiffer plant is refused rather than left to run
for minutes (a tiny moving mass or converter lag, a huge viscous or friction term)."""


PRESSURE_RANGE_PA = (-1e5, 1e7)
"""The loose range of a pressure command or start pressure, Pa (-1 to 100 bar)."""
COMMAND_RANGE = {1: (-10.0, 10.0, "the plant's u, a fraction of its full scale (about 0 to 1)"),
                 2: (*PRESSURE_RANGE_PA, "pressure commands, Pa (-1 to 100 bar)")}
"""Per number of commands: the loose range a run's commands must lie in, and what they are; beyond, they are
in another unit (Pa given as ``u``, bar or kPa given as Pa)."""


def _check_range(name: str, a: np.ndarray, lo: float, hi: float, what: str) -> None:
    bad = (a < lo) | (a > hi)
    if np.any(bad):
        k = tuple(int(i[0]) for i in np.nonzero(bad))
        raise ParameterError(f"`{name}` must be {what}, within {lo:g} to {hi:g}; got {a[k]:g} at {k}: wrong unit?")


def replay_steps(plant, t) -> int:
    """RK4 substeps a replay of ``plant`` over the sample times ``t`` (s) takes: the substeps of its longest
    interval (``plant.substeps``) times its intervals."""
    steps = np.diff(np.asarray(t, dtype=float))
    return int(plant.substeps(float(np.max(steps)))) * int(steps.size)


PARALLEL_MIN_RUNS = 4
"""From this many runs on, a group's runs are shared among numba's threads (each run is a whole log, so a
few are enough to pay for waking the threads)."""
EXTERNAL_SLOTS = ("tau_ext",)
"""Names of packed-parameter slots holding an external force or torque (N, N m): 0 in a replay."""
PRESSURE_STATES = {1: (("p", "pc"),), 2: (("p1", "pc1"), ("p2", "pc2"))}
"""Per number of commands, each chamber's pressure states by layout name (the muscle's and its converter's
output), Pa: what :attr:`ReplayRun.pressures0` sets."""
_TEMPLATES = {0: ("mckibben.sim._replay", "advance"), 2: ("mckibben.sim._replay_pressures", "advance_pressures")}


def _commands_of(plant) -> int:
    """Columns of ``plant``'s commands (1, or its ``PRESSURE_COMMANDS``); refuses what is no such plant."""
    n = getattr(plant, "PRESSURE_COMMANDS", None)
    if n not in _TEMPLATES or not getattr(plant, "KERNELS", ""):
        raise ParameterError(f"`plant` must be a plant with compiled kernels and PRESSURE_COMMANDS 0 or 2; "
                             f"got {type(plant).__name__} (PRESSURE_COMMANDS {n!r})")
    return n or 1


@dataclass(frozen=True)
class ReplayRun:
    """One plant driven open loop by one log's commands.

    Parameters
    ----------
    plant : Plant
        Any plant with a compiled ``advance`` (one command) or
        ``advance_pressures`` (``PRESSURE_COMMANDS = 2``).
    t : ndarray, shape (n,)
        Sample times, s, strictly increasing (n >= 2; not necessarily uniform).
    commands : ndarray, shape (n, m)
        ``m = 1``: the plant's ``u`` (see the module docstring); ``m = 2``:
        the two pressure commands, Pa. Row ``k`` is held over ``[t_k, t_{k+1})``
        (the last row is not applied). Finite.
    x0 : float
        Start position at rest, m (rad on a joint), clipped into
        ``[plant.x_min, plant.x_max]``.
    pressures0 : ndarray, shape (m,), optional
        Start pressure of each chamber, Pa: every pressure state of the
        chamber (:data:`PRESSURE_STATES`) starts there. None: the plant's
        ``initial_state`` default.

    References
    ----------
    Tondu 2014, Eq. (3)-(6).
    """

    plant: object
    t: np.ndarray
    commands: np.ndarray
    x0: float
    pressures0: np.ndarray | None = None

    def __post_init__(self) -> None:
        m = _commands_of(self.plant)
        t = validate_vector("t", self.t).copy()
        if t.size < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0.0):
            raise ParameterError(f"`t` must hold at least 2 finite times increasing strictly, s; got {t.size} "
                                 f"samples, smallest step {np.min(np.diff(t)) if t.size > 1 else np.nan:g} s")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "commands", _matrix("commands", self.commands, (t.size, m)))
        _check_range("commands", self.commands, *COMMAND_RANGE[m])
        object.__setattr__(self, "x0", validate_finite("x0", self.x0))
        n = replay_steps(self.plant, t)
        if n > MAX_REPLAY_STEPS:
            raise SimulationError(f"`plant` is too stiff to replay: {n:.3g} RK4 substeps over these {t.size} samples "
                                  f"(more than {MAX_REPLAY_STEPS:.0e}; its fastest rate {self.plant.fastest_rate():.3g}"
                                  " 1/s: a tiny mass, inertia or lag, or a huge viscous or friction term)")
        if self.pressures0 is not None:
            object.__setattr__(self, "pressures0", _matrix("pressures0", self.pressures0, (m,)))
            _check_range("pressures0", self.pressures0, *PRESSURE_RANGE_PA, "start pressures, Pa (-1 to 100 bar)")
            names = self.plant.layouts()[1]
            missing = [n for chamber in PRESSURE_STATES[m] for n in chamber if n not in names]
            if missing:
                raise ParameterError(f"`pressures0` must be None for {type(self.plant).__name__}: its state has "
                                     f"no pressure {', '.join(missing)}")


def _matrix(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (a copy), else :class:`ParameterError` naming ``name``."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be an array of numbers; got {type(value).__name__}") from None
    if a.shape != shape:
        raise ParameterError(f"`{name}` must have shape {shape} (the samples and the plant's commands); "
                             f"got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"`{name}` must be finite; got {np.count_nonzero(~np.isfinite(a))} non-finite entries")
    return a


@dataclass(frozen=True)
class ReplayResult:
    """What :func:`replay_batch` gives back, run by run in the order given.

    Attributes
    ----------
    outputs : dict of str to list of ndarray
        Per state name (the plant's state layout: ``"x"``, ``"p"`` on the
        twin, ``"p1"``, ``"p2"`` on the joint, SI), one array of shape
        ``(n_r,)`` per run: the state at each sample (NaN from where the
        state turned non-finite).
    ok : ndarray of bool, shape (R,)
        False where a run's state turned non-finite.
    counters : ndarray of int64, shape (R, COUNTERS.size)
        Each run's event counters (layout :data:`~mckibben.sim.counters.COUNTERS`;
        ``diverged_at``: the first non-finite sample, -1 if none).
    """

    outputs: dict
    ok: np.ndarray
    counters: np.ndarray


def replay_batch(runs, *, outputs=("x",), parallel: bool | None = None) -> ReplayResult:
    """Replay every run open loop: one compiled call per group of runs on the same compiled kernel.

    Parameters
    ----------
    runs : sequence of ReplayRun
        The runs (at least one), each its own plant and log (logs may
        differ in length: a group is padded to its longest).
    outputs : sequence of str
        State names to record at each sample (in every run's state layout).
    parallel : bool or None
        Share a group's runs among numba's threads (None: from
        :data:`PARALLEL_MIN_RUNS` runs on). The results are the same either way.

    Returns
    -------
    ReplayResult

    References
    ----------
    Tondu 2014, Eq. (3)-(6); Section 4.
    """
    runs = _checked_runs(runs)
    names = _checked_outputs(outputs, runs)
    if parallel is not None and not isinstance(parallel, bool):
        raise ParameterError(f"`parallel` must be True, False or None; got {parallel!r}")
    ok = np.zeros(len(runs), dtype=bool)
    counters = np.zeros((len(runs), COUNTERS.size), dtype=np.int64)
    found = {n: [None] * len(runs) for n in names}
    for (template, kern, piece, _, _), rows in _groups(runs).items():
        mod = specialise(template, {piece: f"{kern}:{piece}", "start": f"{kern}:start"})
        group = [runs[i] for i in rows]
        arrays = _packed_group(group, names)
        out, g_ok, g_cnt = arrays[-3:]
        wide = parallel if parallel is not None else len(group) >= PARALLEL_MIN_RUNS
        (mod.replay_parallel if wide else mod.replay_serial)(*arrays)
        for g, i in enumerate(rows):
            ok[i] = g_ok[g]
            counters[i] = g_cnt[g]
            for c, n in enumerate(names):
                found[n][i] = out[g, :group[g].t.size, c].copy()
    return ReplayResult(found, ok, counters)


def _checked_runs(runs) -> list:
    try:
        runs = list(runs)
    except TypeError:
        raise ParameterError(f"`runs` must be a sequence of ReplayRun; got {type(runs).__name__}") from None
    if not runs:
        raise ParameterError("`runs` must hold at least one ReplayRun; got none")
    for i, r in enumerate(runs):
        if not isinstance(r, ReplayRun):
            raise ParameterError(f"`runs[{i}]` must be a ReplayRun; got {type(r).__name__}")
    return runs


def _checked_outputs(outputs, runs) -> tuple[str, ...]:
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    if not names:
        raise ParameterError("`outputs` must name at least one state; got none")
    for r in runs:
        layout = r.plant.layouts()[1]
        for n in names:
            if n not in layout:
                raise ParameterError(f"`outputs` must be state names of every run's plant "
                                     f"({type(r.plant).__name__}: {', '.join(layout.names)}); got {n!r}")
    return tuple(dict.fromkeys(names))


def _groups(runs) -> dict[tuple, list[int]]:
    """Run indices by compiled kernel: (template, kernel module, piece, parameter and state sizes)."""
    from .kernels import plant_kernels

    groups: dict[tuple, list[int]] = {}
    for i, r in enumerate(runs):
        template, piece = _TEMPLATES[r.plant.PRESSURE_COMMANDS]
        pl, sl = r.plant.layouts()
        key = (template, plant_kernels(r.plant).__name__, piece, pl.size, sl.size)
        groups.setdefault(key, []).append(i)
    return groups


def _start_state(run: ReplayRun) -> np.ndarray:
    """The run's state at rest at its (clipped) ``x0`` with its start pressures (before the kernel's ``start``)."""
    plant = run.plant
    st = plant.initial_state(float(np.clip(run.x0, plant.x_min, plant.x_max)))
    if run.pressures0 is not None:
        layout = plant.layouts()[1]
        for chamber, p in zip(PRESSURE_STATES[run.commands.shape[1]], run.pressures0):
            for name in chamber:
                st[layout.index(name)] = p
    return st


def _packed_group(group: list, names: tuple[str, ...]) -> tuple:
    """The template's arguments for ``group`` (runs on one kernel), logs padded to the longest."""
    n_max = max(r.t.size for r in group)
    m = group[0].commands.shape[1]
    params, states = group[0].plant.layouts()
    pp = np.stack([r.plant.pack() for r in group])
    for name in EXTERNAL_SLOTS:
        if name in params:
            pp[:, params.index(name)] = 0.0
    ps = np.stack([_start_state(r) for r in group])
    cmd = np.zeros((len(group), n_max, m))
    dts = np.zeros((len(group), n_max - 1))
    hsub = np.empty(len(group))
    lengths = np.array([r.t.size for r in group], dtype=np.int64)
    for g, r in enumerate(group):
        steps = np.diff(r.t)
        cmd[g, :r.t.size] = r.commands
        dts[g, :steps.size] = steps
        dt_max = float(np.max(steps))
        hsub[g] = dt_max / r.plant.substeps(dt_max)
    cols = np.array([states.index(n) for n in names], dtype=np.int64)
    out = np.full((len(group), n_max, cols.size), np.nan)
    ok = np.zeros(len(group), dtype=bool)
    cnt = np.zeros((len(group), COUNTERS.size), dtype=np.int64)
    return pp, ps, cmd, dts, hsub, lengths, cols, out, ok, cnt
