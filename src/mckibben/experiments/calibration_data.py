"""The laas-elbow joint calibrated on the LAAS elbow's own logs, judged on logs it never saw.

:func:`calibrate_laas` frees the default joint parameters of the laas-elbow
preset (:data:`~mckibben.analysis.calibration.DEFAULT_FREE`), fits them by
simulation-based least squares (:func:`~mckibben.analysis.calibration.calibrate`)
on the fit logs of :mod:`mckibben.experiments.joint_data`
(:data:`~mckibben.experiments.joint_data.FIT_LOGS`), and replays every log on
the calibrated model, on the linear baseline the calibration fitted on the same
fit logs (a third-order transfer function with dead time from the pressures to
the angle, :mod:`mckibben.analysis.baseline`) and on the uncalibrated preset.
Beside the whole-log errors it reads what a linear model cannot have: the
static hysteresis, the settled angle at the end of each pressure plateau reached
from below and from above at the same pressures
(:func:`~mckibben.experiments.joint_data.settled_points_of`), and each step's
ringing (:func:`~mckibben.experiments.joint_data.step_ringing`).

References
----------
Tondu 2014, Section 4 and Eq. (1)-(6); data: gkharish/pneumaticarm_dentification (LAAS-CNRS), see
:mod:`mckibben.experiments.joint_data`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import DataError
from ..models.mckibben import BAR
from . import joint_data as jd

__all__ = ["FULL", "QUICK", "PAIR_TOL_BAR", "SERIES", "LaasCalibration", "calibrate_laas", "log_arrays",
           "plateau_table", "pair_table", "ringing_table", "RING_MIN_RAD", "ringing_summary"]

FULL = {"starts": 3, "max_evaluations": 30}
"""The search of the full calibration: starts, residual evaluations per start."""
QUICK = {"starts": 1, "max_evaluations": 8}
"""The quick calibration's (the end-to-end tests, a short docs build)."""
PAIR_TOL_BAR = 0.1
"""An up and a down plateau of one log pair when both pressures agree within this, bar."""
SERIES = ("measured", "model", "baseline")
"""The angles compared: the log's, the calibrated model's, the linear baseline's."""
RING_MIN_RAD = 0.005
"""A step rings when its first overshoot exceeds this, rad (five times the logs' angle noise): the frequency of a
step that does not is the noise's, not the link's."""


@dataclass(frozen=True)
class LaasCalibration:
    """The calibration of the laas-elbow preset on the LAAS logs, and how it predicts them.

    Attributes
    ----------
    found : bool
        Whether the logs were found; without them only ``message`` is set.
    message : str
        Why there is no result (empty when ``found``).
    quick : bool
        The quick search (:data:`QUICK`) rather than the full one (:data:`FULL`).
    search : dict
        The search run: ``starts`` and ``max_evaluations`` (residual evaluations per start).
    fit_logs, validation_logs : tuple of str
        The logs fitted and the held-out ones.
    calibration : Calibration or None
        The fit (:class:`~mckibben.analysis.calibration.Calibration`: values, intervals, notes, the baseline).
    held_out, fit : Validation or None
        The calibrated model and the baseline on the held-out and on the fit logs (errors in rad, traces).
    preset_held_out, preset_fit : Validation or None
        The uncalibrated preset on the same logs (no baseline).
    plateaus : dict of arrays
        Every plateau of every log (:func:`plateau_table`): settled angles, rad, of each of :data:`SERIES`.
    pairs : dict of arrays
        The up/down pairs (:func:`pair_table`): ``down - up`` of each series, rad.
    ringing : dict of arrays
        Each step between pressurised plateaus (:func:`ringing_table`).
    time_s : float
        Wall time of the whole study (reading, calibration, replays), s.
    """

    found: bool
    message: str = ""
    quick: bool = False
    search: dict = field(default_factory=dict)
    fit_logs: tuple = jd.FIT_LOGS
    validation_logs: tuple = jd.VALIDATION_LOGS
    calibration: object = None
    held_out: object = None
    fit: object = None
    preset_held_out: object = None
    preset_fit: object = None
    plateaus: dict = field(default_factory=dict)
    pairs: dict = field(default_factory=dict)
    ringing: dict = field(default_factory=dict)
    time_s: float = math.nan

    def set_of(self, name: str) -> str:
        """``"fit"`` or ``"held-out"``: where log ``name`` belongs."""
        return "fit" if name in self.fit_logs else "held-out"


def log_arrays(log, theta=None) -> dict:
    """A :class:`~mckibben.analysis.calibration.CalibrationLog` of the joint as
    :func:`~mckibben.experiments.joint_data.read_log`'s dict (``t_s`` s, ``p1_bar``, ``p2_bar`` bar,
    ``theta_rad`` rad), with ``theta`` (rad, a simulated angle at the log's samples) in place of the measured
    angle where given."""
    p1, p2 = np.asarray(log.commands, dtype=float).T / BAR
    th = log.output if theta is None else np.asarray(theta, dtype=float)
    return {"t_s": log.t, "p1_bar": p1, "p2_bar": p2, "theta_rad": th}


def _traces(validations) -> dict:
    return {name: tr for v in validations for name, tr in v.traces.items()}


def plateau_table(logs, traces: dict, sets: dict) -> dict:
    """The settled angle at the end of every pressure plateau of ``logs``, measured and simulated.

    ``traces``: per log name, ``measured``, ``model`` and ``baseline`` angles (rad, a Validation's traces);
    ``sets``: per log name, its set. The plateaus are cut on the recorded pressures
    (:func:`~mckibben.experiments.joint_data.settled_points_of`), the same for every series. Columns:
    ``settled_points_of``'s (``theta_rad`` the measured angle) plus ``set`` and ``<series>_rad`` per
    :data:`SERIES`.
    """
    parts = []
    for lg in logs:
        tr = traces[lg.name]
        base = jd.settled_points_of(log_arrays(lg), name=lg.name)
        cols = {f"{s}_rad": jd.settled_points_of(log_arrays(lg, tr[s]), name=lg.name)["theta_rad"]
                for s in SERIES}
        parts.append(dict(base, set=np.full(base["file"].size, sets[lg.name]), **cols))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def pair_table(plateaus: dict, tol_bar: float = PAIR_TOL_BAR) -> dict:
    """The up/down pairs of :func:`plateau_table` (the same pressures of one log reached from below and from
    above, within ``tol_bar``, bar): ``file``, ``set``, ``p1_bar``, ``p2_bar`` and ``<series>_gap_rad``, the
    settled angle on the way down minus on the way up, rad, per :data:`SERIES` (a linear model's is its
    unsettled remainder only)."""
    out = {}
    for s in SERIES:
        h = jd._hysteresis(dict(plateaus, theta_rad=plateaus[f"{s}_rad"]), tol_bar)
        if not out:
            sets = dict(zip(plateaus["file"], plateaus["set"]))
            out = {"file": h["file"], "set": np.array([sets[f] for f in h["file"]], dtype=str),
                   "p1_bar": h["p1_bar"], "p2_bar": h["p2_bar"]}
        out[f"{s}_gap_rad"] = -h["up_minus_down_rad"]
    return out


def ringing_table(logs, traces: dict, sets: dict) -> dict:
    """Each step between pressurised plateaus (:func:`~mckibben.experiments.joint_data.pressure_steps` of the
    measured log): ``file``, ``set``, ``t_step_s`` (s), ``direction`` and, per :data:`SERIES`,
    ``<series>_frequency_hz`` (Hz), ``<series>_overshoot_rad`` (rad) and ``<series>_peak_s`` (s) of its first
    overshoot (:func:`~mckibben.experiments.joint_data.step_ringing`)."""
    keys = ("frequency_hz", "overshoot_rad", "peak_s")
    rows = []
    for lg in logs:
        tr = traces[lg.name]
        for k, d in jd.pressure_steps(log_arrays(lg)):
            row = {"file": lg.name, "set": sets[lg.name], "t_step_s": float(lg.t[k]), "direction": d}
            for s in SERIES:
                ring = jd.step_ringing(lg.t, tr[s], k, d)
                row.update({f"{s}_{a}": ring[a] for a in keys})
            rows.append(row)
    names = ("file", "set", "t_step_s", "direction", *(f"{s}_{a}" for s in SERIES for a in keys))
    return {n: np.array([r[n] for r in rows], dtype=str if n in ("file", "set") else float) for n in names}


def _read_logs(path, files) -> list:
    from ..analysis.calibration import read_csv_log

    folder = jd.data_dir(path)
    missing = [f for f in files if not (folder / f).is_file()]
    if missing:
        raise DataError(f"the LAAS elbow logs {', '.join(missing)} are not in {folder}")
    return [read_csv_log(folder / f) for f in files]


def calibrate_laas(path=None, *, quick: bool = False, fit_logs=jd.FIT_LOGS,
                   validation_logs=jd.VALIDATION_LOGS, progress=None) -> LaasCalibration:
    """Calibrate the laas-elbow preset on the fit logs; judge it, its linear baseline and the uncalibrated
    preset on the held-out logs and on the fit logs.

    Parameters
    ----------
    path : path-like, optional
        The logs' folder (:func:`~mckibben.experiments.joint_data.data_dir`). Not found, or missing one of
        the logs named: a result with ``found=False`` and the reason in ``message``.
    quick : bool
        The quick search (:data:`QUICK`: one start, few evaluations) instead of :data:`FULL`.
    fit_logs, validation_logs : sequence of str
        The split (file names in the folder).
    progress : callable, optional
        ``progress(simulations, cost)`` after each residual evaluation of the search.

    Returns
    -------
    LaasCalibration

    References
    ----------
    Tondu 2014, Section 4 and Eq. (1)-(6).
    """
    from ..analysis import calibration as cal

    t0 = time.perf_counter()
    fit_logs, validation_logs = tuple(fit_logs), tuple(validation_logs)
    try:
        logs = _read_logs(path, fit_logs + validation_logs)
    except DataError as exc:
        return LaasCalibration(found=False, message=str(exc), quick=quick, fit_logs=fit_logs,
                               validation_logs=validation_logs)
    fit, held = logs[:len(fit_logs)], logs[len(fit_logs):]
    spec = cal.ModelSpec.from_preset("laas-elbow", "joint")
    search = dict(QUICK if quick else FULL)
    c = cal.calibrate(fit, spec, progress=progress, **search)
    held_v, fit_v = cal.validate(c.spec, held, baseline=c.baseline), cal.validate(c.spec, fit, baseline=c.baseline)
    sets = {lg.name: ("fit" if lg.name in fit_logs else "held-out") for lg in logs}
    traces = _traces((fit_v, held_v))
    plateaus = plateau_table(logs, traces, sets)
    return LaasCalibration(found=True, quick=quick, search=search, fit_logs=fit_logs,
                           validation_logs=validation_logs, calibration=c, held_out=held_v, fit=fit_v,
                           preset_held_out=cal.validate(spec, held, baseline=None),
                           preset_fit=cal.validate(spec, fit, baseline=None), plateaus=plateaus,
                           pairs=pair_table(plateaus), ringing=ringing_table(logs, traces, sets),
                           time_s=time.perf_counter() - t0)


def ringing_summary(ringing: dict, series: str) -> dict:
    """Of one of :data:`SERIES` over the steps of :func:`ringing_table`: ``steps``, ``ringing`` (steps whose
    first overshoot exceeds :data:`RING_MIN_RAD`), ``overshoot_rad`` (mean over every step, rad) and
    ``frequency_hz`` (mean over the ringing steps, Hz; NaN where none rings)."""
    ov = np.asarray(ringing[f"{series}_overshoot_rad"], dtype=float)
    f = np.asarray(ringing[f"{series}_frequency_hz"], dtype=float)
    rings = np.isfinite(ov) & (ov > RING_MIN_RAD) & np.isfinite(f)
    return {"steps": int(ov.size), "ringing": int(np.count_nonzero(rings)),
            "overshoot_rad": float(np.nanmean(ov)) if np.any(np.isfinite(ov)) else float("nan"),
            "frequency_hz": float(np.mean(f[rings])) if np.any(rings) else float("nan")}
