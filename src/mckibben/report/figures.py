"""Matplotlib figures drawn from experiment data (no simulation here).

Figures are built on :class:`matplotlib.figure.Figure` and written by its own
canvas, so drawing needs neither pyplot nor a GUI backend: importing or
using this module leaves the user's backend and ``rcParams`` as they were.

Every figure that reproduces one of the paper's is named after it
(:data:`PAPER_FIGURES`): its file stem, its title and its number agree,
and the data drawn are written beside the PNG as a CSV of the same stem,
with the unit in every column name.

References
----------
Tondu 2014, Figs. 1, 4, 6-10.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._io import output_file, write_csv
from ..errors import ParameterError

__all__ = [
    "PaperFigure",
    "PAPER_FIGURES",
    "paper_figure",
    "plot_panel",
    "plot_result",
    "plot_stability_map",
    "plot_near_bound",
    "plot_twin_steps",
    "plot_friction_fit",
    "plot_static_fit",
    "plot_step_experiment",
    "plot_sine_experiment",
    "plot_sine_errors",
    "plot_perturbation",
    "plot_run_log",
    "plot_sweep_maps",
    "sweep_figures",
]


@dataclass(frozen=True)
class PaperFigure:
    """A figure the report writes, and the paper's figure it reproduces.

    Attributes
    ----------
    stem : str
        File stem of the PNG and its CSV (``"fig6b"``).
    number : str
        The paper's number (``"Fig. 6b"``); ``""`` where the paper has no such figure.
    shows : str
        What the figure shows, after the paper's caption.
    paper_says : str
        The paper's number or claim that the figure is read for (``""``: none).
    """

    stem: str
    number: str
    shows: str
    paper_says: str = ""

    @property
    def title(self) -> str:
        """The figure's title: the paper's number first, or a note that it has none."""
        if self.number:
            return f"{self.number}: {self.shows}"
        return f"{self.shows} (not a figure of the paper)"


_ACCURACY_RAYON = "paper: mean absolute accuracy about 0.5 mm, independent of load and step"
_PERTURBATION = "paper: the perturbation is rejected and the loop stays stable; best damped on rayon"

PAPER_FIGURES = (
    PaperFigure("fig1a", "Fig. 1a", "7 cm step, viscous friction: effect of k_I (r_M = 0.1)"),
    PaperFigure("fig1b", "Fig. 1b", "7 cm step, viscous friction: effect of the load (k_I = 10 1/(m s))"),
    PaperFigure("fig1c", "Fig. 1c", "kinetic friction law inspired by textile physics (u = 1)"),
    PaperFigure("fig1d", "Fig. 1d", "7 cm step, textile friction (k_I = 10 1/(m s))\n"
                "(the paper's Matlab run did not fully converge)"),
    PaperFigure("fig4a", "Fig. 4a", "kinetic friction of the rayon sleeve sliding over itself",
                "paper: F_k/F_s about 3.7, v_k a little above 0.1 m/s"),
    PaperFigure("fig6a", "Fig. 6a", "rayon muscle, long step 2 -> 9 cm",
                "paper: t95 from about 1 s (weak load) to about 2 s (high load), quasi-no overshoot"),
    PaperFigure("fig6b", "Fig. 6b", "rayon, long step: close-up of the convergence", _ACCURACY_RAYON),
    PaperFigure("fig6c", "Fig. 6c", "rayon muscle, short step 4 -> 7 cm",
                "paper: t95 from about 1 s (weak load) to about 2 s (high load), quasi-no overshoot"),
    PaperFigure("fig6d", "Fig. 6d", "rayon, short step: close-up of the convergence", _ACCURACY_RAYON),
    PaperFigure("fig7a", "Fig. 7a", "plastic muscle, step 1 -> 5 cm", "paper: response time about 1 s"),
    PaperFigure("fig7b", "Fig. 7b", "plastic: close-up of the convergence",
                "paper: no accuracy stated for the plastic muscle"),
    PaperFigure("fig8a", "Fig. 8a", "metal muscle, step 1 -> 5 cm", "paper: response time about 1 s"),
    PaperFigure("fig8b", "Fig. 8b", "metal: close-up of the convergence", "paper: an accuracy of 0.1 mm"),
    PaperFigure("fig9a", "Fig. 9a", "rayon muscle, sinus tracking at 0.1 Hz",
                "paper: largest error a little under 1 cm, at the changes of direction, load-independent"),
    PaperFigure("fig9b", "Fig. 9b", "rayon muscle, manual perturbation during tracking", _PERTURBATION),
    PaperFigure("fig10a", "Fig. 10a", "plastic muscle, sinus tracking at 0.2 Hz, 1 kg"),
    PaperFigure("fig10b", "Fig. 10b", "metal muscle, sinus tracking at 0.2 Hz, 1 kg"),
    PaperFigure("fig10c", "Fig. 10c", "tracking errors for 0.5, 1 and 2 kg",
                "paper: error in [-0.7, +0.4] cm (plastic) and [-0.4, +0.3] cm (metal), sign convention "
                "not stated; ours is x_d - x"),
    PaperFigure("fig10d", "Fig. 10d", "metal muscle, manual perturbation during tracking", _PERTURBATION),
    PaperFigure("perturbation_plastic", "", "plastic muscle, manual perturbation during tracking",
                "paper: not shown for the plastic muscle, 'but similar results were obtained'"),
    PaperFigure("stability_map", "", "Section 2.3: largest stable k_I versus load and target"),
    PaperFigure("stability_near_363", "", "Section 2.3: step responses at the paper's bound"),
    PaperFigure("twin_rayon_steps", "", "Section 3 twin, rayon: one gain for every load"),
    PaperFigure("twin_metal_steps", "", "Section 3 twin, metal: one gain for every load"),
    PaperFigure("joint_steps", "", "Antagonistic joint twin: steps under load"),
    PaperFigure("joint_sines", "", "Antagonistic joint twin: sinusoid tracking"),
    PaperFigure("joint_perturbation", "", "Antagonistic joint twin: torque caught and released"),
    PaperFigure("joint_stiffness", "", "Antagonistic joint twin: stiffness against P0"),
    PaperFigure("joint_stability_map", "", "Antagonistic joint: largest stable k_I over P0 and load"),
)
"""Every figure ``mckibben reproduce`` writes, in the paper's numbering (Tondu 2014, Figs. 1-10).

The paper's text calls the error comparison "Figure 10b"; its caption numbers it (c), which we follow."""

_BY_STEM = {f.stem: f for f in PAPER_FIGURES}


def paper_figure(stem: str) -> PaperFigure:
    """The entry of :data:`PAPER_FIGURES` with this file stem.

    Parameters
    ----------
    stem : str
        A file stem, e.g. ``"fig6b"`` (Tondu 2014, Fig. 6b).

    Returns
    -------
    PaperFigure

    Raises
    ------
    ParameterError
        If no figure of the report has this stem.
    """
    try:
        return _BY_STEM[stem]
    except KeyError:
        raise ParameterError(f"`stem` must be one of {', '.join(_BY_STEM)}; got {stem!r}") from None


def _figure_of(path) -> PaperFigure:
    """The figure a PNG path names: its stem must be one of :data:`PAPER_FIGURES`."""
    stem = Path(path).stem
    if stem not in _BY_STEM:
        raise ParameterError(
            f"`path` must name a figure of the report, its stem one of {', '.join(_BY_STEM)}; got {str(path)!r}"
        )
    return _BY_STEM[stem]


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize, sharex: bool = False, squeeze: bool = True,
              height_ratios=None):
    """A new figure and its axes, like ``pyplot.subplots`` but outside pyplot (no backend involved)."""
    fig = Figure(figsize=figsize)
    gridspec_kw = {"height_ratios": height_ratios} if height_ratios is not None else None
    return fig, fig.subplots(nrows, ncols, sharex=sharex, squeeze=squeeze, gridspec_kw=gridspec_kw)


def _note(fig, text: str) -> None:
    """The paper's number or claim, written under the axes."""
    if text:
        fig.text(0.01, 0.005, text, fontsize=7.5, style="italic", va="bottom", ha="left")


def _legend_outside(ax) -> None:
    """A legend right of the axes: it never hides a curve."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _save_with_data(fig, columns: dict, path) -> Path:
    """Write the figure as PNG at ``path`` and the data drawn beside it as CSV (same stem); return the PNG's path."""
    p = Path(path)
    write_csv(columns, p.with_suffix(".csv"))
    return _save(fig, p.with_suffix(".png"))


def _stack(parts: list[dict]) -> dict:
    """Concatenate tables (dicts of equal-length columns with the same names) row-wise."""
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}


def _save(fig, path) -> Path:
    """Write ``fig`` to ``path`` in the format its suffix names (matplotlib would append ``.png`` to a path
    without one, and raise a bare ValueError for a suffix it cannot write)."""
    formats = fig.canvas.get_supported_filetypes()
    p = Path(path)
    if str(path) and not p.is_dir() and p.suffix[1:].lower() not in formats:  # before any folder is created
        raise ParameterError(
            f"`path` must end in a figure format ({', '.join('.' + f for f in sorted(formats))}); got {str(path)!r}"
        )
    path = output_file(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def plot_result(result, path, *, title: str | None = None) -> Path:
    """Position, reference and activation of one run, as a PNG.

    Parameters
    ----------
    result : SimulationResult
        ``t`` in s, ``x`` and ``x_ref`` in m (drawn in cm), ``u`` in [0, 1].
    path : path-like
        The PNG to write.
    title : str, optional
    """
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7, 5), sharex=True, height_ratios=(3, 1.4))
    ax1.plot(result.t, result.x * 100, label="x")
    ax1.plot(result.t, result.x_ref * 100, "k--", lw=0.8, label="x_d")
    ax1.set_ylabel("contraction (cm)")
    ax1.legend(loc="lower right")
    ax1.grid(alpha=0.3)
    ax2.plot(result.t, result.u, color="C3")
    ax2.set_ylabel("activation u (-)")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    if title:
        ax1.set_title(title)
    return _save(fig, path)


def plot_panel(panel, path) -> Path:
    """One panel of Fig. 1 as a PNG, titled in the paper's numbering (Tondu 2014, Fig. 1a-d).

    Parameters
    ----------
    panel : Figure1Panel
        Curves (``t`` in s, ``x`` in m, drawn in cm) or, for Fig. 1c, the
        friction law over speed (m/s).
    path : path-like
        The PNG to write (the caller writes the CSV).
    """
    fig, ax = _subplots(figsize=(7, 4.2))
    if panel.speed is not None:
        ax.plot(panel.speed, panel.friction_ratio)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("speed (m/s)")
        ax.set_ylabel("F_damp / F_max at u = 1 (-)")
        ex = panel.extra
        ax.annotate(
            f"F_s/F_max = {ex['static_ratio']:g}, F_k/F_max = {ex['kinetic_ratio']:g}, "
            f"v_k = {ex['vk']:g} m/s",
            (0.02, 0.95), xycoords="axes fraction", va="top",
        )
    else:
        for c in panel.curves:
            ax.plot(c.result.t, c.result.x * 100, label=c.label)
        xd = panel.curves[0].result.x_ref[-1] * 100
        ax.axhline(xd, color="k", ls="--", lw=0.8, label="x_d")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("contraction x (cm)")
        ax.legend(loc="lower right", fontsize=8)
    title = paper_figure(panel.name).title if panel.name in _BY_STEM else panel.title
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return _save(fig, path)


_CURVE_STYLE = {
    "ki_paper": ("paper: Eq. (17) / (21)", dict(color="k", ls="-", lw=1.2)),
    "ki_linear_no_lag": ("exact linear, T = 0", dict(color="C0", ls="--", lw=1.2)),
    "ki_linear": ("exact linear, lag T", dict(color="C0", ls="-", marker="o", ms=3)),
    "ki_simulated": ("simulated (settles), lag T", dict(color="C3", ls="-", marker="s", ms=3)),
}


def plot_stability_map(maps, path) -> Path:
    """Gain bounds vs r_M and vs x_d, one row per damping law, log scale, as a PNG.

    Parameters
    ----------
    maps : sequence of StabilityMap
        Bounds in 1/(m s), ``x_d`` in m (drawn in cm).
    path : path-like
        The PNG to write (the caller writes the CSV).

    References
    ----------
    Tondu 2014, Eqs. (17), (21).
    """
    maps = list(maps)
    fig, axes = _subplots(len(maps), 2, figsize=(10, 3.6 * len(maps)), squeeze=False)
    for row, m in zip(axes, maps):
        eq = "(17)" if m.friction == "viscous" else "(21)"
        for ax, sweep in zip(row, ("load", "xd")):
            for name in m.CURVES:
                label, style = _CURVE_STYLE[name]
                xs, ys = m.curve(sweep, name)
                if sweep == "xd":
                    xs = xs * 100
                label = label.replace("(17) / (21)", eq).replace("lag T", f"lag T = {m.lag:g} s")
                ax.plot(xs, ys, label=label, **style)
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_ylabel("largest stable k_I (1/(m s))")
            if sweep == "load":
                ax.set_xlabel("load ratio r_M = Mg / F_max (-)")
                ax.set_title(f"{m.friction}: versus load, x_d = {m.x_d * 100:g} cm", fontsize=10)
            else:
                ax.set_xlabel("target x_d (cm)")
                ax.set_title(f"{m.friction}: versus target, r_M = {m.load_ratio:g}", fontsize=10)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(paper_figure("stability_map").title, fontsize=11)
    return _save(fig, path)


def plot_near_bound(results, path, *, x_max: float, detail: str) -> Path:
    """Step responses at one gain, with x_max marked; PNG and CSV (stem ``stability_near_363``).

    Parameters
    ----------
    results : dict
        Label -> SimulationResult (``t`` in s, ``x`` in m, ``u`` in [0, 1]).
    path : path-like
        The PNG; its stem must be in :data:`PAPER_FIGURES`.
    x_max : float
        Maximum contraction, m.
    detail : str
        Appended to the title (the gain, the load).

    References
    ----------
    Tondu 2014, Section 2.3, Eq. (17).
    """
    pf = _figure_of(path)
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7.5, 5), sharex=True, height_ratios=(3, 1.4))
    parts = []
    for i, (label, res) in enumerate(results.items()):
        ax1.plot(res.t, res.x * 100, color=f"C{i}", label=label)
        ax2.plot(res.t, res.u, color=f"C{i}")
        parts.append({"curve": [label] * res.t.size, "t_s": res.t, "x_m": res.x, "x_d_m": res.x_ref, "u": res.u})
    ax1.axhline(x_max * 100, color="k", lw=1.0, label="x_max")
    first = next(iter(results.values()))
    ax1.axhline(first.x_ref[-1] * 100, color="k", ls="--", lw=0.8, label="x_d")
    _two_rows(ax1, ax2, title=f"{pf.title}\n{detail}", lower="activation u (-)")
    return _save_with_data(fig, _stack(parts), path)


def plot_twin_steps(steps, path, *, detail: str) -> Path:
    """Step responses of the twin at several loads (position, muscle pressure); PNG and CSV.

    Parameters
    ----------
    steps : sequence of TwinStep
        ``load_kg`` in kg; results with ``t`` in s, ``x`` in m and the
        ``p_muscle_bar`` extra in bar.
    path : path-like
        The PNG; its stem must be in :data:`PAPER_FIGURES`.
    detail : str
        Appended to the title (step, gain).
    """
    pf = _figure_of(path)
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7.5, 5.5), sharex=True, height_ratios=(3, 1.6))
    parts = []
    for i, ts in enumerate(steps):
        r = ts.result
        ax1.plot(r.t, r.x * 100, color=f"C{i}", label=f"{ts.load_kg:g} kg")
        ax2.plot(r.t, r.extras["p_muscle_bar"], color=f"C{i}")
        parts.append({"load_kg": np.full(r.t.size, ts.load_kg), "t_s": r.t, "x_m": r.x, "x_d_m": r.x_ref,
                      "p_muscle_bar": r.extras["p_muscle_bar"]})
    r0 = steps[0].result
    ax1.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
    _two_rows(ax1, ax2, title=f"{pf.title}\n{detail}", lower="muscle pressure (bar)")
    return _save_with_data(fig, _stack(parts), path)


def _two_rows(ax1, ax2, *, title: str, lower: str) -> None:
    """Shared labels of the position-over-signal figures, the legend right of the plot."""
    ax1.set_ylabel("contraction x (cm)")
    _legend_outside(ax1)
    ax1.grid(alpha=0.3)
    ax1.set_title(title, fontsize=10)
    ax2.set_ylabel(lower)
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)


def plot_friction_fit(fit, path, *, normal_force_N: float | None = None, title: str | None = None,
                      data_csv: bool = False) -> Path:
    """Segment means and the fitted Eq. (6) law (as a coefficient if ``normal_force_N`` is given).

    Parameters
    ----------
    fit : FrictionFit
        Forces in N, speeds in m/s.
    path : path-like
        The PNG to write.
    normal_force_N : float, optional
        Normal force, N: draw the friction coefficient instead of the force.
    title : str, optional
    data_csv : bool
        Also write the segments and the fitted law at their speeds as a CSV beside the PNG.

    References
    ----------
    Tondu 2014, Eq. (6), Fig. 4a.
    """
    fig, ax = _subplots(figsize=(7, 4.2))
    v = np.array([s.speed for s in fit.segments])
    f = np.array([s.force for s in fit.segments])
    sd = np.array([s.force_std for s in fit.segments])
    scale = 1.0 / normal_force_N if normal_force_N else 1.0
    vv = np.linspace(0.0, v.max() * 1.1, 200)
    ax.errorbar(v, f * scale, yerr=sd * scale, fmt="o", ms=4, capsize=2, label="constant-speed segments")
    ax.plot(vv, fit.force(vv) * scale, "-",
            label=f"Eq. (6): F_s = {fit.fs_N:.1f} N, F_k = {fit.fk_N:.1f} N, v_k = {fit.vk_mps:.3f} m/s")
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("kinetic friction coefficient (-)" if normal_force_N else "friction force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    if title:
        ax.set_title(title, fontsize=10)
    if data_csv:
        cols = {"speed_mps": v, "friction_force_N": f, "friction_force_std_N": sd, "fitted_force_N": fit.force(v)}
        if normal_force_N:
            cols["friction_coefficient"] = f * scale
            cols["fitted_coefficient"] = fit.force(v) * scale
        write_csv(cols, Path(path).with_suffix(".csv"))
    return _save(fig, path)


def plot_static_fit(fit, columns, path) -> Path:
    """Static data by pressure with the fitted Tondu-Lopez curves."""
    fig, ax = _subplots(figsize=(7, 4.2))
    p, e, f = columns["pressure_bar"], columns["contraction"], columns["force_N"]
    for i, pb in enumerate(np.unique(p)):
        sel = p == pb
        ax.plot(e[sel], f[sel], "o", ms=3, color=f"C{i % 10}", label=f"{pb:g} bar")
        ee = np.linspace(0.0, e[sel].max() * 1.05, 100)
        ax.plot(ee, fit.force(pb, ee), "-", color=f"C{i % 10}")
    ax.set_xlabel("contraction ratio (-)")
    ax.set_ylabel("force (N)")
    ax.set_title(f"Tondu-Lopez fit: r0 = {fit.r0_m * 1e3:.2f} mm, alpha0 = {fit.alpha0_deg:.2f} deg, "
                 f"k = {fit.k:.3f}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_step_experiment(ex, path, *, closeup: bool = False) -> Path:
    """Figs. 6-8: position at every load, or (``closeup``) the convergence on the upper level; PNG and CSV.

    The close-up's axis is scaled to the data, in mm or, for errors under
    0.1 mm, in µm; the paper's accuracy is written under the axes.

    Parameters
    ----------
    ex : StepExperiment
        Step levels in m, ``times`` in s, runs with ``load_kg`` in kg.
    path : path-like
        The PNG; its stem (``fig6a`` ... ``fig8b``) must be in :data:`PAPER_FIGURES`.
    closeup : bool
        Draw ``x - x_d`` over the second half of the upper level.

    References
    ----------
    Tondu 2014, Figs. 6-8.
    """
    pf = _figure_of(path)
    fig, ax = _subplots(figsize=(8, 4.4))
    if closeup:
        cols = _draw_closeup(ax, ex)
        _note(fig, _closeup_note(pf, ex))
    else:
        parts = []
        for i, r in enumerate(ex.runs):
            res = r.result
            ax.plot(res.t, res.x * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
            parts.append({"load_kg": np.full(res.t.size, r.load_kg), "t_s": res.t, "x_m": res.x, "x_d_m": res.x_ref})
        r0 = ex.runs[0].result
        ax.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
        ax.set_ylabel("contraction x (cm)")
        cols = _stack(parts)
        _note(fig, pf.paper_says)
    ax.set_title(f"{pf.title}\nk_I = {ex.k_i:.1f} bar/(m s) for every load (twin)", fontsize=10)
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    _legend_outside(ax)
    return _save_with_data(fig, cols, path)


def _closeup_window(ex):
    """Mask of the second half of the upper level, per run."""
    t_up, t_down, _ = ex.times
    return [(r.result.t >= t_up + 0.5 * (t_down - t_up)) & (r.result.t < t_down) for r in ex.runs]


def _error_unit(largest_m: float) -> tuple[float, str]:
    """Scale and unit that show an error of ``largest_m`` metres: µm below 0.1 mm, else mm."""
    return (1e6, "µm") if largest_m < 1e-4 else (1e3, "mm")


def _draw_closeup(ax, ex) -> dict:
    hi = ex.step[1]
    sels = _closeup_window(ex)
    largest = max(float(np.max(np.abs(r.result.x[s] - hi))) for r, s in zip(ex.runs, sels))
    scale, unit = _error_unit(largest)
    parts = []
    for i, (r, sel) in enumerate(zip(ex.runs, sels)):
        t, e = r.result.t[sel], r.result.x[sel] - hi
        ax.plot(t, e * scale, color=f"C{i % 10}",
                label=f"{r.load_kg:g} kg (mean |e| last 1 s: {r.accuracy_m * scale:.3g} {unit})")
        parts.append({"load_kg": np.full(t.size, r.load_kg), "t_s": t, "error_m": e})
    ax.axhline(0.0, color="k", lw=0.8)
    lim = max(1.15 * largest, 1e-7) * scale
    ax.set_ylim(-lim, lim)
    ax.set_ylabel(f"error e = x - x_d ({unit})")
    return _stack(parts)


def _closeup_note(pf: PaperFigure, ex) -> str:
    acc = [r.accuracy_m for r in ex.runs]
    scale, unit = _error_unit(max(acc))
    ours = f"ours (twin): mean |x - x_d| over the last second {min(acc) * scale:.3g} to {max(acc) * scale:.3g} {unit}"
    return f"{pf.paper_says}; {ours}" if pf.paper_says else ours


def plot_sine_experiment(ex, path, *, load_kg: float | None = None) -> Path:
    """Figs. 9a, 10a-b: tracking of the sinusoid at every load (or at ``load_kg`` only); PNG and CSV.

    Parameters
    ----------
    ex : SineExperiment
        Results with ``t`` in s and ``x``, ``x_ref`` in m (drawn in cm); ``k_i`` in bar/(m s).
    path : path-like
        The PNG; its stem must be in :data:`PAPER_FIGURES`.
    load_kg : float, optional
        Draw only the run at this load, kg (the paper's Figs. 10a-b show 1 kg).

    References
    ----------
    Tondu 2014, Figs. 9a, 10a, 10b.
    """
    pf = _figure_of(path)
    runs = [r for r in ex.runs if load_kg is None or r.load_kg == load_kg]
    if not runs:
        loads = ", ".join(f"{r.load_kg:g}" for r in ex.runs)
        raise ParameterError(f"`load_kg` must be one of the experiment's loads ({loads}) kg; got {load_kg:g}")
    fig, ax = _subplots(figsize=(8, 4.4))
    parts = []
    for i, r in enumerate(runs):
        res = r.result
        ax.plot(res.t, res.x * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
        parts.append({"load_kg": np.full(res.t.size, r.load_kg), "t_s": res.t, "x_m": res.x, "x_d_m": res.x_ref})
    r0 = runs[0].result
    ax.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
    ax.set_ylabel("contraction x (cm)")
    ax.set_xlabel("time (s)")
    ax.set_title(f"{pf.title}\nk_I = {ex.k_i:.1f} bar/(m s) (twin)", fontsize=10)
    ax.grid(alpha=0.3)
    _legend_outside(ax)
    _note(fig, pf.paper_says)
    return _save_with_data(fig, _stack(parts), path)


_PAPER_ERROR_RANGE_M = {"plastic": (-0.007, 0.004), "metal": (-0.004, 0.003)}
"""Tracking-error ranges read in the paper at 0.2 Hz, m (Tondu 2014, Section 3.2, Fig. 10c)."""


def plot_sine_errors(experiments, path) -> Path:
    """Fig. 10c: tracking error ``x_d - x`` over the analysed periods, one panel per muscle; PNG and CSV.

    Parameters
    ----------
    experiments : sequence of SineExperiment
        Errors in m (drawn in cm), times in s.
    path : path-like
        The PNG; its stem must be in :data:`PAPER_FIGURES`.

    References
    ----------
    Tondu 2014, Fig. 10c.
    """
    pf = _figure_of(path)
    experiments = list(experiments)
    fig, axes = _subplots(1, len(experiments), figsize=(5.2 * len(experiments) + 1.5, 4.4), squeeze=False)
    parts = []
    for ax, ex in zip(axes[0], experiments):
        for i, r in enumerate(ex.runs):
            ax.plot(r.t - r.t[0], r.error * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
            parts.append({"muscle": [ex.preset] * r.t.size, "load_kg": np.full(r.t.size, r.load_kg),
                          "t_s": r.t - r.t[0], "error_m": r.error})
        ax.axhline(0.0, color="k", lw=0.8)
        paper = _PAPER_ERROR_RANGE_M.get(ex.preset)
        if paper is not None:
            for j, level in enumerate(paper):
                ax.axhline(level * 100, color="k", ls=":", lw=1.0, label="paper's range" if j == 0 else None)
        ax.set_title(f"{ex.preset}, k_I = {ex.k_i:.1f} bar/(m s)", fontsize=9)
        ax.set_xlabel("time over the last two periods (s)")
        ax.set_ylabel("tracking error x_d - x (cm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(pf.title, fontsize=10)
    _note(fig, pf.paper_says)
    return _save_with_data(fig, _stack(parts), path)


def plot_perturbation(run, path) -> Path:
    """Figs. 9b, 10d: tracking with the load caught and released, beside the undisturbed run; PNG and CSV.

    Parameters
    ----------
    run : PerturbationRun
        Results with ``t`` in s, ``x`` in m (drawn in cm, the deviation in mm); ``catch`` in s.
    path : path-like
        The PNG; its stem must be in :data:`PAPER_FIGURES`.

    References
    ----------
    Tondu 2014, Figs. 9b, 10d.
    """
    pf = _figure_of(path)
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(8, 5.4), sharex=True, height_ratios=(3, 1.6))
    d, n = run.disturbed, run.nominal
    ax1.plot(d.t, d.x * 100, label="caught and released")
    ax1.plot(n.t, n.x * 100, color="0.6", lw=0.8, label="undisturbed")
    ax1.plot(d.t, d.x_ref * 100, "k--", lw=0.8, label="x_d")
    for ax in (ax1, ax2):
        ax.axvspan(*run.catch, color="C1", alpha=0.15, label="load held" if ax is ax1 else None)
    ax2.plot(d.t, run.deviation * 1e3, color="C3")
    held = (d.t >= run.catch[0]) & (d.t < run.catch[1])
    detail = (f"{run.preset}, {run.load_kg:g} kg: load held for {run.catch[1] - run.catch[0]:g} s (shaded), "
              "twin")
    _two_rows(ax1, ax2, title=f"{pf.title}\n{detail}", lower="deviation from\nundisturbed (mm)")
    _note(fig, pf.paper_says)
    cols = {"t_s": d.t, "x_m": d.x, "x_undisturbed_m": n.x, "x_d_m": d.x_ref, "deviation_m": run.deviation,
            "load_held": held.astype(int)}
    return _save_with_data(fig, cols, path)


def plot_run_log(log, path) -> Path:
    """Position (or a joint's angle), reference and commanded pressure(s) of a rig run log."""
    c = log.columns
    fig, (ax1, ax2) = _subplots(2, 1, figsize=(7.5, 5.2), sharex=True, height_ratios=(3, 1.6))
    if "x_rad" in c:  # a joint rig's log: the angle, and both muscles' pressures
        ax1.plot(c["t_s"], c["x_rad"], label="theta")
        ax1.plot(c["t_s"], c["x_ref_rad"], "k--", lw=0.8, label="theta_d")
        pressures = (("p1_cmd_bar", "C3", "command 1"), ("p2_cmd_bar", "C0", "command 2"),
                     ("p1_meas_bar", "C1", "measured 1"), ("p2_meas_bar", "C2", "measured 2"))
    else:
        ax1.plot(c["t_s"], c["x_m"] * 100, label="x")
        ax1.plot(c["t_s"], c["x_ref_m"] * 100, "k--", lw=0.8, label="x_d")
        pressures = (("p_cmd_bar", "C3", "command"), ("p_meas_bar", "C2", "measured"))
    for col, color, label in pressures:
        if not np.all(np.isnan(c[col])):
            ax2.plot(c["t_s"], c[col], color=color, label=label)
    ax2.legend(fontsize=8, loc="upper right")
    for t, msg in log.faults:
        ax1.axvline(t, color="r", lw=1.0)
        ax1.annotate(msg, (t, ax1.get_ylim()[1]), fontsize=7, color="r", va="top", rotation=90)
    end = log.end or {"stop_reason": "killed (no end line)"}
    _two_rows(ax1, ax2, title=f"{log.path.name}: {end.get('stop_reason')}", lower="pressure (bar)")
    if "x_rad" in c:
        ax1.set_ylabel("angle (rad)")
    ax1.legend(fontsize=8, loc="lower right")  # replaces the outside legend: a log plot has two lines
    return _save(fig, path)


_SWEEP_PANELS = (
    ("settled", "settled (fraction of runs)", "viridis"),
    ("overshoot_pct", "overshoot (% of the step, mean)", "magma"),
    ("t95_s", "t95 (s, mean of settled runs)", "cividis"),
    ("stable", "linearly stable (fraction of runs)", "viridis"),
)

_SWEEP_AXIS = {
    "ki": "k_I (1/(m s))",
    "lag": "lag T (s)",
    "period": "controller period (s)",
    "xd": "target x_d (m)",
    "xmax": "x_max (m)",
    "load-ratio": "load ratio r_M = Mg / F_max (-)",
    "mass-ratio": "mass ratio r_m = mg / F_max (-)",
    "viscous-ratio": "f_v / F_max (s/m)",
    "fs-ratio": "F_s / F_max (-)",
    "fk-ratio": "F_k / F_max (-)",
    "vk": "v_k (m/s)",
    "load-kg": "load (kg)",
}
"""Axis label, with its unit, of every sweep parameter (the ``mckibben sweep`` flag names)."""


def _sweep_label(name: str, plant: str) -> str:
    if name == "ki" and plant == "twin":
        return "k_I (bar/(m s))"
    return _SWEEP_AXIS.get(name, name)


def plot_sweep_maps(cols, names, path, *, plant: str = "phenomenological", averaged_over=()) -> Path:
    """A sweep's metrics over one swept parameter (curves) or two (heat maps), averaged over the rest.

    Parameters
    ----------
    cols : dict
        The sweep's table: parameter and metric name -> array (one row per run).
    names : sequence of str
        One or two swept parameters (``mckibben sweep`` names: ``ki``, ``load-ratio`` ...).
    path : path-like
        The PNG to write.
    plant : {"phenomenological", "twin"}
        Sets the unit of ``ki`` (1/(m s) or bar/(m s)).
    averaged_over : sequence of str
        The other varying parameters, named in the title.
    """
    names = list(names)
    if not 1 <= len(names) <= 2:
        raise ParameterError(f"`names` must hold one or two swept parameters; got {len(names)}")
    fig, axes = _subplots(2, 2, figsize=(10.5, 7.5))
    for ax, (metric, label, cmap) in zip(axes.ravel(), _SWEEP_PANELS):
        v = np.asarray(cols[metric], dtype=float)
        gaps = False
        if not np.any(np.isfinite(v)):
            ax.text(0.5, 0.5, f"{metric}: not computed for this plant", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
        elif len(names) == 1:
            gaps = _sweep_curve(ax, cols, names[0], v, label, plant)
        else:
            gaps = _sweep_heatmap(fig, ax, cols, names, v, label, cmap, plant)
        ax.set_title(label + ("\n(left blank where no run gives a value)" if gaps else ""), fontsize=10)
    n = np.asarray(cols[names[0]]).size
    rest = f", means over {', '.join(averaged_over)}" if averaged_over else ""
    fig.suptitle(f"sweep of {n} runs over {' and '.join(names)}{rest}", fontsize=11)
    return _save(fig, path)


def _sweep_curve(ax, cols, name, v, label, plant) -> bool:
    p = np.asarray(cols[name], dtype=float)
    xs = np.unique(p)
    means = [np.nanmean(v[p == x]) if np.any(np.isfinite(v[p == x])) else np.nan for x in xs]
    ax.plot(xs, means, "o-")
    pad = 0.05 * (xs[-1] - xs[0]) or 0.5 * abs(xs[0]) or 1.0
    ax.set_xlim(xs[0] - pad, xs[-1] + pad)  # the same span on every panel, even where values are missing
    ax.set_xlabel(_sweep_label(name, plant))
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    return bool(np.any(np.isnan(means)))


def _sweep_heatmap(fig, ax, cols, names, v, label, cmap, plant) -> bool:
    px, py = (np.asarray(cols[n], dtype=float) for n in names)
    xs, ys = np.unique(px), np.unique(py)
    grid = np.full((ys.size, xs.size), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            sel = (px == x) & (py == y) & np.isfinite(v)
            if np.any(sel):
                grid[i, j] = np.mean(v[sel])
    im = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap=cmap)
    fig.colorbar(im, ax=ax, label=label)
    ax.set_xlabel(_sweep_label(names[0], plant))
    ax.set_ylabel(_sweep_label(names[1], plant))
    return bool(np.any(np.isnan(grid)))


def sweep_figures(table, spec, out_dir) -> list[Path]:
    """``heatmaps.png`` of a sweep in ``out_dir``: over the first two grid parameters that vary.

    A grid of one value is not an axis; with one varying parameter the
    metrics are drawn as curves. Without any (random parameters only),
    nothing is drawn.

    Parameters
    ----------
    table : dict
        ``SweepResult.table``.
    spec : SweepSpec
        The sweep (its ``grids`` and ``plant``).
    out_dir : path-like

    Returns
    -------
    list of Path
        The files written.
    """
    varying = [n for n, vals in spec.grids.items() if np.unique(np.asarray(vals, dtype=float)).size > 1]
    if not varying:
        return []
    rest = varying[2:] + [f"random {n}" for n in spec.dists]
    return [plot_sweep_maps(table, varying[:2], Path(out_dir) / "heatmaps.png", plant=spec.plant,
                            averaged_over=rest)]
