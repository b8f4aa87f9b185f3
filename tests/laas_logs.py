"""Short synthetic LAAS-elbow logs from a known twin, in the logs' CSV layout and file names, and the quick
calibration on them (computed once per test session: the experiment's and the report's tests share it).

Each log: vented, plateau A, plateau B, back to A (an up/down pair at A), vented; the angle is the laas-elbow
joint with perturbed friction and inertia driven by those pressures, plus 1e-3 rad of seeded noise.
"""

from __future__ import annotations

import atexit
import csv
import functools
import shutil
import tempfile
from pathlib import Path

import numpy as np

from mckibben.experiments import joint_data as jd

DT = 0.01
VENTED_S, PLATEAU_S = 2.5, 3.0
TRUTH = {"friction_fs": 40.0, "inertia": 0.1}
NOISE_RAD = 1e-3
QUICK = {"starts": 1, "max_evaluations": 2}
"""The search the tests run (the module's QUICK costs seconds on these logs)."""


def plan(k: int) -> list[tuple[float, float, float]]:
    """``(seconds, p1_bar, p2_bar)`` of log number ``k``'s segments."""
    if k >= 5:  # the compliance tests: P1 - P2 = -1 bar, P0 stepped
        a, b = (1.0 + 0.2 * k, 2.0 + 0.2 * k), (2.5 + 0.2 * k, 3.5 + 0.2 * k)
    else:  # the pressure steps: P1 + P2 = 4.2 bar, P1 - P2 stepped
        a, b = (0.8 + 0.2 * k, 3.4 - 0.2 * k), (2.4 + 0.1 * k, 1.8 - 0.1 * k)
    return [(VENTED_S, 0.0, 0.0), (PLATEAU_S, *a), (PLATEAU_S, *b), (PLATEAU_S, *a), (VENTED_S, 0.0, 0.0)]


def plateau_rows(k: int) -> list[tuple[int, int]]:
    """``(start, stop)`` sample ranges of log ``k``'s segments."""
    n = [int(round(s / DT)) for s, _, _ in plan(k)]
    ends = np.cumsum(n)
    return [(int(e - m), int(e)) for e, m in zip(ends, n)]


def _pressures(k: int) -> np.ndarray:
    return np.vstack([np.tile((p1, p2), (int(round(s / DT)), 1)) for s, p1, p2 in plan(k)])


def write_logs(folder: Path) -> Path:
    """Every file of ``jd.LOG_FILES`` in ``folder`` (columns ``t_s, p1_bar, p2_bar, theta_rad``)."""
    from mckibben.analysis import calibration as cal
    from mckibben.models.mckibben import BAR

    truth = cal.ModelSpec.from_preset("laas-elbow", "joint").with_values(TRUTH)
    rest = truth.preset().joint.theta_range[0]
    logs = []
    for k, name in enumerate(jd.LOG_FILES):
        p = _pressures(k)
        t = np.arange(p.shape[0]) * DT
        logs.append(cal.CalibrationLog(name, "joint", t, p * BAR, np.full(t.size, rest), None, "joint-csv"))
    rng = np.random.default_rng(7)
    for lg, sim in zip(logs, cal.simulate_logs(truth, logs, pressures=False)[0]):
        theta = sim["output"] + NOISE_RAD * rng.standard_normal(lg.t.size)
        with open(folder / lg.name, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(jd.COLUMNS)
            for row in zip(lg.t, *(lg.commands / BAR).T, theta):
                w.writerow([f"{row[0]:.2f}", f"{row[1]:.3f}", f"{row[2]:.3f}", f"{row[3]:.6f}"])
    return folder


@functools.lru_cache(maxsize=1)
def logs_folder() -> Path:
    """A temporary folder of the synthetic logs (removed at exit)."""
    folder = Path(tempfile.mkdtemp(prefix="mck-laas-logs-"))
    atexit.register(shutil.rmtree, folder, True)
    return write_logs(folder)


@functools.lru_cache(maxsize=1)
def quick_result():
    """``calibrate_laas(logs_folder(), quick=True)`` with the tests' short search (:data:`QUICK`)."""
    import pytest

    from mckibben.experiments import calibration_data as ecd

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ecd, "QUICK", QUICK)
        return ecd.calibrate_laas(logs_folder(), quick=True)
