"""The real LAAS-CNRS elbow against the joint's static model: settled angles of the open-loop logs.

The logs (``t_s, p1_bar, p2_bar, theta_rad`` at 100 Hz; see the data folder's
README) hold pressure plateaus: steps of ``P1 - P2`` at constant ``P1 + P2``
(``simwithinitpres*``) and steps of ``P0`` at constant ``P1 - P2``
(``compliancetest*``). :func:`settled_points` cuts a log at its pressure
changes and keeps the settled angle at the end of each plateau, tagged by the
branch it lies on; :func:`compare_static` sets the model's
``joint.equilibrium(p1, p2)`` beside them.

One frame: the model's angles are the logs' own (the joint's
``symmetric_angle`` places the muscles' symmetric point in the encoder's
frame) and its pressures are the recorded ones (its ``pressure_threshold``
is the pressure a muscle needs before it pulls), so the logs are compared
with the model as they are, without an offset or a pressure correction.
:func:`fit_static` fits those parameters of the joint itself.

References
----------
Tondu 2014, Section 4; data: gkharish/pneumaticarm_dentification (``ident_data/``), converted to CSV.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validate import validate_nonnegative, validate_positive
from ..errors import DataError
from ..models.joint_plant import JOINT_PARAMS, JOINT_STATE
from ..models.mckibben import BAR

__all__ = ["LOG_FILES", "DATA_ENV", "data_dir", "read_log", "settled_points", "settled_points_of",
           "all_settled_points",
           "StaticComparison", "compare_static", "model_paths", "FIT_LOGS", "VALIDATION_LOGS", "FIT_PARAMETERS",
           "friction_cap", "quasi_static_path", "fitted_joint", "predict_points", "StaticFit",
           "fit_static", "model_branches", "replay_plant", "replay_log", "pressure_steps", "step_ringing",
           "DynamicsComparison", "compare_dynamics"]

LOG_FILES = (
    "simwithinitpres2step.csv", "simwithinitpres4step1.csv", "simwithinitpres6step1.csv",
    "simwithinitpres8step1.csv", "simwithinitpres10step1.csv",
    "compliancetestinitpres2step15.csv", "compliancetestinitpres3step15.csv",
)
"""The seven logs of the LAAS elbow."""
DATA_ENV = "MCKIBBEN_LAAS_ELBOW_DATA"
"""Environment variable naming the logs' folder (else ``shared/data/laas-elbow`` in the project or a folder above)."""
COLUMNS = ("t_s", "p1_bar", "p2_bar", "theta_rad")
VENTED_BAR = 0.05
"""Both pressures below this (bar): the muscles are vented, the arm rests on its stop."""


def data_dir(path=None) -> Path:
    """The folder of the logs: ``path``, else ``$MCKIBBEN_LAAS_ELBOW_DATA``, else ``shared/data/laas-elbow`` in
    the project's folder or the nearest folder above it that has one.

    Raises
    ------
    DataError
        If the folder does not exist.
    """
    if path is None and os.environ.get(DATA_ENV):
        path = os.environ[DATA_ENV]
    if path is not None:
        p = Path(path)
        if not p.is_dir():
            raise DataError(f"`path` of the LAAS elbow logs must be a folder; got {str(p)!r}")
        return p
    root = Path(__file__).resolve().parents[3]
    for folder in (root, *root.parents):
        cand = folder / "shared" / "data" / "laas-elbow"
        if cand.is_dir():
            return cand
    raise DataError(f"the LAAS elbow logs were not found: pass `path` or set ${DATA_ENV}")


def read_log(csv) -> dict:
    """The columns of one log (``t_s`` s, ``p1_bar``, ``p2_bar`` bar gauge, ``theta_rad`` rad) as arrays.

    Lines starting with ``#`` are comments. Raises :class:`DataError` for a
    missing file, other columns, non-finite values or fewer than 2 rows.
    """
    p = Path(csv)
    try:
        with p.open(encoding="utf-8") as fh:
            lines = [ln for ln in fh if ln.strip() and not ln.startswith("#")]
    except OSError as exc:
        raise DataError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    header = tuple(h.strip() for h in lines[0].split(",")) if lines else ()
    if header != COLUMNS:
        raise DataError(f"{p}: columns must be {', '.join(COLUMNS)}; got {', '.join(header) or 'none'}")
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as exc:
        raise DataError(f"{p}: not a table of numbers ({exc})") from None
    if data.shape[0] < 2 or data.shape[1] != len(COLUMNS) or not np.all(np.isfinite(data)):
        raise DataError(f"{p}: needs at least 2 rows of {len(COLUMNS)} finite numbers; got shape {data.shape}")
    return {name: data[:, i] for i, name in enumerate(COLUMNS)}


def _plateaus(log: dict, tol_bar: float, min_s: float) -> list[tuple[int, int]]:
    """``(start, stop)`` row ranges where both pressures stay within ``tol_bar`` of the plateau's start."""
    p1, p2, t = log["p1_bar"], log["p2_bar"], log["t_s"]
    edges = np.flatnonzero((np.abs(np.diff(p1)) > tol_bar) | (np.abs(np.diff(p2)) > tol_bar)) + 1
    bounds = zip(np.r_[0, edges], np.r_[edges, t.size])
    return [(int(a), int(b)) for a, b in bounds if t[b - 1] - t[a] >= min_s]


def _driver(p1: np.ndarray, p2: np.ndarray) -> tuple[str, np.ndarray]:
    """What the log steps: ``P0 = (P1 + P2) / 2`` where ``P1 - P2`` stays put over the pressurised plateaus,
    else ``P1 - P2`` (bar)."""
    on = (p1 > VENTED_BAR) | (p2 > VENTED_BAR)
    diff = p1 - p2
    if on.sum() >= 2 and np.ptp(diff[on]) < 0.2:
        return "p0", 0.5 * (p1 + p2)
    return "difference", diff


def settled_points(csv, *, settle_s: float = 1.0, tol_bar: float = 0.05, min_plateau_s: float = 2.0) -> dict:
    """The settled angle at the end of each pressure plateau of one log, tagged by branch.

    Parameters
    ----------
    csv : path-like
        A log (:func:`read_log`).
    settle_s : float
        The plateau's last seconds averaged for its settled angle, s.
    tol_bar : float
        A pressure change between samples larger than this (bar) starts a new plateau.
    min_plateau_s : float
        Shorter plateaus (transitions) are dropped, s.

    Returns
    -------
    dict of arrays
        ``file``, ``plateau`` (order), ``t_start_s``, ``t_end_s``, ``p1_bar``, ``p2_bar`` (plateau medians),
        ``driver`` (``"difference"``: the log steps ``P1 - P2``; ``"p0"``: it steps ``P0``), ``x_bar`` (the
        driver's value, bar), ``theta_rad`` (mean over the last ``settle_s``), ``theta_sd_rad`` and
        ``branch``: ``"up"`` when the plateau was reached by raising the driver or by pressurising
        from rest, ``"down"`` by lowering it, ``"vented"`` for both pressures under 0.05 bar.
    """
    return settled_points_of(read_log(csv), name=Path(csv).name, settle_s=settle_s, tol_bar=tol_bar,
                             min_plateau_s=min_plateau_s)


def settled_points_of(log: dict, *, name: str = "<log>", settle_s: float = 1.0, tol_bar: float = 0.05,
                      min_plateau_s: float = 2.0) -> dict:
    """:func:`settled_points` of a log given as arrays: ``t_s`` (s), ``p1_bar``, ``p2_bar`` (bar), ``theta_rad``
    (rad), e.g. :func:`read_log`'s dict, or the same pressures with a simulated angle in ``theta_rad`` (the
    plateaus are cut on the pressures alone, so a model's trace gets the measured log's plateaus).

    ``name`` fills the ``file`` column; the other arguments and the columns returned are
    :func:`settled_points`'s.
    """
    settle_s = validate_positive("settle_s", settle_s, "s")
    tol_bar = validate_positive("tol_bar", tol_bar, "bar")
    min_plateau_s = validate_nonnegative("min_plateau_s", min_plateau_s, "s")
    missing = [c for c in COLUMNS if c not in log]
    if missing:
        raise DataError(f"`log` {name!r} must have the columns {', '.join(COLUMNS)}; missing {', '.join(missing)}")
    t, th = np.asarray(log["t_s"], float), np.asarray(log["theta_rad"], float)
    spans = _plateaus(log, tol_bar, max(min_plateau_s, settle_s))
    if not spans:
        raise DataError(f"{name}: no pressure plateau of at least {max(min_plateau_s, settle_s):g} s")
    p1 = np.array([np.median(log["p1_bar"][a:b]) for a, b in spans])
    p2 = np.array([np.median(log["p2_bar"][a:b]) for a, b in spans])
    driver, x = _driver(p1, p2)
    vented = (p1 < VENTED_BAR) & (p2 < VENTED_BAR)
    branch = []
    for i in range(len(spans)):
        rising = i == 0 or vented[i - 1] or x[i] >= x[i - 1]
        branch.append("vented" if vented[i] else ("up" if rising else "down"))
    tails = [(th[a:b][t[a:b] >= t[b - 1] - settle_s]) for a, b in spans]
    return {
        "file": np.array([name] * len(spans)), "plateau": np.arange(len(spans)),
        "t_start_s": t[[a for a, _ in spans]], "t_end_s": t[[b - 1 for _, b in spans]],
        "p1_bar": p1, "p2_bar": p2, "driver": np.array([driver] * len(spans)), "x_bar": x,
        "theta_rad": np.array([np.mean(s) for s in tails]), "theta_sd_rad": np.array([np.std(s) for s in tails]),
        "branch": np.array(branch),
    }


def all_settled_points(path=None, files=LOG_FILES, **kw) -> dict:
    """:func:`settled_points` of every log in the folder :func:`data_dir` finds, stacked."""
    folder = data_dir(path)
    tables = [settled_points(folder / f, **kw) for f in files]
    return {k: np.concatenate([tb[k] for tb in tables]) for k in tables[0]}


@dataclass(frozen=True)
class StaticComparison:
    """The model's static equilibria beside the logs' settled angles.

    Attributes
    ----------
    points : dict of arrays
        The measured plateaus (:func:`settled_points`) with ``model_theta_rad`` (the model's
        ``equilibrium(p1, p2)``, rad) and ``error_rad`` (measured - model, rad).
    rms_rad : dict
        Model rms error per branch (``"up"``, ``"down"``) and per log kind (``"difference"``, ``"p0"``), rad,
        over the pressurised plateaus.
    hysteresis : dict of arrays
        Per pressure pair visited on both branches of a log: ``file``, ``p1_bar``, ``p2_bar``,
        ``up_rad``, ``down_rad``, ``up_minus_down_rad`` (negative: friction stops the way up short).
    """

    points: dict
    rms_rad: dict
    hysteresis: dict

    @property
    def mean_abs_hysteresis_rad(self) -> float:
        """Mean ``|up - down|`` over the pairs, rad."""
        h = self.hysteresis["up_minus_down_rad"]
        return float(np.mean(np.abs(h))) if h.size else float("nan")


def _hysteresis(points: dict, tol_bar: float) -> dict:
    """Pairs of an up and a down plateau of one log at the same pressures (within ``tol_bar``)."""
    rows = []
    n = points["theta_rad"].size
    for i in range(n):
        if points["branch"][i] != "up":
            continue
        for k in range(n):
            same = points["file"][k] == points["file"][i] and points["branch"][k] == "down"
            if same and abs(points["p1_bar"][k] - points["p1_bar"][i]) <= tol_bar \
                    and abs(points["p2_bar"][k] - points["p2_bar"][i]) <= tol_bar:
                rows.append((points["file"][i], points["p1_bar"][i], points["p2_bar"][i],
                             points["theta_rad"][i], points["theta_rad"][k]))
    cols = list(zip(*rows)) if rows else [[]] * 5
    out = {"file": np.array(cols[0], dtype=str)}
    for name, col in zip(("p1_bar", "p2_bar", "up_rad", "down_rad"), cols[1:]):
        out[name] = np.array(col, dtype=float)
    out["up_minus_down_rad"] = out["up_rad"] - out["down_rad"]
    return out


def compare_static(points: dict, joint, *, tol_bar: float = 0.1) -> StaticComparison:
    """The model's ``joint.equilibrium(p1, p2)`` at the logs' recorded plateau pressures, its error and the
    hysteresis, in the logs' own frame (the joint's ``symmetric_angle`` and ``pressure_threshold`` carry it).

    Parameters
    ----------
    points : dict of arrays
        From :func:`settled_points` or :func:`all_settled_points`.
    joint : AntagonisticJoint
        The model in the logs' frame (e.g. ``load_joint_preset("laas-elbow").joint``).
    tol_bar : float
        Pressures equal within this (bar) pair an up and a down plateau.

    References
    ----------
    Tondu 2014, Section 4 (the static equilibrium of the antagonistic joint).
    """
    on = points["branch"] != "vented"
    if not np.any(on):
        raise DataError("`points` has no pressurised plateau to compare")
    model = joint.static_map(points["p1_bar"] * BAR, points["p2_bar"] * BAR)
    table = dict(points, model_theta_rad=model, error_rad=points["theta_rad"] - model)
    rms = {}
    for key, sel in (("up", points["branch"] == "up"), ("down", points["branch"] == "down"),
                     ("difference", on & (points["driver"] == "difference")), ("p0", on & (points["driver"] == "p0"))):
        rms[key] = float(np.sqrt(np.mean(table["error_rad"][sel] ** 2))) if np.any(sel) else float("nan")
    return StaticComparison(points=table, rms_rad=rms,
                            hysteresis=_hysteresis(points, validate_positive("tol_bar", tol_bar, "bar")))


def model_paths(points: dict, joint, n: int = 30) -> dict:
    """The model's equilibrium along each log's pressure path (straight lines between its plateaus, ``n``
    points a leg): ``file``, ``driver``, ``x_bar``, ``p1_bar``, ``p2_bar`` (bar), ``theta_rad`` (rad)."""
    parts = []
    for name in dict.fromkeys(points["file"]):
        sel = (points["file"] == name) & (points["branch"] != "vented")
        p1, p2 = points["p1_bar"][sel], points["p2_bar"][sel]
        if p1.size < 2:
            continue
        w = np.linspace(0.0, 1.0, n)
        q1 = np.concatenate([a + w * (b - a) for a, b in zip(p1[:-1], p1[1:])])
        q2 = np.concatenate([a + w * (b - a) for a, b in zip(p2[:-1], p2[1:])])
        driver = points["driver"][sel][0]
        x = 0.5 * (q1 + q2) if driver == "p0" else q1 - q2
        parts.append({"file": np.full(q1.size, name), "driver": np.full(q1.size, driver), "x_bar": x,
                      "p1_bar": q1, "p2_bar": q2,
                      "theta_rad": joint.static_map(q1 * BAR, q2 * BAR)})
    if not parts:
        raise DataError("`points` has no log with two pressurised plateaus")
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# -- the static refit: the joint's symmetric angle, gravity, threshold and sleeve friction ----------------------

FIT_LOGS = ("simwithinitpres2step.csv", "simwithinitpres6step1.csv", "simwithinitpres10step1.csv",
            "compliancetestinitpres2step15.csv")
"""The logs the static parameters are fitted on: three pressure-step logs spread over ``P1 - P2`` and one
compliance test (the only kind of log that moves ``P0``, so it must be in both sets)."""
VALIDATION_LOGS = tuple(f for f in LOG_FILES if f not in FIT_LOGS)
"""The logs kept out of the fit: the model is judged on them."""
FIT_PARAMETERS = ("symmetric_angle_rad", "gravity_zero_rad", "gravity_torque_Nm", "pressure_threshold_bar",
                  "sleeve_friction_N")
"""What :func:`fit_static` fits (its ``x`` in this order), each a parameter of the joint file: ``theta_s``,
where both muscles are at ``eps0`` (rad, the logs' frame); ``theta_g``, where the link hangs straight down
(rad); ``G = m g l_c`` (N m, set as ``link_mass`` at ``link_com``); ``P_th``, the pressure a muscle needs
before it pulls (bar; Tondu-Lopez has none); the sleeve friction ``F_s`` per muscle at full-scale pressure
(N, Eq. (6) scaled by ``u = max(P - P_th, 0) / (P_max - P_th)`` as the joint's kernel scales it)."""
_BOUNDS = ((0.0, -1.5, 0.0, 0.0, 0.0), (3.0, 1.5, 30.0, 1.5, 200.0))
_GRID = 801


def _crossing(grid: np.ndarray, f: np.ndarray, theta: float, up: bool, end: float) -> float:
    """The first zero of ``f`` (piecewise linear on ``grid``) beyond ``theta`` in the direction ``up``; else ``end``."""
    if up:
        idx = np.flatnonzero((f[1:] <= 0.0) & (grid[1:] > theta))
        if not idx.size:
            return end
        a, k = idx[0], idx[0] + 1
    else:
        idx = np.flatnonzero((f[:-1] >= 0.0) & (grid[:-1] < theta))
        if not idx.size:
            return end
        a, k = idx[-1] + 1, idx[-1]
    fa, fk = f[a], f[k]
    return float(grid[k] if fa == fk else grid[a] + (grid[k] - grid[a]) * fa / (fa - fk))


def friction_cap(joint, p1, p2, sleeve_friction: float):
    """The sleeves' largest static torque ``R F_s (u1 + u2)``, N m, ``u = max(P - P_th, 0) / (P_max - P_th)``
    (pressures Pa, ``F_s`` N at ``P_max``).

    The activation that scales the friction in the joint's kernel (``sim._joint``): the braid is pressed by
    what the bladder does not spend on opening itself, so a fitted ``F_s`` is the preset's.

    References
    ----------
    Tondu 2014, Eq. (6) (the stiction force scaled by the activation ``u``), one per muscle.
    """
    th = joint.pressure_threshold
    p = np.maximum(np.asarray(p1, float) - th, 0.0) + np.maximum(np.asarray(p2, float) - th, 0.0)
    return joint.pulley_radius * sleeve_friction * p / (joint.p_max - th)


def quasi_static_path(joint, p1, p2, sleeve_friction: float, start: float | None = None) -> np.ndarray:
    """The settled angles (rad) of a sequence of pressure plateaus under sleeve stiction.

    From ``start`` (rad; None: the lower end of :attr:`theta_range`, the stop) each plateau's pressures
    ``p1``, ``p2`` (Pa) move the link only if the static torque ``tau`` (N m) exceeds the stiction cap
    :func:`friction_cap`; it then stops where ``tau = +cap`` going up, ``tau = -cap`` going down (or on a stop).
    With ``sleeve_friction = 0`` this is the equilibrium nearest the previous angle in the pushed direction.

    References
    ----------
    Tondu 2014, Eq. (6) and Section 4.
    """
    lo, hi = joint.theta_range
    grid = np.linspace(lo, hi, _GRID)
    theta = lo if start is None else float(np.clip(start, lo, hi))
    out = []
    for a, b in zip(np.atleast_1d(p1), np.atleast_1d(p2)):
        cap = float(friction_cap(joint, a, b, sleeve_friction))
        t0 = float(joint.torque(theta, a, b))
        if t0 > cap:
            theta = _crossing(grid, joint.torque(grid, a, b) - cap, theta, True, hi)
        elif t0 < -cap:
            theta = _crossing(grid, joint.torque(grid, a, b) + cap, theta, False, lo)
        out.append(theta)
    return np.array(out)


def fitted_joint(joint, x, rest_rad: float):
    """``joint`` with the fitted parameters ``x`` (:data:`FIT_PARAMETERS`: ``symmetric_angle``,
    ``gravity_zero``, ``link_mass`` giving ``G`` at its ``link_com``, no load, ``pressure_threshold``) and
    one stop, at the logs' vented rest ``rest_rad`` (rad); the upper end is the muscles' own limit."""
    import dataclasses

    theta_s, g0, g_torque, p_th = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    if joint.link_com <= 0.0:
        raise DataError(f"`joint.link_com` must be > 0 m to carry a fitted gravity torque; got {joint.link_com!r}")
    free = dataclasses.replace(joint, symmetric_angle=theta_s, gravity_zero=g0, stops=None, load_mass=0.0,
                               link_mass=g_torque / (joint.g * joint.link_com), pressure_threshold=p_th * BAR)
    return dataclasses.replace(free, stops=(rest_rad, free.theta_limits[1]))


def predict_points(points: dict, joint, x, rest_rad: float) -> np.ndarray:
    """The model's settled angle (rad) at every plateau of ``points`` (recorded pressures), log by log, each
    log starting on the stop; ``x`` as :data:`FIT_PARAMETERS`, ``joint`` the base geometry."""
    j = fitted_joint(joint, x, rest_rad)
    out = np.empty(points["theta_rad"].size)
    for name in dict.fromkeys(points["file"]):
        sel = points["file"] == name
        out[sel] = quasi_static_path(j, points["p1_bar"][sel] * BAR, points["p2_bar"][sel] * BAR, x[4])
    return out


@dataclass(frozen=True)
class StaticFit:
    """The static refit of the joint against the logs' settled angles, with its validation.

    Attributes
    ----------
    x : dict
        The fitted values by :data:`FIT_PARAMETERS` name (rad, rad, N m, bar, N).
    joint : AntagonisticJoint
        The base joint with the fitted parameters and stop (:func:`fitted_joint`), in the logs' frame.
    rest_rad : float
        The vented rest (the lower stop), rad: the mean vented angle of the fit logs.
    points : dict of arrays
        Every plateau with ``model_theta_rad`` (rad), ``error_rad`` (measured - model) and
        ``set`` (``"fit"`` or ``"validation"``).
    rms_rad : dict
        rms error, rad, keyed ``(set, what)`` with ``set`` in ``"fit"``, ``"validation"``, ``"all"`` and
        ``what`` a log's file name, ``"up"``, ``"down"`` or ``"pooled"`` (pressurised plateaus).
    hysteresis : dict of arrays
        Per up/down pair: ``file``, ``set``, ``measured_rad`` and ``model_rad`` (``down - up``, rad).
    cost : float
        Half the sum of squared residuals at the optimum, rad^2.
    """

    x: dict
    joint: object
    rest_rad: float
    points: dict
    rms_rad: dict
    hysteresis: dict
    cost: float


def _rms_table(points: dict) -> dict:
    """rms errors (rad) by set and log, branch or pooled, over the pressurised plateaus."""
    on = points["branch"] != "vented"
    err = points["error_rad"]
    rms = {}
    for s in ("fit", "validation", "all"):
        in_set = on & ((points["set"] == s) if s != "all" else True)
        keys = [(f, points["file"] == f) for f in dict.fromkeys(points["file"][in_set])]
        keys += [("up", points["branch"] == "up"), ("down", points["branch"] == "down"), ("pooled", on)]
        for what, sel in keys:
            pick = in_set & sel
            rms[(s, what)] = float(np.sqrt(np.mean(err[pick] ** 2))) if np.any(pick) else float("nan")
    return rms


def _pairs(points: dict) -> dict:
    """Up/down pairs of measured and model angles: ``down - up`` of each (rad)."""
    meas = _hysteresis(points, 0.1)
    model = _hysteresis(dict(points, theta_rad=points["model_theta_rad"]), 0.1)
    sets = {f: s for f, s in zip(points["file"], points["set"])}
    return {"file": meas["file"], "set": np.array([sets[f] for f in meas["file"]], dtype=str),
            "p1_bar": meas["p1_bar"], "p2_bar": meas["p2_bar"],
            "measured_rad": -meas["up_minus_down_rad"], "model_rad": -model["up_minus_down_rad"]}


def fit_static(points: dict, joint, *, fit_logs=FIT_LOGS, x0=(1.2, 0.0, 3.0, 0.2, 15.0)) -> StaticFit:
    """Least squares of the settled angles of the ``fit_logs`` over :data:`FIT_PARAMETERS`.

    The model of a plateau is :func:`predict_points` (the stiction quasi-static path from the stop, at the
    recorded pressures, the joint's threshold in its force); the residuals are measured - model angles (rad) of every plateau of
    the fit logs, vented ones included (they pin ``theta_g``: the vented link must rest on the stop). The
    sleeve friction is pinned by the up/down pairs (the branches' gap) since the mean level is not.

    Parameters
    ----------
    points : dict of arrays
        :func:`all_settled_points`.
    joint : AntagonisticJoint
        The base geometry (muscles, pulley, pre-contraction, ``link_com``); its symmetric angle, gravity,
        threshold and stops are refit.
    fit_logs : sequence of str
        File names fitted; every other log of ``points`` is the validation set.
    x0 : sequence of 5 floats
        The starting point, :data:`FIT_PARAMETERS` order and units.

    References
    ----------
    Tondu 2014, Section 4 and Eq. (6); scipy.optimize.least_squares (trust region reflective, bounded).
    """
    from scipy.optimize import least_squares

    in_fit = np.isin(points["file"], list(fit_logs))
    if not np.any(in_fit & (points["branch"] != "vented")):
        raise DataError(f"`fit_logs` must name logs of `points` with pressurised plateaus; got {list(fit_logs)!r}")
    vented = in_fit & (points["branch"] == "vented")
    rest = float(np.mean(points["theta_rad"][vented])) if np.any(vented) else float(np.min(points["theta_rad"]))
    sub = {k: v[in_fit] for k, v in points.items()}
    res = least_squares(lambda x: predict_points(sub, joint, x, rest) - sub["theta_rad"],
                        np.clip(np.asarray(x0, float), *_BOUNDS), bounds=_BOUNDS, x_scale="jac", diff_step=1e-4)
    model = predict_points(points, joint, res.x, rest)
    table = dict(points, model_theta_rad=model, error_rad=points["theta_rad"] - model,
                 set=np.where(in_fit, "fit", "validation"))
    return StaticFit(x=dict(zip(FIT_PARAMETERS, map(float, res.x))), joint=fitted_joint(joint, res.x, rest),
                     rest_rad=rest, points=table, rms_rad=_rms_table(table), hysteresis=_pairs(table),
                     cost=float(res.cost))


def model_branches(fit: StaticFit, n: int = 30) -> dict:
    """The fitted model's up and down branches along each log's pressure path (straight lines between its
    pressurised plateaus): ``file``, ``driver``, ``branch`` (``"up"``: the root of ``tau = +cap`` reached
    from below; ``"down"``: of ``tau = -cap`` from above), ``x_bar``, ``p1_bar``, ``p2_bar`` (recorded,
    bar), ``theta_rad`` (rad).

    References
    ----------
    Tondu 2014, Eq. (6) and Section 4.
    """
    path = model_paths(fit.points, fit.joint, n=n)
    f_s = fit.x["sleeve_friction_N"]
    q1, q2 = path["p1_bar"] * BAR, path["p2_bar"] * BAR
    lo, hi = fit.joint.theta_range
    parts = []
    for branch, start in (("up", lo), ("down", hi)):
        th = np.array([quasi_static_path(fit.joint, [a], [b], f_s, start=start)[0] for a, b in zip(q1, q2)])
        parts.append(dict(path, branch=np.full(th.size, branch), theta_rad=th))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# -- the dynamics against the logs: the preset driven open loop by the recorded pressures -------------------------

TAU_EXT = JOINT_PARAMS.index("tau_ext")
"""Index of the external torque in the joint's packed parameters (0 in a replay)."""
S_X, S_P1, S_P2, S_PC1, S_PC2 = (JOINT_STATE.index(n) for n in ("x", "p1", "p2", "pc1", "pc2"))
RING_WINDOW_S = 2.0
"""A step's first overshoot peak is looked for over this long after the step, s."""
RING_SMOOTH = 7
"""Samples of the moving average taken before the extrema are read (70 ms at 100 Hz: the 1e-3 rad noise)."""


def replay_plant(plant, lag: float = 0.0):
    """The ideal joint of ``plant`` (no pneumatic chain) whose pressures follow their commands through ``lag``
    (s; 0: the pressures are the commands), for a replay of recorded pressures."""
    import dataclasses

    return dataclasses.replace(plant, pneumatics=None, lag=validate_nonnegative("lag", lag, "s"))


def replay_log(log: dict, plant) -> np.ndarray:
    """The angle (rad) of ``plant`` driven open loop by a log's recorded pressures, at the log's samples.

    The plant's compiled kernel advances sample to sample (``advance_pressures``, through
    :func:`mckibben.sim.replay.replay_batch`), each recorded pressure pair (bar) held over its interval,
    no external torque; it starts at rest at the log's first angle (clipped to the range of motion) with
    the first recorded pressures. Use :func:`replay_plant` for pressures that are the logged ones. A
    state that turns non-finite leaves NaN from there on.

    References
    ----------
    Tondu 2014, Section 4 and Eq. (6).
    """
    from ..sim.replay import ReplayRun, replay_batch

    t, p1, p2 = log["t_s"], log["p1_bar"] * BAR, log["p2_bar"] * BAR
    if not np.all(np.diff(t) > 0.0):
        raise DataError("`log` times must increase strictly")
    run = ReplayRun(plant, t, np.column_stack((p1, p2)), float(log["theta_rad"][0]),
                    pressures0=np.array([p1[0], p2[0]]))
    return replay_batch([run], outputs=("x",)).outputs["x"][0]


def pressure_steps(log: dict, tol_bar: float = 0.05) -> list[tuple[int, float]]:
    """``(index, direction)`` of each step between two pressurised plateaus of a log (``tol_bar``: a larger
    change between samples is a step, bar); ``direction`` is +1 where the recorded angle rises across it
    (its mean over the next second against the sample before), -1 where it falls."""
    p1, p2, th, t = log["p1_bar"], log["p2_bar"], log["theta_rad"], log["t_s"]
    on = (p1 > VENTED_BAR) | (p2 > VENTED_BAR)
    idx = np.flatnonzero((np.abs(np.diff(p1)) > tol_bar) | (np.abs(np.diff(p2)) > tol_bar)) + 1
    out = []
    for k in idx:
        if on[k - 1] and on[k]:
            after = th[(t >= t[k] + 1.0) & (t <= t[k] + 2.0)]
            if after.size:
                out.append((int(k), 1.0 if np.mean(after) >= th[k - 1] else -1.0))
    return out


def step_ringing(t: np.ndarray, theta: np.ndarray, k: int, direction: float) -> dict:
    """The first overshoot of a step at sample ``k``: ``peak_s`` (s from the step to the first extremum in
    ``direction``), ``half_period_s`` (from it to the next extremum, the link's return: a trough, or where
    stiction holds it) and ``frequency_hz = 1 / (2 half_period)``; ``overshoot_rad`` (peak beyond the
    angle 2 s later). Extrema of the moving average of :data:`RING_SMOOTH` samples.

    A Coulomb friction shifts each half-swing's centre but not its duration, so the half period is the
    oscillator's own whether the link rings on or sticks at its first return.
    """
    w = RING_SMOOTH
    sm = direction * np.convolve(theta, np.ones(w) / w, mode="same")
    win = np.flatnonzero((t >= t[k]) & (t <= t[k] + RING_WINDOW_S) & np.isfinite(sm))
    if win.size < 2 * w:
        return {"peak_s": np.nan, "half_period_s": np.nan, "frequency_hz": np.nan, "overshoot_rad": np.nan}
    ip = win[np.argmax(sm[win])]
    back = np.flatnonzero((t > t[ip]) & (t <= t[ip] + 0.5 * RING_WINDOW_S) & np.isfinite(sm))
    it = back[np.argmin(sm[back])] if back.size else ip
    half = float(t[it] - t[ip])
    late = np.flatnonzero(t >= t[k] + RING_WINDOW_S)
    settled = sm[late[0]] if late.size else sm[win[-1]]
    return {"peak_s": float(t[ip] - t[k]), "half_period_s": half,
            "frequency_hz": 0.5 / half if half > 0.0 else np.nan, "overshoot_rad": float(sm[ip] - settled)}


@dataclass(frozen=True)
class DynamicsComparison:
    """The preset's joint driven open loop by the logs' recorded pressures, beside the recorded angles.

    Attributes
    ----------
    traces : dict
        Per log file: ``t_s`` (s), ``p1_bar``, ``p2_bar`` (recorded, bar), ``theta_rad`` (measured, rad),
        ``model_theta_rad`` (simulated, rad).
    sets : dict
        Per log file: ``"fit"`` or ``"validation"`` (:data:`FIT_LOGS`).
    rms_rad : dict
        rms of simulated - measured angle over each whole log, rad, keyed ``(set, file)``, and pooled over
        every sample of a set, ``(set, "pooled")`` with ``set`` in ``"fit"``, ``"validation"``, ``"all"``.
    ringing : dict of arrays
        Per step between pressurised plateaus (:func:`pressure_steps`): ``file``, ``set``, ``t_step_s``,
        ``direction``, ``settled_gap_rad`` (model - measured angle 2 to 2.5 s after the step, times
        ``direction``: positive where the model stays beyond the measured angle), and for ``measured_`` and
        ``model_``: ``peak_s``, ``half_period_s``, ``frequency_hz``, ``overshoot_rad`` (:func:`step_ringing`).
    lag_s : float
        The pressures' lag of the replay, s (0: the recorded pressures act at once).
    """

    traces: dict
    sets: dict
    rms_rad: dict
    ringing: dict
    lag_s: float

    def mean_frequency_hz(self, which: str = "measured", set_: str = "all") -> float:
        """Mean ringing frequency, Hz, of the ``"measured"`` or ``"model"`` angle over a set's steps."""
        sel = np.ones(self.ringing["file"].size, bool) if set_ == "all" else self.ringing["set"] == set_
        f = self.ringing[f"{which}_frequency_hz"][sel]
        return float(np.nanmean(f)) if np.any(np.isfinite(f)) else float("nan")


def _ringing_table(traces: dict, sets: dict) -> dict:
    rows = []
    for name, tr in traces.items():
        for k, d in pressure_steps({"t_s": tr["t_s"], "p1_bar": tr["p1_bar"], "p2_bar": tr["p2_bar"],
                                    "theta_rad": tr["theta_rad"]}):
            meas = step_ringing(tr["t_s"], tr["theta_rad"], k, d)
            model = step_ringing(tr["t_s"], tr["model_theta_rad"], k, d)
            late = (tr["t_s"] >= tr["t_s"][k] + RING_WINDOW_S) & (tr["t_s"] <= tr["t_s"][k] + RING_WINDOW_S + 0.5)
            gap = d * float(np.mean(tr["model_theta_rad"][late] - tr["theta_rad"][late])) if np.any(late) else np.nan
            rows.append({"file": name, "set": sets[name], "t_step_s": tr["t_s"][k], "direction": d,
                         "settled_gap_rad": gap,
                         **{f"measured_{a}": b for a, b in meas.items()}, **{f"model_{a}": b for a, b in model.items()}})
    keys = ("file", "set", "t_step_s", "direction", "settled_gap_rad", *(f"{w}_{a}" for w in ("measured", "model")
                                                      for a in ("peak_s", "half_period_s", "frequency_hz", "overshoot_rad")))
    return {k: np.array([r[k] for r in rows], dtype=str if k in ("file", "set") else float) for k in keys}


def compare_dynamics(plant, path=None, *, files=LOG_FILES, fit_logs=FIT_LOGS, lag: float = 0.0
                     ) -> DynamicsComparison:
    """Drive ``plant`` (e.g. ``load_joint_preset("laas-elbow").plant()``) open loop by each log's recorded
    pressures over the whole log (:func:`replay_log` on :func:`replay_plant` with ``lag``, s) and compare its
    angle with the measured one: rms per log and set, and each step's first overshoot (:func:`step_ringing`).

    ``path``: the logs' folder (:func:`data_dir`); ``files``: the logs replayed; ``fit_logs``: those of the
    static fit (the others are the validation set).

    References
    ----------
    Tondu 2014, Section 4 and Eq. (6).
    """
    folder = data_dir(path)
    ideal = replay_plant(plant, lag)
    traces, sets = {}, {}
    for name in files:
        log = read_log(folder / name)
        traces[name] = dict(log, model_theta_rad=replay_log(log, ideal))
        sets[name] = "fit" if name in fit_logs else "validation"
    rms = {}
    for s in ("fit", "validation", "all"):
        err = [traces[f]["model_theta_rad"] - traces[f]["theta_rad"] for f in files if s in ("all", sets[f])]
        for f, e in zip([f for f in files if s in ("all", sets[f])], err):
            if s != "all":
                rms[(s, f)] = float(np.sqrt(np.mean(e ** 2)))
        if err:
            rms[(s, "pooled")] = float(np.sqrt(np.mean(np.concatenate(err) ** 2)))
    return DynamicsComparison(traces=traces, sets=sets, rms_rad=rms, ringing=_ringing_table(traces, sets),
                              lag_s=ideal.lag)
