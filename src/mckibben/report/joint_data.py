"""The real-data figure of the antagonistic joint: the LAAS elbow's settled angles against the static model.

References
----------
Tondu 2014, Section 4; data: gkharish/pneumaticarm_dentification (LAAS-CNRS), see experiments.joint_data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import write_csv
from ..errors import DataError, ParameterError
from ..experiments import joint_data as jd
from .figures import PaperFigure, _note, _save_with_data, _stack, _subplots
from .paper import NO_DATA, Verdict

__all__ = ["STATIC_MAP_FIGURE", "DYNAMICS_FIGURE", "figure_static_map", "figure_dynamics", "real_data_section",
           "real_data_lines", "dynamics_lines"]

SECTION_TITLE = "## Antagonistic joint: real data (LAAS elbow)"

STATIC_MAP_FIGURE = PaperFigure(
    "joint_static_map", "", "LAAS elbow: settled angles, up and down branches, against the static model"
)
"""The figure :func:`figure_static_map` draws (not a figure of the paper)."""
DYNAMICS_FIGURE = PaperFigure(
    "joint_dynamics", "", "LAAS elbow: measured angle against the preset driven by the recorded pressures"
)
"""The figure :func:`figure_dynamics` draws (not a figure of the paper)."""
_ZOOM_S = (-0.5, 3.0)

_PANELS = (("difference", "P1 - P2 (bar), P1 + P2 held"), ("p0", "P0 = (P1 + P2) / 2 (bar), P1 - P2 held"))
_MARKERS = {"up": ("^", "measured, way up"), "down": ("v", "measured, way back")}


def _check(points, model_points) -> None:
    need = {"file", "driver", "x_bar", "p1_bar", "p2_bar", "theta_rad"}
    for name, table in (("points", points), ("model_points", model_points)):
        if not isinstance(table, dict) or not need <= set(table):
            raise ParameterError(f"`{name}` must be a table (dict of arrays) with columns {', '.join(sorted(need))}"
                                 f" (experiments.joint_data); got {type(table).__name__}")
    if "branch" not in points:
        raise ParameterError("`points` must have a `branch` column (experiments.joint_data.settled_points)")


def _panel(ax, points, model_points, driver: str, label: str) -> list[dict]:
    parts = []
    branches = model_points.get("branch")
    for name in dict.fromkeys(model_points["file"][model_points["driver"] == driver]):
        sel = model_points["file"] == name
        if branches is None:
            line, = ax.plot(model_points["x_bar"][sel], model_points["theta_rad"][sel], lw=1.0, alpha=0.8)
            parts.append(_rows(model_points, sel, "model"))
        else:
            color = None
            for branch, style in (("up", "-"), ("down", "--")):
                on = sel & (branches == branch)
                line, = ax.plot(model_points["x_bar"][on], model_points["theta_rad"][on], style, lw=1.0,
                                alpha=0.8, color=color)
                color = line.get_color()
                parts.append(_rows(model_points, on, f"model_{branch}"))
        for branch, (marker, text) in _MARKERS.items():
            got = (points["file"] == name) & (points["branch"] == branch)
            ax.plot(points["x_bar"][got], points["theta_rad"][got], marker, color=line.get_color(), ms=6,
                    mfc="none" if branch == "down" else line.get_color(), ls="none")
            parts.append(_rows(points, got, f"measured_{branch}"))
    ax.set_xlabel(label)
    ax.set_ylabel("theta (rad, the logs' frame)")
    ax.grid(alpha=0.3)
    return parts


def _rows(table, sel, series: str) -> dict:
    cols = ("file", "x_bar", "p1_bar", "p2_bar", "theta_rad")
    out = {"series": np.full(int(np.count_nonzero(sel)), series)}
    out.update({c: np.asarray(table[c])[sel] for c in cols})
    return out


def figure_static_map(points, model_points, path, *, note: str = "") -> Path:
    """Settled angles (rad) of the logs, up and down branches, against the model's equilibrium; PNG and CSV.

    Parameters
    ----------
    points : dict of arrays
        Measured plateaus (``experiments.joint_data.settled_points`` / ``compare_static(...).points``).
    model_points : dict of arrays
        The model along the same pressure paths, rad: its equilibrium (``experiments.joint_data.model_paths``)
        or, with a ``branch`` column, its up and down branches (``experiments.joint_data.model_branches``).
    path : path-like
        The PNG; the data drawn go beside it as CSV (columns ``series``, ``file``, ``x_bar``, ``p1_bar``,
        ``p2_bar``, ``theta_rad``).
    note : str
        A line under the axes (e.g. the rms errors and the hysteresis).

    References
    ----------
    Tondu 2014, Section 4.
    """
    _check(points, model_points)
    fig, axes = _subplots(1, 2, figsize=(11, 4.6))
    parts = []
    for ax, (driver, label) in zip(axes, _PANELS):
        parts += _panel(ax, points, model_points, driver, label)
    for marker, text in _MARKERS.values():
        axes[0].plot([], [], marker, color="k", mfc="none" if "back" in text else "k", ls="none", label=text)
    if "branch" in model_points:
        axes[0].plot([], [], "-", color="k", label="model, way up (tau = +cap)")
        axes[0].plot([], [], "--", color="k", label="model, way back (tau = -cap)")
    else:
        axes[0].plot([], [], "-", color="k", label="model equilibrium")
    axes[0].legend(fontsize=8, loc="upper left")
    axes[0].set_title("pressure steps (simwithinitpres*)", fontsize=10)
    axes[1].set_title("compliance tests (compliancetest*)", fontsize=10)
    fig.suptitle(STATIC_MAP_FIGURE.title, fontsize=11)
    _note(fig, note)
    parts = [p for p in parts if p["series"].size]
    if not parts:
        raise ParameterError("`points` and `model_points` have nothing to draw")
    return _save_with_data(fig, _stack(parts), path)


def _zoom(ax, tr, k, name: str) -> None:
    t = tr["t_s"]
    sel = (t >= t[k] + _ZOOM_S[0]) & (t <= t[k] + _ZOOM_S[1])
    ax.plot(t[sel] - t[k], tr["theta_rad"][sel], lw=1.0, label="measured")
    ax.plot(t[sel] - t[k], tr["model_theta_rad"][sel], lw=1.0, label="model")
    ax.set_xlabel(f"time from the step at {t[k]:.1f} s (s)")
    ax.set_title(f"{name}: first step between pressurised plateaus", fontsize=9)
    ax.grid(alpha=0.3)


def figure_dynamics(dyn, path, *, files=None, note: str = "") -> Path:
    """Measured against simulated angle (rad) over time for a few logs: the whole log and its first step.

    Parameters
    ----------
    dyn : DynamicsComparison
        From ``experiments.joint_data.compare_dynamics``.
    path : path-like
        The PNG; beside it a CSV with columns ``file``, ``t_s``, ``measured_rad``, ``model_rad``.
    files : sequence of str or None
        The logs drawn (None: the first fit log and the first validation log).
    note : str
        A line under the axes.

    References
    ----------
    Tondu 2014, Section 4.
    """
    from ..experiments.joint_data import pressure_steps

    traces = getattr(dyn, "traces", None)
    if not isinstance(traces, dict) or not traces:
        raise ParameterError(f"`dyn` must be a DynamicsComparison with traces; got {type(dyn).__name__}")
    if files is None:
        files = [next((f for f, s in dyn.sets.items() if s == want), None) for want in ("fit", "validation")]
        files = [f for f in files if f is not None]
    missing = [f for f in files if f not in traces]
    if missing or not files:
        raise ParameterError(f"`files` must name logs of `dyn` ({', '.join(traces)}); got {list(files)!r}")
    fig, axes = _subplots(len(files), 2, figsize=(12, 3.4 * len(files)), squeeze=False)
    parts = []
    for row, name in zip(axes, files):
        tr = dyn.traces[name]
        row[0].plot(tr["t_s"], tr["theta_rad"], lw=0.8, label="measured")
        row[0].plot(tr["t_s"], tr["model_theta_rad"], lw=0.8, label="model (recorded pressures)")
        row[0].set_title(f"{name} ({dyn.sets[name]} log)", fontsize=9)
        row[0].set_xlabel("t (s)")
        row[0].set_ylabel("theta (rad)")
        row[0].grid(alpha=0.3)
        steps = pressure_steps(tr)
        if steps:
            _zoom(row[1], tr, steps[0][0], name)
        parts.append({"file": np.full(tr["t_s"].size, name), "t_s": tr["t_s"], "measured_rad": tr["theta_rad"],
                      "model_rad": tr["model_theta_rad"]})
    axes[0][0].legend(fontsize=8, loc="upper left")
    fig.suptitle(DYNAMICS_FIGURE.title + f" (pressure lag {dyn.lag_s:g} s)", fontsize=11)
    _note(fig, note)
    return _save_with_data(fig, _stack(parts), path)


def real_data_section(out, path=None) -> tuple[list[str], list[Verdict]]:
    """The report's real-data section: the laas-elbow preset refit on the logs' fit set and judged on the
    others; writes ``joint_static_map.png``/``.csv`` and ``joint_data_rms.csv`` into ``out``.

    ``path``: the logs' folder (None: ``experiments.joint_data.data_dir``). Without the logs the section
    is one line saying how to point to them, and no row. Also drives the preset open loop by every log's
    recorded pressures (``joint_dynamics.png``/``.csv``, ``joint_dynamics_steps.csv``). Returns the markdown
    lines and the paper-vs-ours rows.

    References
    ----------
    Tondu 2014, Section 4 and Eq. (6).
    """
    from ..models.joint_presets import load_joint_preset

    try:
        folder = jd.data_dir(path)
    except DataError:
        return [SECTION_TITLE, "", f"The LAAS elbow logs were not found: set `${jd.DATA_ENV}` to their folder "
                "(`shared/data/laas-elbow`) to compare the model with them.", ""], []
    out = Path(out)
    points = jd.all_settled_points(folder)
    preset = load_joint_preset("laas-elbow")
    fit = jd.fit_static(points, preset.joint)
    figure_static_map(fit.points, jd.model_branches(fit, n=20), out / "joint_static_map.png",
                      note=f"rms: fit logs {fit.rms_rad[('fit', 'pooled')]:.3f} rad, validation logs "
                      f"{fit.rms_rad[('validation', 'pooled')]:.3f} rad (pressurised plateaus)")
    rows = [(s, w, v) for (s, w), v in fit.rms_rad.items()]
    write_csv({"set": [r[0] for r in rows], "what": [r[1] for r in rows], "rms_rad": [r[2] for r in rows]},
              out / "joint_data_rms.csv")
    plant = preset.plant()
    dyn = jd.compare_dynamics(plant, folder)
    lagged = jd.compare_dynamics(plant, folder, lag=preset.lag)
    figure_dynamics(dyn, out / "joint_dynamics.png",
                    note=f"rms over whole logs: fit {dyn.rms_rad[('fit', 'pooled')]:.3f} rad, validation "
                    f"{dyn.rms_rad[('validation', 'pooled')]:.3f} rad; pressures as recorded (no lag)")
    write_csv(dict(dyn.ringing), out / "joint_dynamics_steps.csv")
    return real_data_lines(fit, preset) + dynamics_lines(dyn, lagged), [_verdict(fit), _dynamics_verdict(dyn)]


def _verdict(fit) -> Verdict:
    ours = (f"static map rms {fit.rms_rad[('validation', 'pooled')]:.3f} rad on the validation logs "
            f"({fit.rms_rad[('fit', 'pooled')]:.3f} on the fit logs); hysteresis "
            f"{np.min(fit.hysteresis['model_rad']):.3f}-{np.max(fit.hysteresis['model_rad']):.3f} rad vs measured "
            f"{np.min(fit.hysteresis['measured_rad']):.3f}-{np.max(fit.hysteresis['measured_rad']):.3f}")
    return Verdict("Antagonistic joint against a real elbow's static map", "Section 4 (LAAS logs)",
                   "no paper data: compared with the LAAS logs", ours, NO_DATA,
                   "the paper has no joint data; the LAAS-CNRS elbow's open-loop logs stand in")


def real_data_lines(fit, preset=None) -> list[str]:
    """The markdown of the real-data section from a :class:`~mckibben.experiments.joint_data.StaticFit`
    (``preset``: the laas-elbow JointPreset whose values are printed beside the fit's, or None)."""
    x = fit.x
    lines = [SECTION_TITLE, "",
             "Open-loop logs of the LAAS-CNRS elbow (gkharish/pneumaticarm_dentification, 100 Hz): the settled "
             "angle at the end of every pressure plateau, on the way up and on the way back. The laas-elbow "
             "preset's geometry is kept ([P7R]); five of the joint's own parameters are fitted by least squares "
             f"of the settled angles of the fit logs ({', '.join(jd.FIT_LOGS)}) and the model is judged on the "
             f"others ({', '.join(jd.VALIDATION_LOGS)}). One frame: the model's angles are the logs' (the "
             "symmetric angle theta_s places the muscles' symmetric point in the encoder's frame) and its "
             "pressures the recorded ones (the pressure threshold P_th is in the muscle force), so no offset and "
             "no pressure correction stand between the logs and the model. Model of a plateau: from the previous "
             "angle the link moves only if the static torque beats the sleeves' stiction R F_s (u1 + u2), u = max(P - P_th, 0) / (P_max - P_th), "
             "and stops where tau = +cap going up, -cap going down.", "",
             "![LAAS elbow static map](joint_static_map.png)", ""]
    return lines + _fit_table(fit, preset) + _rms_lines(fit) + _hysteresis_lines(fit) + _verdict_lines(fit)


def _fit_table(fit, preset) -> list[str]:
    """The fitted values beside the laas-elbow preset's (``preset``: a JointPreset or None)."""
    from ..models.mckibben import BAR

    x, j = fit.x, None if preset is None else preset.joint
    have = {"symmetric_angle_rad": j and j.symmetric_angle, "gravity_zero_rad": j and j.gravity_zero,
            "gravity_torque_Nm": j and j.gravity_torque,
            "pressure_threshold_bar": j and j.pressure_threshold / BAR,
            "sleeve_friction_N": preset and preset.friction_law and preset.friction_law.f_s}
    rows = (("symmetric angle theta_s (both muscles at eps0)", "symmetric_angle_rad", "rad", 4),
            ("gravity's zero theta_g (the link hangs down)", "gravity_zero_rad", "rad", 4),
            ("G = m g l_c", "gravity_torque_Nm", "N m", 3),
            ("pressure threshold P_th (a muscle pulls with P - P_th)", "pressure_threshold_bar", "bar", 3),
            ("sleeve friction F_s per muscle at 5 bar", "sleeve_friction_N", "N", 2))
    lines = ["| fitted | value | laas-elbow preset |", "|---|---|---|"]
    for label, key, unit, nd in rows:
        shown = "-" if have[key] is None else f"{have[key]:.{nd}f} {unit}"
        lines.append(f"| {label} | {x[key]:.{nd}f} {unit} | {shown} |")
    return lines + [f"| vented rest (the lower stop) | {fit.rest_rad:.4f} rad | "
                    f"{'-' if j is None else f'{j.theta_range[0]:.4f} rad'} |", ""]


def _rms_lines(fit) -> list[str]:
    r = fit.rms_rad
    lines = ["| log | set | rms (rad) |", "|---|---|---|"]
    lines += [f"| {w} | {s} | {v:.4f} |" for (s, w), v in r.items() if s != "all" and w not in ("up", "down", "pooled")]
    lines += ["", "| set | way up | way back | pooled |", "|---|---|---|---|"]
    lines += [f"| {s} | {r[(s, 'up')]:.4f} | {r[(s, 'down')]:.4f} | {r[(s, 'pooled')]:.4f} |"
              for s in ("fit", "validation", "all")]
    return lines + ["", "Data: `joint_static_map.csv`, `joint_data_rms.csv`.", ""]


def _hysteresis_lines(fit) -> list[str]:
    h = fit.hysteresis
    lines = ["| log | set | P1, P2 (bar) | measured down - up (rad) | model (rad) |", "|---|---|---|---|---|"]
    for i in range(h["file"].size):
        lines.append(f"| {h['file'][i]} | {h['set'][i]} | {h['p1_bar'][i]:.1f}, {h['p2_bar'][i]:.1f} | "
                     f"{h['measured_rad'][i]:.3f} | {h['model_rad'][i]:.3f} |")
    return lines + [""]


def _verdict_lines(fit) -> list[str]:
    r, h, x = fit.rms_rad, fit.hysteresis, fit.x
    comp = ", ".join(f"{v:.3f}" for (s, w), v in r.items() if s == "all" and str(w).startswith("compliance"))
    trend = np.corrcoef(h["p1_bar"], h["measured_rad"])[0, 1] if h["file"].size > 2 else float("nan")
    lo, _ = fit.joint.theta_range
    return [
        f"What the model reproduces: the static map of both kinds of log within {r[('validation', 'pooled')]:.3f} "
        f"rad rms on logs it was not fitted on ({r[('fit', 'pooled')]:.3f} on the fit logs), including the "
        f"compliance tests' rise with P0 at constant P1 - P2 (rms {comp} rad on those logs), the vented rest "
        f"(theta_g = {x['gravity_zero_rad']:.4f} rad, {1e3 * (x['gravity_zero_rad'] - lo):.1f} mrad above the stop: "
        f"the forearm hangs down), and a hysteresis of {np.min(h['model_rad']):.3f}-{np.max(h['model_rad']):.3f} "
        f"rad against the measured {np.min(h['measured_rad']):.3f}-{np.max(h['measured_rad']):.3f}.",
        "",
        "What it does not: the measured hysteresis shrinks as P1 grows (correlation with P1 "
        f"{trend:+.2f}), the model's stays near 2 cap / S; the symmetric angle theta_s = "
        f"{x['symmetric_angle_rad']:.2f} rad lies above the logs' range, so the muscles run far from their "
        f"symmetric state (muscle 1 near its rest length at theta = 0); G = {x['gravity_torque_Nm']:.2f} N m is an "
        f"effective load (forearm, wrist, hand), not a measured mass; the threshold P_th = "
        f"{x['pressure_threshold_bar']:.2f} bar is a fitted stand-in for the bladder's elasticity (Tondu-Lopez "
        "has none).",
        "",
    ]


def _dynamics_verdict(dyn) -> Verdict:
    ours = (f"open-loop replay of the recorded pressures: rms {dyn.rms_rad[('validation', 'pooled')]:.3f} rad on "
            f"the validation logs ({dyn.rms_rad[('fit', 'pooled')]:.3f} on the fit logs); first-overshoot ringing "
            f"{dyn.mean_frequency_hz('model'):.2f} Hz vs measured {dyn.mean_frequency_hz('measured'):.2f} Hz")
    return Verdict("Antagonistic joint against a real elbow's step responses", "Section 4 (LAAS logs)",
                   "no paper data: compared with the LAAS logs", ours, NO_DATA,
                   "the paper has no joint data; the LAAS-CNRS elbow's open-loop logs stand in")


def dynamics_lines(dyn, lagged=None) -> list[str]:
    """The markdown of the dynamics comparison (``lagged``: the same replay with the preset's pressure lag)."""
    lines = ["### Dynamics: the preset driven by the recorded pressures", "",
             "The laas-elbow preset (ideal pressures, sleeve stiction, viscous friction) is driven open loop by "
             "each log's recorded pressures, sample by sample, from rest at the log's first angle, over the whole "
             "log (no external torque); its angle is compared with the measured one. A step's ringing is read "
             "off its first overshoot: half the period from the overshoot's peak to the link's return (the next "
             "extremum, or where stiction holds it; a Coulomb friction does not change that duration).", "",
             "![LAAS elbow dynamics](joint_dynamics.png)", ""]
    head = "| log | set | rms, pressures as recorded (rad) |"
    if lagged is not None:
        head += f" rms, pressure lag {lagged.lag_s:g} s (rad) |"
    lines += [head, "|---|---|---|" + ("---|" if lagged is not None else "")]
    for name, s in dyn.sets.items():
        row = f"| {name} | {s} | {dyn.rms_rad[(s, name)]:.4f} |"
        lines.append(row + (f" {lagged.rms_rad[(s, name)]:.4f} |" if lagged is not None else ""))
    for s in ("fit", "validation", "all"):
        row = f"| pooled | {s} | {dyn.rms_rad[(s, 'pooled')]:.4f} |"
        lines.append(row + (f" {lagged.rms_rad[(s, 'pooled')]:.4f} |" if lagged is not None else ""))
    lines += ["", "| steps | set | ringing measured (Hz) | model (Hz) | peak after the step, measured (s) | model (s) "
              "| overshoot measured (rad) | model (rad) |", "|---|---|---|---|---|---|---|---|"]
    r = dyn.ringing
    for s in ("fit", "validation", "all"):
        sel = np.ones(r["file"].size, bool) if s == "all" else r["set"] == s
        if np.any(sel):
            m = {k: float(np.nanmean(v[sel])) for k, v in r.items() if k not in ("file", "set")}
            lines.append(f"| {int(np.count_nonzero(sel))} | {s} | {m['measured_frequency_hz']:.2f} | "
                         f"{m['model_frequency_hz']:.2f} | {m['measured_peak_s']:.2f} | {m['model_peak_s']:.2f} | "
                         f"{m['measured_overshoot_rad']:.3f} | {m['model_overshoot_rad']:.3f} |")
    lines += ["", "Data: `joint_dynamics.csv`, `joint_dynamics_steps.csv`.", ""]
    return lines + _dynamics_claims(dyn, lagged)


def _dynamics_claims(dyn, lagged) -> list[str]:
    r = dyn.ringing
    if not r["file"].size:
        return ["No step between pressurised plateaus in these logs: no ringing to compare.", ""]
    fm, fs = dyn.mean_frequency_hz("measured"), dyn.mean_frequency_hz("model")
    peak_m, peak_s = float(np.nanmean(r["measured_peak_s"])), float(np.nanmean(r["model_peak_s"]))
    ov_m, ov_s = float(np.nanmean(r["measured_overshoot_rad"])), float(np.nanmean(r["model_overshoot_rad"]))
    worst = max(dyn.sets, key=lambda f: dyn.rms_rad[(dyn.sets[f], f)])
    text = [f"What the dynamics reproduce: the whole logs within {dyn.rms_rad[('validation', 'pooled')]:.3f} rad rms "
            f"on the validation logs ({dyn.rms_rad[('fit', 'pooled')]:.3f} on the fit logs) from the recorded "
            f"pressures alone; a lightly damped step response ringing at {fs:.2f} Hz against the measured "
            f"{fm:.2f} Hz (first overshoot, mean over {r['file'].size} steps)."]
    if lagged is not None:
        lp = float(np.nanmean(lagged.ringing["model_peak_s"]))
        text[0] += (f" The first peak comes {peak_s:.2f} s after a step with the pressures as recorded, "
                    f"{lp:.2f} s with the preset's {lagged.lag_s:g} s pressure lag, measured {peak_m:.2f} s: the "
                    "recorded pressures are steps, the muscles' pressure is not.")
    gap = float(np.nanmean(r["settled_gap_rad"]))
    text += ["", f"What they do not: the first overshoot ({ov_s:.3f} rad in the model with the pressures as "
             f"recorded against {ov_m:.3f} measured) and where the link then settles: 2 s after a step the model "
             f"sits {gap:+.3f} rad beyond the measured angle in the step's direction (mean over the steps); in the "
             "figure the model's stiction (the cap the static hysteresis needs) holds the link at its first "
             "return where the real arm rings on (worst log "
             f"{worst}, rms {dyn.rms_rad[(dyn.sets[worst], worst)]:.3f} rad); the measured first overshoot rings "
             f"at {fm:.2f} Hz = {2.0 * np.pi * fm:.1f} rad/s, the identification's 7.53 rad/s set the preset's "
             "inertia.", ""]
    return text
