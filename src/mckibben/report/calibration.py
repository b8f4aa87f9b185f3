"""Figures of a calibration (measured against simulated per log, the residuals, the linear baseline) and the
report's "calibrated on real data" section (the laas-elbow joint calibrated on the LAAS elbow's logs).

References
----------
Tondu 2014, Eq. (1)-(6) and Section 4; see :mod:`mckibben.analysis.calibration` and
:mod:`mckibben.experiments.calibration_data`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._io import output_dir, write_csv
from ..errors import ParameterError
from .figures import PaperFigure, _note, _save_with_data, _stack, _subplots
from .paper import NO_DATA, Verdict

__all__ = ["figure_validation", "figure_hysteresis", "calibration_section", "calibration_lines",
           "calibration_table", "compare_sentence", "hysteresis_sentence", "VALIDATION_FIGURE", "HYSTERESIS_FIGURE",
           "SECTION_TITLE", "DOCS_QUICK_NOTE"]

SECTION_TITLE = "## Calibrated on real data (LAAS elbow)"
"""The section's heading in ``report.md``."""
VALIDATION_FIGURE = PaperFigure(
    "calibration_validation", "", "LAAS elbow, held-out logs: measured, calibrated model, linear baseline"
)
"""The figure of the held-out logs (not a figure of the paper)."""
HYSTERESIS_FIGURE = PaperFigure(
    "calibration_hysteresis", "", "LAAS elbow: static hysteresis, measured against calibrated model and baseline"
)
"""The figure of the up/down pairs (not a figure of the paper)."""
DOCS_QUICK_NOTE = ("This is the quick calibration (one start, few evaluations), the one the documentation's build "
                   "runs since the full one costs minutes: its numbers are the quick search's; "
                   "`mckibben reproduce --calibration full` runs the full one.")
"""Said in the section when ``quick``: the docs build uses the quick calibration."""


def _log_rows(name: str, tr: dict) -> dict:
    n = tr["t_s"].size
    base = tr.get("baseline", np.full(n, np.nan))
    return {"log": np.full(n, name), "t_s": tr["t_s"], "measured": tr["measured"], "model": tr["model"],
            "baseline": base}


def figure_validation(validation, path, *, title: str = "") -> Path:
    """Measured and simulated output of every log (and the linear baseline's, where known) above the
    residuals; PNG at ``path`` and the drawn data as CSV beside it (same stem).

    Parameters
    ----------
    validation : Validation
        From :func:`mckibben.analysis.calibration.validate` (its ``traces``).
    path : path
        The PNG to write.
    title : str
        The figure's title.

    References
    ----------
    Tondu 2014, Eq. (1)-(6).
    """
    traces = getattr(validation, "traces", None)
    if not isinstance(traces, dict) or not traces:
        raise ParameterError(f"`validation` must be a Validation with traces; got {type(validation).__name__}")
    names = list(traces)
    fig = Figure(figsize=(11.0, 2.6 * len(names) + 0.6))
    axes = fig.subplots(len(names), 2, squeeze=False, width_ratios=(3, 1.3))
    unit = validation.unit
    rms = {r["log"]: r for r in validation.logs}
    for (ax, axr), name in zip(axes, names):
        tr = traces[name]
        ax.plot(tr["t_s"], tr["measured"], color="0.2", lw=0.9, label="measured")
        ax.plot(tr["t_s"], tr["model"], color="C0", lw=0.9, label="calibrated model")
        if "baseline" in tr:
            ax.plot(tr["t_s"], tr["baseline"], color="C1", lw=0.8, ls="--", label="linear baseline")
        r = rms[name]
        extra = (f"; baseline {r['baseline'][f'rms_{unit}']:.3g}" if "baseline" in r else "")
        ax.set_title(f"{name}: rms {r[f'rms_{unit}']:.3g} {unit}{extra}", fontsize=9)
        ax.set_ylabel(unit)
        axr.plot(tr["t_s"], tr["model"] - tr["measured"], color="C0", lw=0.7, label="model")
        if "baseline" in tr:
            axr.plot(tr["t_s"], tr["baseline"] - tr["measured"], color="C1", lw=0.6, ls="--", label="baseline")
        axr.axhline(0.0, color="0.5", lw=0.5)
        axr.set_title("simulated - measured", fontsize=9)
    axes[0][0].legend(fontsize=8, loc="best")
    axes[-1][0].set_xlabel("t (s)")
    axes[-1][1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save_with_data(fig, _stack([_log_rows(n, traces[n]) for n in names]), path)


def figure_hysteresis(pairs: dict, path, *, note: str = "") -> Path:
    """The up/down gaps (settled angle on the way down minus on the way up, rad) of each pair of plateaus at
    the same pressures: measured, calibrated model, linear baseline; PNG at ``path`` and the pairs as CSV
    beside it (columns ``file``, ``set``, ``p1_bar``, ``p2_bar``, ``measured_gap_rad``, ``model_gap_rad``,
    ``baseline_gap_rad``).

    Parameters
    ----------
    pairs : dict of arrays
        :func:`mckibben.experiments.calibration_data.pair_table`.
    path : path
        The PNG to write.
    note : str
        A line under the axes.

    References
    ----------
    Tondu 2014, Eq. (6) and Section 4 (the sleeves' friction holds the joint short of its equilibrium).
    """
    from ..experiments.calibration_data import SERIES

    need = {"file", "set", "p1_bar", "p2_bar", *(f"{s}_gap_rad" for s in SERIES)}
    if not isinstance(pairs, dict) or not need <= set(pairs) or not np.asarray(pairs["file"]).size:
        raise ParameterError("`pairs` must be a non-empty table with columns " + ", ".join(sorted(need))
                             + f" (experiments.calibration_data.pair_table); got {type(pairs).__name__}")
    n = pairs["file"].size
    fig, ax = _subplots(1, 1, figsize=(max(6.0, 0.9 * n + 3.0), 4.4))
    x = np.arange(n)
    labels = {"measured": "measured", "model": "calibrated model", "baseline": "linear baseline"}
    for i, s in enumerate(SERIES):
        ax.bar(x + (i - 1) * 0.27, pairs[f"{s}_gap_rad"], width=0.27, color=("0.3", "C0", "C1")[i], label=labels[s])
    ax.axhline(0.0, color="0.5", lw=0.5)
    ax.set_xticks(x, [f"{str(f).removesuffix('.csv')}\n{a:.1f}, {b:.1f} bar ({st})" for f, a, b, st
                      in zip(pairs["file"], pairs["p1_bar"], pairs["p2_bar"], pairs["set"])], fontsize=6.5,
                  rotation=30, ha="right")
    ax.set_ylabel("down - up settled angle (rad)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3, axis="y")
    fig.suptitle(HYSTERESIS_FIGURE.title, fontsize=11)
    _note(fig, note)
    return _save_with_data(fig, {k: pairs[k] for k in ("file", "set", "p1_bar", "p2_bar",
                                                      *(f"{s}_gap_rad" for s in SERIES))}, path)


def calibration_table(res) -> dict:
    """Per log and pooled per set: ``set``, ``log``, ``samples``, ``model_rms_rad``, ``model_max_rad``,
    ``baseline_rms_rad``, ``baseline_max_rad``, ``preset_rms_rad``, ``preset_max_rad`` (rad) of a
    :class:`~mckibben.experiments.calibration_data.LaasCalibration` (the rows of ``calibration.csv``)."""
    rows = []
    for set_, val, pre in (("fit", res.fit, res.preset_fit), ("held-out", res.held_out, res.preset_held_out)):
        preset = {r["log"]: r for r in pre.logs}
        for r in val.logs + [dict(val.pooled, log="pooled")]:
            p = preset[r["log"]] if r["log"] != "pooled" else pre.pooled
            rows.append({"set": set_, "log": r["log"], "samples": int(r["samples"]), "model_rms_rad": r["rms_rad"],
                         "model_max_rad": r["max_abs"], "baseline_rms_rad": r["baseline"]["rms_rad"],
                         "baseline_max_rad": r["baseline"]["max_abs"], "preset_rms_rad": p["rms_rad"],
                         "preset_max_rad": p["max_abs"]})
    return {k: [r[k] for r in rows] for k in rows[0]}


def compare_sentence(ours: float, theirs: float) -> str:
    """``"N times below"``, ``"N times above"`` or ``"equal to"``: ``ours`` against ``theirs`` (same unit)."""
    if not (np.isfinite(ours) and np.isfinite(theirs)) or ours == theirs:
        return "equal to" if ours == theirs else "not comparable with"
    if min(ours, theirs) <= 0.0:
        return "below" if ours < theirs else "above"
    ratio = max(ours, theirs) / min(ours, theirs)
    return f"{ratio:.{2 if ratio < 2.0 else 1}f} times {'below' if ours < theirs else 'above'}"


def calibration_section(out, path=None, *, quick: bool = False, bar=None) -> tuple[list[str], list[Verdict]]:
    """The report's "calibrated on real data" section and its paper-vs-ours row.

    The laas-elbow preset calibrated on the LAAS elbow's fit logs and judged on the held-out ones against the
    linear baseline (:func:`mckibben.experiments.calibration_data.calibrate_laas`). Writes into ``out``:
    ``calibration_validation.png``/``.csv`` (the held-out logs), ``calibration_hysteresis.png``/``.csv`` (the
    up/down pairs), ``calibration.csv`` (:func:`calibration_table`) and ``laas-elbow-calibrated.toml``.
    Without the logs the section is one line saying how to point to them, and no row.

    Parameters
    ----------
    out : path
        The report's folder.
    path : path, optional
        The logs' folder (:func:`mckibben.experiments.joint_data.data_dir`).
    quick : bool
        The quick calibration (:data:`mckibben.experiments.calibration_data.QUICK`).
    bar : object, optional
        ``reproduce``'s progress bar (``set_postfix_str``, ``update``).

    References
    ----------
    Tondu 2014, Section 4 and Eq. (1)-(6).
    """
    from ..experiments import calibration_data as ecd
    from ..experiments.joint_data import DATA_ENV

    if bar is not None:
        bar.set_postfix_str("calibration on the LAAS logs" + (" (quick)" if quick else ""))
    res = ecd.calibrate_laas(path, quick=quick)
    if not res.found:
        return [SECTION_TITLE, "", f"The LAAS elbow logs were not found ({res.message}): set `${DATA_ENV}` to "
                "their folder (`shared/data/laas-elbow`) to calibrate the joint on them.", ""], []
    if bar is not None:
        bar.update()
    out = output_dir(out)
    c = res.calibration
    figure_validation(res.held_out, out / f"{VALIDATION_FIGURE.stem}.png", title=VALIDATION_FIGURE.title)
    if res.pairs["file"].size:
        figure_hysteresis(res.pairs, out / f"{HYSTERESIS_FIGURE.stem}.png",
                          note="down - up: the settled angle at the same pressures reached from above minus "
                          "from below")
    write_csv(calibration_table(res), out / "calibration.csv")
    (out / "laas-elbow-calibrated.toml").write_text(c.spec.text, encoding="utf-8")
    if bar is not None:
        bar.update()
    return calibration_lines(res), [_verdict(res)]


def _pooled(res) -> dict:
    """The pooled rms (rad) of the model, the baseline and the preset, per set."""
    out = {}
    for set_, val, pre in (("fit", res.fit, res.preset_fit), ("held-out", res.held_out, res.preset_held_out)):
        out[set_] = {"model": val.pooled["rms_rad"], "baseline": val.pooled["baseline"]["rms_rad"],
                     "preset": pre.pooled["rms_rad"]}
    return out


def calibration_lines(res) -> list[str]:
    """The section's markdown from a found :class:`~mckibben.experiments.calibration_data.LaasCalibration`."""
    return (_method_lines(res) + _parameter_lines(res.calibration) + _log_lines(res) + _pooled_lines(res)
            + _hysteresis_lines(res) + _notes_lines(res.calibration) + _difference_lines(res))


def _names(files) -> str:
    return ", ".join(str(f).removesuffix(".csv") for f in files)


def _method_lines(res) -> list[str]:
    c, search = res.calibration, res.search
    sigma = float(np.median(list(c.noise.values())))
    return [SECTION_TITLE, "",
            f"The laas-elbow preset is driven open loop by each log's recorded pressures (they stand for the "
            f"commands) from the log's first state, and the joint's default free set ({', '.join(c.free)}) is "
            f"fitted by least squares of its angle against the measured one over the whole of the fit logs "
            f"({_names(res.fit_logs)}); everything else keeps the preset's value. Every residual is weighted "
            f"by the angle's noise level estimated in the data ({sigma:.2g} rad), the search runs from "
            f"{search['starts']} start(s) with at most {search['max_evaluations']} evaluations each "
            f"({'the quick' if res.quick else 'the full'} calibration: {c.simulations} replays in "
            f"{c.batch_calls} batch calls, {c.time_s:.0f} s), and the 95 % intervals allow for the residuals' "
            "correlation in time (AR(1)). The linear baseline is a third-order transfer function with dead time "
            "from the two pressures to the angle, fitted by output error on the same fit logs. Both are judged "
            f"on the held-out logs ({_names(res.validation_logs)}), which neither saw, beside the uncalibrated "
            "preset.", "",
            f"![calibrated on real data]({VALIDATION_FIGURE.stem}.png)", ""]


def _parameter_lines(c) -> list[str]:
    from ..analysis.calibration import PARAMETERS

    lines = ["| parameter | what | unit | start (preset) | fitted | 95 % interval | pinned |",
             "|---|---|---|---|---|---|---|"]
    for n in c.free:
        p, (a, b) = PARAMETERS["joint"][n], c.intervals[n]
        lines.append(f"| {n} | {p.doc} | {p.unit or '-'} | {c.start_values[n]:.4g} | {c.values[n]:.4g} | "
                     f"{a:.4g} to {b:.4g} | {'yes' if c.pinned[n] else 'no'} |")
    return lines + ["", "The fitted file: `laas-elbow-calibrated.toml` (its `[baseline]` table holds the "
                        "linear baseline).", ""]


def _log_lines(res) -> list[str]:
    tab = calibration_table(res)
    lines = ["| log | set | calibrated rms (rad) | calibrated max (rad) | baseline rms (rad) | baseline max (rad) "
             "| preset rms (rad) | preset max (rad) |", "|---|---|---|---|---|---|---|---|"]
    for i, name in enumerate(tab["log"]):
        lines.append(f"| {name} | {tab['set'][i]} | {tab['model_rms_rad'][i]:.4f} | {tab['model_max_rad'][i]:.3f} | "
                     f"{tab['baseline_rms_rad'][i]:.4f} | {tab['baseline_max_rad'][i]:.3f} | "
                     f"{tab['preset_rms_rad'][i]:.4f} | {tab['preset_max_rad'][i]:.3f} |")
    return lines + ["", "Data: `calibration.csv`, `calibration_validation.csv` (the held-out traces).", ""]


def _pooled_lines(res) -> list[str]:
    r = _pooled(res)
    h, f = r["held-out"], r["fit"]
    return [f"Pooled over the held-out logs the calibrated model's rms is {h['model']:.4f} rad, "
            f"{compare_sentence(h['model'], h['baseline'])} the linear baseline's {h['baseline']:.4f} rad and "
            f"{compare_sentence(h['model'], h['preset'])} the uncalibrated preset's {h['preset']:.4f} rad; on the "
            f"fit logs it is {f['model']:.4f} rad, {compare_sentence(f['model'], f['baseline'])} the baseline's "
            f"{f['baseline']:.4f} rad (preset {f['preset']:.4f} rad).", ""]


def _hysteresis_lines(res) -> list[str]:
    h = res.pairs
    if not h["file"].size:
        return ["No log visits the same pressures from below and from above: no hysteresis to compare.", ""]
    lines = [f"![static hysteresis]({HYSTERESIS_FIGURE.stem}.png)", "",
             "| log | set | P1, P2 (bar) | measured down - up (rad) | calibrated model (rad) | linear baseline (rad) |",
             "|---|---|---|---|---|---|"]
    for i in range(h["file"].size):
        lines.append(f"| {h['file'][i]} | {h['set'][i]} | {h['p1_bar'][i]:.1f}, {h['p2_bar'][i]:.1f} | "
                     f"{h['measured_gap_rad'][i]:.3f} | {h['model_gap_rad'][i]:.3f} | {h['baseline_gap_rad'][i]:.3f} |")
    poles = res.calibration.baseline.poles() if res.calibration.baseline is not None else np.array([])
    slowest = 1.0 / float(np.min(-poles.real)) if poles.size else float("nan")
    return lines + ["", hysteresis_sentence(h, slowest), "", "Data: `calibration_hysteresis.csv`.", ""]


def hysteresis_sentence(h: dict, slowest_s: float = float("nan")) -> str:
    """The measured, model and baseline up/down gaps (rad) of the pairs ``h`` compared, in one sentence
    (``slowest_s``: the time constant of the baseline's slowest pole, s)."""
    meas, model, base = h["measured_gap_rad"], h["model_gap_rad"], h["baseline_gap_rad"]
    lo, hi = float(np.min(meas)), float(np.max(meas))
    share = float(np.mean(model) / np.mean(meas)) if np.mean(meas) else float("nan")
    within = lo <= float(np.mean(model)) <= hi
    worst = float(np.max(np.abs(base)))
    closer = int(np.count_nonzero(np.abs(model - meas) < np.abs(base - meas)))
    below = (f"{lo / worst:.1f} times below the smallest measured gap" if 0.0 < worst < lo
             else "not below the smallest measured gap")
    slow = f" (its slowest pole's time constant is {slowest_s:.1f} s)" if np.isfinite(slowest_s) else ""
    return (f"The measured gap between the way back and the way up is {lo:.3f} to {hi:.3f} rad over {meas.size} "
            f"pairs (mean {np.mean(meas):.3f}); the calibrated model's is {np.min(model):.3f} to {np.max(model):.3f} "
            f"(mean {np.mean(model):.3f}, {100 * share:.0f} % of the measured; mean error per pair "
            f"{np.mean(np.abs(model - meas)):.3f} rad): its mean gap lies {'within' if within else 'outside'} the "
            f"measured range, so it {'reproduces' if within else 'does not reproduce'} the static hysteresis in "
            f"size, and it is nearer the measured gap than the linear baseline's on {closer} of the {meas.size} pairs. "
            f"The linear baseline's gap is {np.min(base):.3f} to {np.max(base):.3f} rad, at most {worst:.3f} in size, "
            f"{below}: a linear model's settled angle is one function of the pressures, so its gap is what it has "
            f"not settled by the plateau's end{slow}.")


def _notes_lines(c) -> list[str]:
    if not c.notes:
        return ["Every freed parameter is pinned by the data (95 % intervals within the calibration's limits, no "
                "correlation above its threshold).", ""]
    return ["What the data do not pin:", "", *(f"- {n}" for n in c.notes), ""]


def _ringing_sentence(r: dict) -> str:
    from ..experiments.calibration_data import RING_MIN_RAD, ringing_summary

    if not r["file"].size:
        return "No step between pressurised plateaus: no ringing to compare."
    m, s, b = (ringing_summary(r, k) for k in ("measured", "model", "baseline"))
    how = "less" if s["overshoot_rad"] < m["overshoot_rad"] else "more"
    freq = (f"the model at {s['frequency_hz']:.2f} Hz on {s['ringing']}" if s["ringing"]
            else f"the model on none (no first overshoot above {RING_MIN_RAD:g} rad)")
    return (f"The calibrated model rings {how} than the real arm: first overshoot {s['overshoot_rad']:.3f} rad "
            f"against the measured {m['overshoot_rad']:.3f} (the linear baseline {b['overshoot_rad']:.3f}), mean over "
            f"{m['steps']} steps; the real arm rings at {m['frequency_hz']:.2f} Hz on {m['ringing']} of them, "
            f"{freq} (experiments.joint_data.step_ringing).")


def _difference_lines(res) -> list[str]:
    text = [_ringing_sentence(res.ringing)]
    beaten = [r for r in res.held_out.logs + res.fit.logs if r["baseline"]["rms_rad"] < r["rms_rad"]]
    if beaten:
        text.append("The linear baseline predicts some logs better than the calibrated model: " + "; ".join(
            f"{r['log']} ({res.set_of(r['log'])}, {r['baseline']['rms_rad']:.4f} against {r['rms_rad']:.4f} rad)"
            for r in beaten) + ".")
    p = _pooled(res)["held-out"]
    f = _pooled(res)["fit"]
    if p["preset"] < p["model"]:
        trade = (f", while on the fit logs it lowers the error from {f['preset']:.4f} to {f['model']:.4f} rad: the "
                 "whole-log fit buys the fit logs' error with the held-out logs'" if f["model"] < f["preset"] else "")
        text.append(f"On the held-out logs the calibration does not improve on the uncalibrated preset "
                    f"({p['model']:.4f} against {p['preset']:.4f} rad){trade}; the preset's values were already "
                    "read off these logs (its static refit and the LAAS identification).")
    if res.quick:
        text.append(DOCS_QUICK_NOTE)
    return ["Honest differences:", "", *(f"- {t}" for t in text), ""]


def _verdict(res) -> Verdict:
    p, h = _pooled(res)["held-out"], res.pairs
    hyst = (f"; up/down gap {np.min(h['model_gap_rad']):.3f} to {np.max(h['model_gap_rad']):.3f} rad (baseline at "
            f"most {np.max(np.abs(h['baseline_gap_rad'])):.3f}) vs measured {np.min(h['measured_gap_rad']):.3f} to "
            f"{np.max(h['measured_gap_rad']):.3f}" if h["file"].size else "")
    ours = (f"held-out rms {p['model']:.4f} rad, {compare_sentence(p['model'], p['baseline'])} the linear "
            f"baseline's {p['baseline']:.4f} (uncalibrated preset {p['preset']:.4f})" + hyst)
    return Verdict("Calibrated twin predicts held-out logs better than a linear black box", "Section 4 (LAAS logs)",
                   "no paper data: calibrated on the LAAS logs", ours, NO_DATA,
                   "the paper has no joint data; the LAAS-CNRS elbow's open-loop logs stand in")


def figure_static_map(logs, validation, path, *, title: str = "") -> Path | None:
    """The static map of a joint's logs: the settled angle at the end of every pressure plateau against
    ``P1 - P2``, measured, simulated by the calibrated model and (where known) by the linear baseline, the
    way up and the way down marked apart; PNG at ``path`` and the plateaus as CSV beside it. None (nothing
    written) where no log is a joint's with a plateau of at least 2 s.

    Parameters
    ----------
    logs : sequence of CalibrationLog
        The logs ``validation`` simulated.
    validation : Validation
        Their traces (:func:`mckibben.analysis.calibration.validate`).
    path : path
        The PNG to write.
    title : str
        The figure's title.

    References
    ----------
    Tondu 2014, Eq. (6) and Section 4 (the sleeves' friction holds the joint short of its equilibrium).
    """
    from ..errors import DataError
    from ..experiments.calibration_data import log_arrays
    from ..experiments.joint_data import settled_points_of

    parts = []
    for lg in logs:
        tr = validation.traces.get(lg.name)
        if lg.kind != "joint" or tr is None:
            continue
        try:
            base = settled_points_of(log_arrays(lg), name=lg.name)
        except DataError:  # no plateau long enough in this log
            continue
        row = dict(base, dp_bar=base["p1_bar"] - base["p2_bar"])
        for s in ("model", "baseline"):
            row[f"{s}_rad"] = (settled_points_of(log_arrays(lg, tr[s]), name=lg.name)["theta_rad"] if s in tr
                               else np.full(base["file"].size, np.nan))
        parts.append(row)
    if not parts:
        return None
    tab = _stack(parts)
    fig = Figure(figsize=(7.5, 5.0))
    ax = fig.subplots()
    for branch, marker in (("up", "^"), ("down", "v"), ("vented", "o")):
        sel = tab["branch"] == branch
        if not np.any(sel):
            continue
        ax.scatter(tab["dp_bar"][sel], tab["theta_rad"][sel], marker=marker, color="0.2", s=28,
                   label=f"measured ({branch})")
        ax.scatter(tab["dp_bar"][sel], tab["model_rad"][sel], marker=marker, facecolors="none", edgecolors="C0",
                   s=46, label=f"calibrated model ({branch})")
        if np.any(np.isfinite(tab["baseline_rad"][sel])):
            ax.scatter(tab["dp_bar"][sel], tab["baseline_rad"][sel], marker="x", color="C1", s=24,
                       label=f"linear baseline ({branch})")
    ax.set_xlabel("P1 - P2 (bar)")
    ax.set_ylabel("settled angle (rad)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or "static map: settled angle at the end of each pressure plateau", fontsize=10)
    return _save_with_data(fig, tab, path)
