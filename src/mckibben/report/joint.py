"""The report's "Antagonistic joint" section: figures, their data and tables as CSV, and the markdown.

Runs the scenarios of :mod:`mckibben.experiments.joint` on the shipped
joint presets (``laas-elbow`` for every scenario, ``rayon-joint`` too for
the steps) and the stability map of ``laas-elbow``, and writes, per
scenario, a PNG with the drawn data beside it as CSV (same
stem) and a table of the measured numbers as CSV (``*_table.csv``); returns
the section's markdown lines and its row of the paper-vs-ours table. The
paper only announces the joint (Tondu 2014, Section 2.2 and the
conclusion): it has no joint figure and no joint number, so every figure
here says "not a figure of the paper" and nothing is judged against it.

Angles in rad, torques in N m, stiffness in N m/rad, pressures in bar,
gains ``k_I`` in bar/(rad s), loads in kg.

References
----------
Tondu 2014, Section 4 (the antagonistic actuator as the next step); Section 3.2, Figs. 6-10 (the
single-muscle experiments these scenarios mirror).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import write_csv
from ..experiments import joint as ej
from ..models.mckibben import BAR
from .figures import _legend_outside, _save_with_data, _stack, _subplots
from .paper import NO_DATA, Verdict

__all__ = [
    "JOINT_STEMS",
    "run_joint_experiments",
    "plot_joint_steps",
    "plot_joint_sines",
    "plot_joint_perturbation",
    "plot_joint_stiffness",
    "plot_joint_stability_map",
    "write_joint_tables",
    "joint_lines",
    "joint_verdicts",
    "joint_section",
]

JOINT_STEMS = ("joint_steps", "joint_sines", "joint_perturbation", "joint_stiffness", "joint_stability_map")
"""File stems of the section's figures (each ``.png`` with its ``.csv``; the tables ``<stem>_table.csv``)."""
_NOT_PAPER = "(not a figure of the paper)"
_EVERY = 10
"""Every 10th output sample (10 ms) goes to a figure's CSV."""


def run_joint_experiments(progress=None) -> dict:
    """Every scenario of the section, with each preset's gain first: a dict of the experiments' data.

    Keys: ``preset`` (the name every scenario but the steps runs on), ``tunings`` (preset name ->
    :class:`~mckibben.experiments.joint.GainTuning`, the presets of
    :data:`~mckibben.experiments.joint.STEP_PRESETS`), ``tuning`` (that of ``preset``), ``steps``
    (every preset's, in that order), ``sines``, ``perturbation``, ``stiffness``, ``stability``
    (:class:`~mckibben.experiments.joint.JointStabilityRun`). ``progress``: an optional callable given
    each stage's name.
    """
    say = progress or (lambda text: None)
    name = ej.DEFAULT_PRESET
    tunings, steps = {}, []
    for preset in dict.fromkeys((name, *ej.STEP_PRESETS)):
        say(f"joint: {preset} gain")
        tunings[preset] = ej.preset_gain(preset)
        if preset in ej.STEP_PRESETS:
            say(f"joint: {preset} steps")
            steps += ej.step_experiment(k_bar=tunings[preset].k_bar, preset=preset)
    k = tunings[name].k_bar
    say("joint: sinusoids")
    sines = ej.sine_experiment(k_bar=k, preset=name)
    say("joint: perturbation")
    pert = ej.perturbation_experiment(k_bar=k, preset=name)
    say("joint: stiffness")
    stiff = ej.stiffness_experiment(k_bar=k, preset=name)
    say("joint: stability map")
    stab = ej.stability_experiment(k_bar=k, preset=name)
    return {"preset": name, "tunings": tunings, "tuning": tunings[name], "steps": tuple(steps), "sines": sines,
            "perturbation": pert, "stiffness": stiff, "stability": stab}


def _title(ax, text: str) -> None:
    ax.set_title(f"{text} {_NOT_PAPER}", fontsize=9.5)


def plot_joint_steps(runs, path) -> Path:
    """The steps of :func:`~mckibben.experiments.joint.step_experiment`: a column per preset, a row per step
    size, a curve per load (angle in rad against time in s); PNG and its data as CSV."""
    presets = list(dict.fromkeys(r.preset for r in runs))
    rows = max(len({r.step for r in runs if r.preset == p}) for p in presets)
    fig, axes = _subplots(rows, len(presets), figsize=(7 * len(presets), 2.8 * rows), squeeze=False)
    parts = []
    for col, preset in enumerate(presets):
        mine = [r for r in runs if r.preset == preset]
        for ax, step in zip(axes[:, col], dict.fromkeys(r.step for r in mine)):
            same = [r for r in mine if r.step == step]
            for i, r in enumerate(same):
                ax.plot(r.result.t, r.result.x, color=f"C{i}", label=f"{r.load_kg:g} kg")
                tr = _trace(r.result, step_low_rad=step[0], step_high_rad=step[1], load_kg=r.load_kg)
                parts.append({"preset": np.full(tr["t_s"].size, preset), **tr})
            ax.plot(same[0].result.t, same[0].result.x_ref, "k--", lw=0.8, label="theta_d")
            ax.set_ylabel("angle theta (rad)")
            ax.set_xlabel("time (s)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")
            _title(ax, f"{preset}: {step[0]:.3f} -> {step[1]:.3f} -> {step[0]:.3f} rad, "
                       f"k_I = {same[0].k_bar:.2f} bar/(rad s)")
    for ax in axes.flat:
        if not ax.has_data():
            ax.set_visible(False)
    return _save_with_data(fig, _stack(parts), path)


def _trace(res, **const) -> dict:
    """Every :data:`_EVERY`-th sample of a run as columns (time s, angle and reference rad), with constants."""
    sl = slice(None, None, _EVERY)
    n = res.t[sl].size
    cols = {k: np.full(n, v, dtype=float) for k, v in const.items()}
    cols.update({"t_s": res.t[sl], "theta_rad": res.x[sl], "theta_d_rad": res.x_ref[sl]})
    return cols


def plot_joint_sines(runs, path) -> Path:
    """Sinusoid tracking: one panel per frequency (angle and reference, rad, against time, s); PNG and CSV."""
    fig, axes = _subplots(len(runs), 1, figsize=(8, 2.4 * len(runs)), squeeze=False)
    parts = []
    for ax, r in zip(axes[:, 0], runs):
        res = r.result
        ax.plot(res.t, res.x_ref, "k--", lw=0.8, label="theta_d")
        ax.plot(res.t, res.x, color="C0", label="theta")
        ax.axvline(r.t_hold_s + 1.0 / r.frequency_hz, color="0.6", lw=0.8, label="analysed from")
        ax.set_ylabel("angle (rad)")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        _legend_outside(ax)
        _title(ax, f"{r.preset}: tracking at {r.frequency_hz:g} Hz, {r.load_kg:g} kg: gain {r.gain:.2f}, "
                   f"lag {r.phase_lag_deg:.0f} deg")
        parts.append(_trace(res, frequency_hz=r.frequency_hz, load_kg=r.load_kg))
    return _save_with_data(fig, _stack(parts), path)


def plot_joint_perturbation(p, path) -> Path:
    """The torque caught and released: angle (rad) and the hand's torque (N m) against time (s); PNG and CSV."""
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(8, 5), sharex=True, height_ratios=(3, 1.4))
    res = p.result
    ax1.plot(res.t, res.x, label="theta")
    ax1.plot(res.t, res.x_ref, "k--", lw=0.8, label="theta_d")
    ax1.axhline(p.theta_rad + p.open_loop_deflection_rad, color="C3", ls=":", lw=1.0,
                label="open loop, static")
    for ax in (ax1, ax2):
        ax.axvspan(*p.hold, color="C1", alpha=0.15)
        ax.grid(alpha=0.3)
    held = np.where((res.t >= p.hold[0]) & (res.t < p.hold[1]), p.torque_Nm, 0.0)
    ax2.plot(res.t, held, color="C1")
    ax1.set_ylabel("angle (rad)")
    ax2.set_ylabel("hand torque (N m)")
    ax2.set_xlabel("time (s)")
    _legend_outside(ax1)
    _title(ax1, f"{p.preset}: {p.torque_Nm:.3f} N m held {p.hold[0]:g}-{p.hold[1]:g} s at {p.theta_rad:.3f} rad, "
                f"k_I = {p.k_bar:.2f} bar/(rad s)")
    cols = _trace(res)
    cols["torque_Nm"] = held[::_EVERY]
    return _save_with_data(fig, cols, path)


def plot_joint_stiffness(rows, path) -> Path:
    """Left: angle (rad) against the ramp's torque (N m), open and closed loop, per ``P0``; right: stiffness
    (N m/rad) against ``P0`` (bar), closed form, open loop and closed loop (apparent). PNG and CSV."""
    fig, (ax1, ax2) = _subplots(1, 2, figsize=(10, 4))
    parts = []
    for i, r in enumerate(rows):
        ax1.plot(r.torque, r.open_loop.x - r.theta_rad, color=f"C{i}", label=f"{r.p0_bar:g} bar, open loop")
        ax1.plot(r.torque, r.closed_loop.x - r.theta_rad, color=f"C{i}", ls="--", lw=0.9,
                 label=f"{r.p0_bar:g} bar, closed loop")
        sl = slice(None, None, _EVERY)
        parts.append({"p0_bar": np.full(r.torque[sl].size, r.p0_bar),
                      "rest_rad": np.full(r.torque[sl].size, r.theta_rad), "t_s": r.open_loop.t[sl],
                      "torque_Nm": r.torque[sl], "theta_open_loop_rad": r.open_loop.x[sl],
                      "theta_closed_loop_rad": r.closed_loop.x[sl]})
    ax1.set_xlabel("external torque (N m)")
    ax1.set_ylabel("angle from its rest at P1 = P2 = P0 (rad)")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=6.5)
    _title(ax1, f"{rows[0].preset}: slow torque ramp")
    p0 = [r.p0_bar for r in rows]
    ax2.plot(p0, [r.closed_form_Nm_per_rad for r in rows], "k-", label="closed form S(theta_eq, P0, P0)")
    ax2.plot(p0, [r.open_loop_Nm_per_rad for r in rows], "o", label="open loop, measured")
    ax2.plot(p0, [r.closed_loop_apparent_Nm_per_rad for r in rows], "s", label="closed loop, apparent at ramp end")
    ax2.set_xlabel("P0 (bar)")
    ax2.set_ylabel("stiffness (N m/rad)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    _title(ax2, "Stiffness against co-contraction")
    return _save_with_data(fig, _stack(parts), path)


def plot_joint_stability_map(stab, path) -> Path:
    """The largest stable ``k_I`` (bar/(rad s)) over ``P0`` (bar) and load (kg): closed form and linear, as heat
    maps with the gain in use marked at the nominal point; PNG and the map as CSV (nan: cannot be held)."""
    m = stab.map
    p0, loads = m.p0 / BAR, m.loads
    fig, axes = _subplots(1, 2, figsize=(11, 4))
    bounds = (("closed form (ideal joint, lag = converter's)", m.closed_form / BAR),
              (f"linear, sampled at {m.period * 1e3:g} ms" if m.period else "linear, continuous", m.linear / BAR))
    top = np.nanmax([np.nanmax(b) for _, b in bounds])
    for ax, (label, k) in zip(axes, bounds):
        mesh = ax.pcolormesh(_edges(p0), _edges(loads), np.ma.masked_invalid(k.T), vmin=0.0, vmax=top,
                             cmap="viridis", shading="flat")
        cbar = fig.colorbar(mesh, ax=ax)
        cbar.set_label("largest stable k_I (bar/(rad s))")
        slack = _slack_cells(stab)
        if slack.any():
            pi, li = np.nonzero(slack)
            ax.plot(p0[pi], np.asarray(loads, float)[li], "rx", ms=7, label="one muscle slack")
        ax.plot([stab.p0_bar], [0.0], "w*", ms=11, mec="k", label=f"in use: k_I = {stab.k_bar:.2f}")
        ax.set_xlabel("P0 (bar)")
        ax.set_ylabel("load (kg)")
        ax.legend(fontsize=7, loc="upper left")
        _title(ax, f"{stab.preset} at theta = {stab.theta_rad:.3f} rad:\n{label}")
    rows = m.rows()
    cols = {key: [np.nan if r[key] is None else r[key] for r in rows] for key in rows[0]}
    if stab.pulling is not None:  # the rows run over P0, then the loads: the map's C order
        cols["both_pulling"] = [str(bool(v)) for v in np.asarray(stab.pulling, bool).ravel()]
    return _save_with_data(fig, cols, path)


def _pulling(stab) -> np.ndarray:
    """Cells of the map where both muscles pull (all of them when the run does not say)."""
    shape = stab.map.linear.shape
    return np.ones(shape, bool) if stab.pulling is None else np.asarray(stab.pulling, bool)


def _slack_cells(stab) -> np.ndarray:
    """Cells of the map held (finite linear bound) with one muscle below its threshold."""
    return np.isfinite(stab.map.linear) & ~_pulling(stab)


def _edges(centres) -> np.ndarray:
    """Cell edges around sorted centres (a single centre gets a cell of width 1)."""
    c = np.asarray(centres, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate(([2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]))


def _cell(v):
    """A table cell: None (not measured) as an empty string, the rest unchanged."""
    return "" if v is None else v


def _step_table(runs) -> dict:
    rows = [(r, name, seg) for r in runs for name, seg in (("rise", r.rise), ("fall", r.fall))]
    return {
        "preset": [r.preset for r, _, _ in rows],
        "step_low_rad": [r.step[0] for r, _, _ in rows], "step_high_rad": [r.step[1] for r, _, _ in rows],
        "load_kg": [r.load_kg for r, _, _ in rows], "segment": [n for _, n, _ in rows],
        "k_bar_per_rad_s": [r.k_bar for r, _, _ in rows],
        "overshoot_pct": [s.overshoot_pct for _, _, s in rows], "t95_s": [_cell(s.t95_s) for _, _, s in rows],
        "steady_error_rad": [s.steady_state_error_m for _, _, s in rows],
        "settled": [str(bool(s.settled)) for _, _, s in rows],
        "encoder_resolution_rad": [r.resolution_rad for r, _, _ in rows],
    }


def _sine_table(runs) -> dict:
    return {
        "frequency_hz": [r.frequency_hz for r in runs], "load_kg": [r.load_kg for r in runs],
        "k_bar_per_rad_s": [r.k_bar for r in runs], "amplitude_rad": [r.amplitude_rad for r in runs],
        "max_abs_error_rad": [r.max_abs_error_rad for r in runs], "rms_error_rad": [r.rms_error_rad for r in runs],
        "gain": [r.gain for r in runs], "phase_lag_deg": [r.phase_lag_deg for r in runs],
    }


def _perturbation_table(p) -> dict:
    return {
        "theta_rad": [p.theta_rad], "torque_Nm": [p.torque_Nm], "hold_start_s": [p.hold[0]],
        "hold_end_s": [p.hold[1]], "load_kg": [p.load_kg], "k_bar_per_rad_s": [p.k_bar], "p0_bar": [p.p0_bar],
        "open_loop_deflection_rad": [p.open_loop_deflection_rad], "peak_held_rad": [p.peak_held_rad],
        "peak_after_release_rad": [p.peak_after_release_rad], "recovery_held_s": [_cell(p.recovery_held_s)],
        "recovery_release_s": [_cell(p.recovery_release_s)], "recovery_band_rad": [ej.RECOVERY_BAND_RAD],
        "stable": [str(p.stable)],
    }


def _stiffness_table(rows) -> dict:
    return {
        "p0_bar": [r.p0_bar for r in rows], "rest_rad": [r.theta_rad for r in rows],
        "torque_max_Nm": [r.torque_max_Nm for r in rows],
        "friction_torque_Nm": [r.friction_torque_Nm for r in rows],
        "closed_form_Nm_per_rad": [r.closed_form_Nm_per_rad for r in rows],
        "open_loop_Nm_per_rad": [r.open_loop_Nm_per_rad for r in rows],
        "open_loop_error": [r.open_loop_error for r in rows],
        "closed_loop_deviation_rad": [r.closed_loop_deviation_rad for r in rows],
        "closed_loop_apparent_Nm_per_rad": [r.closed_loop_apparent_Nm_per_rad for r in rows],
        "closed_loop_steady_rad": [r.closed_loop_steady_rad for r in rows],
    }


def _stability_table(stab) -> dict:
    """The gain in use against both bounds at the nominal point (P0 the preset's, no load)."""
    return {
        "preset": [stab.preset], "theta_rad": [stab.theta_rad], "p0_bar": [stab.p0_bar], "load_kg": [0.0],
        "k_bar_per_rad_s": [stab.k_bar], "ki_max_closed_form_bar_per_rad_s": [stab.closed_form_bar],
        "ki_max_linear_bar_per_rad_s": [stab.linear_bar], "margin_closed_form": [stab.margin_closed_form],
        "margin_linear": [stab.margin_linear],
        "period_s": [_cell(stab.map.period)],
    }


def write_joint_tables(data: dict, out) -> list[Path]:
    """Each scenario's table as ``<stem>_table.csv`` in ``out`` (units in the column names); returns the paths."""
    out = Path(out)
    tables = {"joint_steps": _step_table(data["steps"]), "joint_sines": _sine_table(data["sines"]),
              "joint_perturbation": _perturbation_table(data["perturbation"]),
              "joint_stiffness": _stiffness_table(data["stiffness"]),
              "joint_stability_map": _stability_table(data["stability"])}
    return [write_csv(cols, out / f"{stem}_table.csv") for stem, cols in tables.items()]


def _draw(data: dict, out: Path) -> None:
    plot_joint_steps(data["steps"], out / "joint_steps.png")
    plot_joint_sines(data["sines"], out / "joint_sines.png")
    plot_joint_perturbation(data["perturbation"], out / "joint_perturbation.png")
    plot_joint_stiffness(data["stiffness"], out / "joint_stiffness.png")
    plot_joint_stability_map(data["stability"], out / "joint_stability_map.png")


def joint_section(out, bar=None) -> tuple[list[str], list[Verdict]]:
    """Run the joint's scenarios, write their figures and tables into ``out``; return the markdown lines and
    the section's row of the paper-vs-ours table. ``bar``: the reproduce progress bar (or None)."""
    say = bar.set_postfix_str if bar is not None else None
    data = run_joint_experiments(say)
    if bar is not None:
        bar.update()
    out = Path(out)
    _draw(data, out)
    write_joint_tables(data, out)
    if bar is not None:
        bar.update()
    return joint_lines(data), joint_verdicts(data)


def joint_verdicts(data: dict) -> list[Verdict]:
    """The one row of the paper-vs-ours table: the paper announces the joint and reports nothing on it."""
    rows, stab = data["stiffness"], data["stability"]
    ours = (f"model predictions only ({data['preset']}): k_I = {data['tuning'].k_bar:.2f} bar/(rad s), "
            f"{stab.margin_linear:.1f}x below its linear bound; open-loop stiffness "
            f"{rows[0].open_loop_Nm_per_rad:.2f} to {rows[-1].open_loop_Nm_per_rad:.2f} N m/rad over P0 = "
            f"{rows[0].p0_bar:g} to {rows[-1].p0_bar:g} bar")
    return [Verdict("Extension to a pair of antagonistic muscles (double effect)", "Conclusion",
                    "announced as the next step; no experiment, no number", ours, NO_DATA,
                    "the paper has no joint data to compare with")]


def _f(v, digits: int = 3, scale: float = 1.0) -> str:
    return "-" if v is None else f"{v * scale:.{digits}f}"


def joint_lines(data: dict) -> list[str]:
    """The markdown of the "Antagonistic joint" section from the experiments' data (see :func:`joint_section`)."""
    return (_intro_lines(data) + _step_lines(data["steps"], data["tunings"]) + _sine_lines(data["sines"])
            + _perturbation_lines(data["perturbation"]) + _stiffness_lines(data["stiffness"])
            + _stability_lines(data["stability"]) + _assumption_lines())


def _gain_line(name: str, tuning) -> str:
    how = ("the preset file's [control] gain" if tuning.source == "file" else
           f"tuned as on the single-muscle twin (fastest 95 % time on the first step below at no load with at most "
           f"{ej.OVERSHOOT_LIMIT_PCT:g} % overshoot, still so at {ej.GAIN_MARGIN:g}x the gain)")
    return (f"- {name}: k_I = {tuning.k_bar:.2f} bar/(rad s), {how}; its step: t95 {_f(tuning.t95_s, 2)} s, "
            f"overshoot {tuning.overshoot_pct:.2f} %.")


def _intro_lines(data: dict) -> list[str]:
    name = data["preset"]
    spec = ej.joint_preset(name)
    return [
        "## Antagonistic joint (a prediction: the paper has no joint data)",
        "",
        "The paper ends by announcing the next step, \"a pair of antagonistic artificial muscles\" as a "
        "double-effect actuator; it reports no joint experiment and no joint number. Everything in this "
        "section is therefore a prediction of our model, on the shipped joint presets, and nothing in it is "
        "judged against the paper.",
        "",
        f"Every scenario runs on {ej.twin_source(name)}. The steps run on "
        f"{', '.join(ej.STEP_PRESETS)} too. Sampled single integral action on the pressure difference, "
        f"dP = k_I int (theta_d - theta) dt, P1 = P0 + dP, P2 = P0 - dP (clipped to [0, {spec.p_max_bar:g}] bar), "
        "at the preset's period, no lag of its own (the pressure model is the lag), at the preset's P0 unless "
        "said. Where the scenarios go is read off each preset: the middle of the angles around its rest that it "
        f"holds at its P0 under every load with both muscles pulling above their threshold, |dP| within "
        f"{ej.HOLD_SHARE * 100:g} % of the pressure room (min(P0 - P_th, P_max - P0)), and at least "
        f"{ej.HOLD_STIFFNESS_SHARE * 100:g} % of the rest's stiffness left (gravity beyond the horizontal softens "
        "the joint, and the integral loop's bound on k_I falls with the stiffness).",
        "",
        "The gains, used in every run below:",
        "",
        *[_gain_line(n, t) for n, t in data["tunings"].items()],
        "",
    ]


def _step_lines(runs, tunings) -> list[str]:
    lines = [
        "### Steps of 0.2 and 0.5 rad under load",
        "",
        "![joint steps](joint_steps.png)",
        "",
        "Up at 1 s, back down 8 s later; metrics per segment (t95 from the segment's start; steady error "
        "at its end). Data: `joint_steps.csv`, table `joint_steps_table.csv`.",
        "",
        "| preset | step (rad) | load (kg) | segment | overshoot (%) | t95 (s) | steady error (mrad) | settled |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        for name, s in (("up", r.rise), ("down", r.fall)):
            lines.append(f"| {r.preset} | {r.step[0]:.3f} <-> {r.step[1]:.3f} | {r.load_kg:g} | {name} | "
                         f"{s.overshoot_pct:.2f} | {_f(s.t95_s, 2)} | {s.steady_state_error_m * 1e3:+.3f} | "
                         f"{'yes' if s.settled else 'no'} |")
    lines += ["", "Both directions are driven (double effect): unlike the single muscle, the way down is "
              "closed-loop too."]
    for preset in tunings:
        mine = [r for r in runs if r.preset == preset]
        if mine:
            worst = max(abs(s.steady_state_error_m) for r in mine for s in (r.rise, r.fall))
            res = mine[0].resolution_rad
            counts = f" ({worst / res:.1f} encoder counts of {res * 1e3:.2f} mrad)" if res > 0.0 else " (exact encoder)"
            lines.append(f"Largest steady error on {preset}: {worst * 1e3:.3f} mrad{counts}.")
    return lines + [""]


def _sine_lines(runs) -> list[str]:
    lines = [
        "### Sinusoid tracking",
        "",
        "![joint sinusoids](joint_sines.png)",
        "",
        f"theta_d = {runs[0].offset_rad:.3f} + {runs[0].amplitude_rad:.3f} sin(2 pi f t) rad after a 1 s hold, "
        "three periods, analysed after the first. Gain and lag of theta at f by least squares, the lag unwrapped "
        "along the frequencies as on a Bode plot. "
        "Data: `joint_sines.csv`, table `joint_sines_table.csv`.",
        "",
        "| f (Hz) | load (kg) | max abs error (rad) | rms error (rad) | gain | phase lag (deg) |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(f"| {r.frequency_hz:g} | {r.load_kg:g} | {r.max_abs_error_rad:.3f} | {r.rms_error_rad:.3f} | "
                     f"{r.gain:.3f} | {r.phase_lag_deg:.0f} |")
    slow, fast = runs[0], runs[-1]
    lines += ["", f"The integral action alone, at the gain that steps without overshoot, is a low-pass loop: the "
              f"gain falls from {slow.gain:.2f} at {slow.frequency_hz:g} Hz to {fast.gain:.2f} at "
              f"{fast.frequency_hz:g} Hz and the lag grows from {slow.phase_lag_deg:.0f} to "
              f"{fast.phase_lag_deg:.0f} deg. The sleeves' stiction can hold the link at a reversal until the "
              "pressures have turned the static torque through twice the friction torque. (The paper retunes "
              "its gain for tracking; we keep the step gain here.)", ""]
    return lines


def _perturbation_lines(p) -> list[str]:
    swing = (" The peak while held exceeds the static deflection: the lightly damped link swings past it before "
             "the integral action takes it back." if p.peak_held_rad > abs(p.open_loop_deflection_rad) else "")
    if p.peak_after_release_rad > p.peak_held_rad:
        swing += (" The peak after the release is the larger: the pressure difference the integral built against "
                  "the hand then acts alone, a torque step of the same size the other way, until it unwinds.")
    return [
        "### A torque caught and released",
        "",
        "![joint perturbation](joint_perturbation.png)",
        "",
        f"Holding {p.theta_rad:.3f} rad on {p.preset}, a hand applies {p.torque_Nm:.3f} N m from {p.hold[0]:g} to "
        f"{p.hold[1]:g} s: the torque that would deflect the uncontrolled joint by "
        f"{abs(p.open_loop_deflection_rad):.3f} rad (torque over the closed-form stiffness at the holding "
        f"pressures). With control the peak deviation is {p.peak_held_rad:.3f} rad "
        f"while held and {p.peak_after_release_rad:.3f} rad after the release. Back within "
        f"{ej.RECOVERY_BAND_RAD * 1e3:g} mrad: {_f(p.recovery_held_s, 2)} s after the catch (`-`: not before the "
        f"release), {_f(p.recovery_release_s, 2)} s after the release. Stable: {'yes' if p.stable else 'no'}."
        f"{swing} Data: `joint_perturbation.csv`, table `joint_perturbation_table.csv`.",
        "",
    ]


def _stiffness_lines(rows) -> list[str]:
    lines = [
        "### Stiffness against the co-contraction pressure",
        "",
        "![joint stiffness](joint_stiffness.png)",
        "",
        f"On {rows[0].preset}, from the link's rest at P1 = P2 = P0, a slow external torque ramp (from 1 s, "
        f"over {rows[0].ramp_s:g} s, to the sleeves' static friction torque plus S times "
        f"{ej.STIFFNESS_DEFLECTION_RAD:g} rad, then held 10 s). Open loop (both muscles held at P0) the stiffness "
        "is the inverse slope of theta against the torque while the link slides; the closed form is "
        "S = -d tau / d theta at that rest (2 K2 (P0 - P_th) + G cos(theta_s - theta_g) where the rest is the "
        "symmetric angle theta_s). The P0 levels are those where the rest, the open-loop deflection and the "
        "closed loop's holding pressures all stay inside the range with unclipped pressures. Closed loop "
        "the integral action's steady stiffness is infinite in theory; we report the apparent stiffness at the "
        "end of the ramp (torque over deviation) and what is left after the hold. Data: `joint_stiffness.csv`, "
        "table `joint_stiffness_table.csv`.",
        "",
        "| P0 (bar) | rest (rad) | ramp to (N m) | friction torque (N m) | closed form (N m/rad) | "
        "open loop (N m/rad) | difference | closed loop, apparent (N m/rad) | closed loop, after the hold (mrad) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r.p0_bar:g} | {round(r.theta_rad, 3) + 0.0:.3f} | {r.torque_max_Nm:.3f} | "
                     f"{r.friction_torque_Nm:.3f} | {r.closed_form_Nm_per_rad:.3f} | {r.open_loop_Nm_per_rad:.3f} | "
                     f"{r.open_loop_error * 100:+.2f} % | "
                     f"{r.closed_loop_apparent_Nm_per_rad:.1f} | {r.closed_loop_steady_rad * 1e3:.2f} |")
    lines += ["", "What is left after the hold (last column) is the sleeves' stiction: the closed-loop link stays "
              "stuck until the pressures have turned the static torque through twice the friction torque, which "
              "scales with P0.", ""]
    return lines


def _stability_lines(stab) -> list[str]:
    m = stab.map
    held = np.isfinite(m.linear)
    lo, hi = (float(np.nanmin(m.linear)) / BAR, float(np.nanmax(m.linear)) / BAR) if held.any() else (0.0, 0.0)
    gap = np.nanmax(np.abs(m.linear / m.closed_form - 1.0)) if held.any() else 0.0
    sampling = f"sampled at {m.period * 1e3:g} ms" if m.period else "continuous"
    pulled = np.where(_pulling(stab), m.linear, np.nan)
    trend = (f"Where both muscles pull, the bound {_trend(pulled, 0)} with P0 (the stiffness, "
             f"2 K2 (P0 - P_th) plus gravity's, grows with it); with the load it {_load_trends(pulled, m.p0 / BAR)}.")
    slack = _slack_cells(stab)
    if slack.any():
        trend += (f" In {int(slack.sum())} cell(s) (marked x) one muscle is held below its threshold: slack, the "
                  "joint is single-effect there and its bound is not comparable.")
    blank = "" if held.all() else (" Blank cells: the angle cannot be held there with both pressures unclipped "
                                   "(no linearisation of a saturated muscle).")
    return [
        "### Stability: the largest stable k_I over P0 and load",
        "",
        "![joint stability map](joint_stability_map.png)",
        "",
        f"On {stab.preset} at theta = {stab.theta_rad:.3f} rad: the ideal joint's Routh-Hurwitz bound in closed "
        "form (its lag the converters' time constant, orifices neglected) and the exact linearisation of the "
        f"simulated loop (the preset's pressure model, sleeve friction's slip branch, {sampling}), "
        f"over P0 = {m.p0[0] / BAR:g} to {m.p0[-1] / BAR:g} bar and loads {m.loads[0]:g} to {m.loads[-1]:g} kg. "
        f"The linear bound spans {lo:.2f} to {hi:.2f} bar/(rad s) and differs from the closed form by at most "
        f"{gap * 100:.1f} %. {trend}{blank} Data: `joint_stability_map.csv`, table "
        "`joint_stability_map_table.csv`.",
        "",
        f"The gain in use, k_I = {stab.k_bar:.2f} bar/(rad s), at the nominal point (P0 = {stab.p0_bar:g} bar, "
        f"no load): closed-form bound {stab.closed_form_bar:.2f}, linear bound {stab.linear_bar:.2f} "
        f"bar/(rad s), a margin of {stab.margin_linear:.2f}x ({stab.margin_closed_form:.2f}x on the closed form).",
        "",
    ]


def _load_trends(values, p0_bar) -> str:
    """How each row of ``values`` (one per ``P0``, bar) goes along the loads, grouped: "rises at P0 = ... bar"."""
    groups: dict[str, list[str]] = {}
    for row, p0 in zip(np.asarray(values, float), p0_bar):
        if np.isfinite(row).sum() >= 2:
            groups.setdefault(_trend(row[np.isfinite(row)], 0), []).append(f"{p0:g}")
    if not groups:
        return "cannot be followed (fewer than two held loads at every P0)"
    return ", ".join(f"{how} at P0 = {', '.join(p)} bar" for how, p in groups.items())


def _trend(values, axis: int) -> str:
    """How ``values`` go along ``axis`` over the cells where both neighbours are finite: rises, falls or neither."""
    d = np.diff(np.asarray(values, float), axis=axis)
    d = d[np.isfinite(d)]
    if d.size and np.all(d > 0.0):
        return "rises"
    if d.size and np.all(d < 0.0):
        return "falls"
    return "is not monotonic"


def _assumption_lines() -> list[str]:
    return [
        "### What is modelled and what is assumed",
        "",
        "- Modelled: two Tondu-Lopez muscles on a pulley (force quadratic in the contraction), gravity on the "
        "link and its load, joint viscous friction, sleeve friction per muscle scaled by its own pressure "
        "(Eq. (6) form, with true stiction), per muscle the single-muscle twin's pneumatic chain (I/P converter "
        "lag, orifice filling the varying volume), stops, the preset's encoder, a sampled controller.",
        "- Assumed: every number tagged [A] in the preset files (models/presets/joints/*.toml); the others are "
        "tagged with their source (the LAAS-CNRS arm's model, its open-loop logs, the paper).",
        "- Not modelled: the real elbow's static hysteresis beyond what stiction gives, muscle-to-muscle "
        "differences, valve dead-zones, cable or pulley compliance.",
        "- No number here can be checked against the paper; none is.",
        "",
    ]
