"""How well a calibrated model predicts logs: rms and largest error, against the linear baseline.

References
----------
Tondu 2014, Eq. (1)-(6); Ljung, System Identification (1999), Section 16 (model validation on fresh data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from .fit import initial_output_of, simulate_logs
from .logs import CalibrationLog
from .parameters import ModelSpec

__all__ = ["Validation", "validate", "baseline_of", "errors_of"]


def baseline_of(spec: ModelSpec):
    """The linear baseline stored in a calibrated file's ``[baseline]`` table, or None.

    Raises
    ------
    ParameterError
        The table does not hold a valid baseline (the message names the file and the table).
    """
    table = spec.table("baseline")
    if not table:
        return None
    from ..baseline import LinearBaseline

    try:
        return LinearBaseline.from_dict(table)
    except ParameterError as exc:
        raise ParameterError(f"{spec.source}: `[baseline]`: {exc}") from None


def _fitted_on(spec: ModelSpec, logs) -> list[str]:
    """Notes naming each log whose name is one the file records as fitted on (``[calibration] logs``)."""
    fitted = spec.table().get("logs", [])
    fitted = {str(n) for n in fitted} if isinstance(fitted, list) else set()
    return [f"{lg.name} has the name of a log {spec.source} was fitted on ([calibration] logs): it is not held "
            "out, so its errors do not measure prediction" for lg in logs if lg.name in fitted]


def _check_delay(bl, logs, spec: ModelSpec) -> None:
    """Refuse a baseline whose dead time is not shorter than a log (it would see none of its inputs)."""
    for lg in logs:
        if bl.delay_s >= lg.t[-1]:
            raise ParameterError(f"{spec.source}: `[baseline] delay_s` must be shorter than each log; got "
                                 f"{bl.delay_s:g} s against {lg.name}'s {lg.t[-1]:g} s")


def errors_of(err: np.ndarray, unit: str) -> dict:
    """``{"rms_<unit>": ..., "max_abs": ...}`` of an error array (NaN where a replay diverged)."""
    e = np.asarray(err, dtype=float)
    if not np.all(np.isfinite(e)):
        return {f"rms_{unit}": float("inf"), "max_abs": float("inf")}
    return {f"rms_{unit}": float(np.sqrt(np.mean(e ** 2))), "max_abs": float(np.max(np.abs(e)))}


@dataclass(frozen=True)
class Validation:
    """Per-log and pooled errors of a model (and of its baseline) on logs.

    Attributes
    ----------
    unit : str
        ``"rad"`` or ``"m"``.
    logs : list of dict
        Per log: ``log`` (name), ``samples``, ``rms_<unit>``, ``max_abs`` and, where a baseline is known,
        ``baseline`` (the same two).
    pooled : dict
        The same over every sample of every log.
    traces : dict
        Per log name: ``t_s``, ``measured``, ``model`` and, with a baseline, ``baseline`` (arrays).
    notes : tuple of str
        What the numbers do not say by themselves (a log the file was fitted on).
    """

    unit: str
    logs: list
    pooled: dict
    traces: dict
    notes: tuple = ()

    def to_dict(self) -> dict:
        """JSON-ready: ``unit``, ``logs``, ``pooled`` and ``notes``."""
        return {"unit": self.unit, "logs": self.logs, "pooled": self.pooled, "notes": list(self.notes)}


def validate(spec: ModelSpec, logs, *, baseline="stored") -> Validation:
    """Simulate each log from its commands on ``spec`` and measure the output's error.

    Parameters
    ----------
    spec : ModelSpec
        A model file (calibrated or not).
    logs : sequence of CalibrationLog
        Held-out logs, of the model's kind.
    baseline : "stored", LinearBaseline or None
        The linear baseline to compare with: the one the file stores (``[baseline]``), one given, or none.

    References
    ----------
    Tondu 2014, Eq. (1)-(6).
    """
    from ..baseline import LinearBaseline
    from .fit import _check_logs, check_spec

    logs = _check_logs(logs, check_spec(spec).kind)
    if isinstance(baseline, str) and baseline == "stored":
        bl = baseline_of(spec)
    elif baseline is None or isinstance(baseline, LinearBaseline):
        bl = baseline
    else:
        raise ParameterError(f"`baseline` must be 'stored', a LinearBaseline or None; got {baseline!r:.60}")
    if bl is not None:
        _check_delay(bl, logs, spec)
    unit = "rad" if spec.kind == "joint" else "m"
    sims = simulate_logs(spec, logs, pressures=False)[0]
    rows, traces, e_all, b_all = [], {}, [], []
    for lg, sim in zip(logs, sims):
        err = sim["output"] - lg.output
        row = {"log": lg.name, "samples": int(lg.t.size), **errors_of(err, unit)}
        traces[lg.name] = {"t_s": lg.t, "measured": lg.output, "model": sim["output"]}
        e_all.append(err)
        if bl is not None:
            yb = bl.simulate(lg.t, lg.commands, y0=initial_output_of(lg))  # the model's start too
            row["baseline"] = errors_of(yb - lg.output, unit)
            traces[lg.name]["baseline"] = yb
            b_all.append(yb - lg.output)
        rows.append(row)
    pooled = errors_of(np.concatenate(e_all), unit)
    pooled["samples"] = int(sum(lg.t.size for lg in logs))
    if bl is not None:
        pooled["baseline"] = errors_of(np.concatenate(b_all), unit)
    return Validation(unit=unit, logs=rows, pooled=pooled, traces=traces, notes=tuple(_fitted_on(spec, logs)))
