"""Matplotlib figures drawn from experiment data (no simulation here)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = [
    "plot_panel",
    "plot_result",
    "plot_stability_map",
    "plot_near_bound",
    "plot_twin_steps",
    "plot_friction_fit",
    "plot_static_fit",
    "plot_run_log",
    "plot_sweep_maps",
]


def _save(fig, path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_result(result, path, *, title: str | None = None) -> Path:
    """Position, reference and activation of one run, as a PNG."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, height_ratios=(3, 1.4))
    ax1.plot(result.t, result.x * 100, label="x")
    ax1.plot(result.t, result.x_ref * 100, "k--", lw=0.8, label="x_d")
    ax1.set_ylabel("contraction (cm)")
    ax1.legend(loc="lower right")
    ax1.grid(alpha=0.3)
    ax2.plot(result.t, result.u, color="C3")
    ax2.set_ylabel("u")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    if title:
        ax1.set_title(title)
    return _save(fig, path)


def plot_panel(panel, path) -> Path:
    """One panel of Fig. 1 as a PNG."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    if panel.speed is not None:
        ax.plot(panel.speed, panel.friction_ratio)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("speed (m/s)")
        ax.set_ylabel("F_damp / F_max at u = 1")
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
        ax.axhline(xd, color="k", ls="--", lw=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("contraction x (cm)")
        ax.legend(loc="lower right", fontsize=8)
    ax.set_title(panel.title, fontsize=10)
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

    ``maps`` is a sequence of :class:`~mckibben.experiments.stability.StabilityMap`.
    """
    maps = list(maps)
    fig, axes = plt.subplots(len(maps), 2, figsize=(10, 3.6 * len(maps)), squeeze=False)
    for row, m in zip(axes, maps):
        for ax, sweep in zip(row, ("load", "xd")):
            for name in m.CURVES:
                label, style = _CURVE_STYLE[name]
                xs, ys = m.curve(sweep, name)
                if sweep == "xd":
                    xs = xs * 100
                ax.plot(xs, ys, label=label.replace("T", f"T = {m.lag:g} s") if "lag T" in label else label,
                        **style)
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_ylabel("largest stable k_I (1/(m s))")
            if sweep == "load":
                ax.set_xlabel("load ratio r_M = Mg / F_max")
                ax.set_title(f"{m.friction}: versus load, x_d = {m.x_d * 100:g} cm", fontsize=10)
            else:
                ax.set_xlabel("target x_d (cm)")
                ax.set_title(f"{m.friction}: versus target, r_M = {m.load_ratio:g}", fontsize=10)
            ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def plot_near_bound(results, path, *, x_max: float, title: str) -> Path:
    """Step responses at one gain (``results``: label -> SimulationResult), with x_max marked."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, height_ratios=(3, 1.4))
    for i, (label, res) in enumerate(results.items()):
        ax1.plot(res.t, res.x * 100, color=f"C{i}", label=label)
        ax2.plot(res.t, res.u, color=f"C{i}")
    ax1.axhline(x_max * 100, color="k", lw=1.0, label="x_max")
    first = next(iter(results.values()))
    ax1.axhline(first.x_ref[-1] * 100, color="k", ls="--", lw=0.8, label="x_d")
    return _two_rows_done(fig, ax1, ax2, path, title=title, lower="u")


def plot_twin_steps(steps, path, *, title: str) -> Path:
    """Step responses of the twin at several loads (position and muscle pressure), as a PNG."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=(3, 1.6))
    for i, ts in enumerate(steps):
        r = ts.result
        ax1.plot(r.t, r.x * 100, color=f"C{i}", label=f"{ts.load_kg:g} kg")
        ax2.plot(r.t, r.extras["p_muscle_bar"], color=f"C{i}")
    r0 = steps[0].result
    ax1.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
    return _two_rows_done(fig, ax1, ax2, path, title=title, lower="muscle pressure (bar)")


def _two_rows_done(fig, ax1, ax2, path, *, title: str, lower: str) -> Path:
    """Shared labels of the position-over-signal figures, then save."""
    ax1.set_ylabel("contraction x (cm)")
    ax1.legend(fontsize=8, loc="lower right")
    ax1.grid(alpha=0.3)
    ax1.set_title(title, fontsize=10)
    ax2.set_ylabel(lower)
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    return _save(fig, path)


def plot_friction_fit(fit, path, *, normal_force_N: float | None = None, title: str | None = None) -> Path:
    """Segment means and the fitted Eq. (6) law (as a coefficient if ``normal_force_N`` is given)."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.2))
    v = np.array([s.speed for s in fit.segments])
    f = np.array([s.force for s in fit.segments])
    sd = np.array([s.force_std for s in fit.segments])
    scale = 1.0 / normal_force_N if normal_force_N else 1.0
    vv = np.linspace(0.0, v.max() * 1.1, 200)
    ax.errorbar(v, f * scale, yerr=sd * scale, fmt="o", ms=4, capsize=2, label="constant-speed segments")
    ax.plot(vv, fit.force(vv) * scale, "-",
            label=f"Eq. (6): F_s = {fit.fs_N:.1f} N, F_k = {fit.fk_N:.1f} N, v_k = {fit.vk_mps:.3f} m/s")
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("kinetic friction coefficient" if normal_force_N else "friction force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    if title:
        ax.set_title(title, fontsize=10)
    return _save(fig, path)


def plot_static_fit(fit, columns, path) -> Path:
    """Static data by pressure with the fitted Tondu-Lopez curves."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4.2))
    p, e, f = columns["pressure_bar"], columns["contraction"], columns["force_N"]
    for i, pb in enumerate(np.unique(p)):
        sel = p == pb
        ax.plot(e[sel], f[sel], "o", ms=3, color=f"C{i % 10}", label=f"{pb:g} bar")
        ee = np.linspace(0.0, e[sel].max() * 1.05, 100)
        ax.plot(ee, fit.force(pb, ee), "-", color=f"C{i % 10}")
    ax.set_xlabel("contraction ratio")
    ax.set_ylabel("force (N)")
    ax.set_title(f"Tondu-Lopez fit: r0 = {fit.r0_m * 1e3:.2f} mm, alpha0 = {fit.alpha0_deg:.2f} deg, "
                 f"k = {fit.k:.3f}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_step_experiment(ex, path, *, closeup: bool = False) -> Path:
    """Figs. 6-8: position at every load (``closeup``: the convergence on the upper level, mm)."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    t_up, t_down, _ = ex.times
    hi = ex.step[1]
    for i, r in enumerate(ex.runs):
        res = r.result
        if closeup:
            sel = (res.t >= t_up + 0.5 * (t_down - t_up)) & (res.t <= t_down)
            ax.plot(res.t[sel], (res.x[sel] - hi) * 1e3, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
        else:
            ax.plot(res.t, res.x * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
    if closeup:
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel("x - x_d (mm)")
        lim = max(0.6, 1.2 * max(float(np.max(np.abs(r.result.x[(r.result.t >= t_up + 0.5 * (t_down - t_up))
                                                                 & (r.result.t <= t_down)] - hi))) * 1e3
                                  for r in ex.runs))
        ax.set_ylim(-lim, lim)
        ax.set_title(ex.name + ": close-up of the convergence", fontsize=10)
    else:
        r0 = ex.runs[0].result
        ax.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
        ax.set_ylabel("contraction x (cm)")
        ax.set_title(f"{ex.name}, k_I = {ex.k_i:.1f} bar/(m s) for every load", fontsize=10)
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="best")
    return _save(fig, path)


def plot_sine_experiment(ex, path, *, errors: bool = False) -> Path:
    """Figs. 9a, 10a-c: tracking (or, with ``errors``, the tracking error over the analysed periods)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    for i, r in enumerate(ex.runs):
        if errors:
            ax.plot(r.t - r.t[0], r.error * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
        else:
            ax.plot(r.result.t, r.result.x * 100, color=f"C{i % 10}", label=f"{r.load_kg:g} kg")
    if errors:
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel("tracking error x_d - x (cm)")
        ax.set_xlabel("time over the last periods (s)")
    else:
        r0 = ex.runs[0].result
        ax.plot(r0.t, r0.x_ref * 100, "k--", lw=0.8, label="x_d")
        ax.set_ylabel("contraction x (cm)")
        ax.set_xlabel("time (s)")
    ax.set_title(f"{ex.name}, k_I = {ex.k_i:.1f} bar/(m s)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="best")
    return _save(fig, path)


def plot_perturbation(run, path) -> Path:
    """Figs. 9b, 10d: tracking with the load caught and released, beside the undisturbed run."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, height_ratios=(3, 1.6))
    d, n = run.disturbed, run.nominal
    ax1.plot(d.t, d.x * 100, label="caught and released")
    ax1.plot(n.t, n.x * 100, color="0.6", lw=0.8, label="undisturbed")
    ax1.plot(d.t, d.x_ref * 100, "k--", lw=0.8, label="x_d")
    for ax in (ax1, ax2):
        ax.axvspan(*run.catch, color="C1", alpha=0.15)
    ax2.plot(d.t, run.deviation * 1e3, color="C3")
    ax2.set_ylabel("deviation (mm)")
    ax1.set_title(f"{run.preset}, {run.load_kg:g} kg: load held for "
                  f"{run.catch[1] - run.catch[0]:g} s (shaded)", fontsize=10)
    return _two_rows_done(fig, ax1, ax2, path, title=ax1.get_title(), lower="deviation (mm)")


def plot_run_log(log, path) -> Path:
    """Position, reference and commanded pressure of a rig run log."""
    c = log.columns
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, height_ratios=(3, 1.6))
    ax1.plot(c["t_s"], c["x_m"] * 100, label="x")
    ax1.plot(c["t_s"], c["x_ref_m"] * 100, "k--", lw=0.8, label="x_d")
    ax2.plot(c["t_s"], c["p_cmd_bar"], color="C3", label="command")
    if not all(map(lambda v: v != v, c["p_meas_bar"])):
        ax2.plot(c["t_s"], c["p_meas_bar"], color="C2", label="measured")
    ax2.legend(fontsize=8, loc="upper right")
    for t, msg in log.faults:
        ax1.axvline(t, color="r", lw=1.0)
        ax1.annotate(msg, (t, ax1.get_ylim()[1]), fontsize=7, color="r", va="top", rotation=90)
    end = log.end or {"stop_reason": "killed (no end line)"}
    return _two_rows_done(fig, ax1, ax2, path, title=f"{log.path.name}: {end.get('stop_reason')}",
                          lower="pressure (bar)")


_SWEEP_PANELS = (
    ("settled", "settled (fraction)", "viridis"),
    ("overshoot_pct", "overshoot (%, mean)", "magma"),
    ("t95_s", "t95 (s, mean of settled)", "cividis"),
    ("stable", "linearly stable (fraction)", "viridis"),
)


def plot_sweep_maps(cols, names, path) -> Path:
    """Heat maps (or curves, for one swept parameter) of a sweep's metrics, averaged over the rest."""
    import numpy as np

    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    xs = np.unique(cols[names[0]])
    ys = np.unique(cols[names[1]]) if len(names) > 1 else None
    for ax, (metric, label, cmap) in zip(axes.ravel(), _SWEEP_PANELS):
        v = np.asarray(cols[metric], dtype=float)
        if ys is None:
            m = [np.nanmean(v[cols[names[0]] == x]) if np.any(np.isfinite(v[cols[names[0]] == x])) else np.nan
                 for x in xs]
            ax.plot(xs, m, "o-")
            ax.set_xlabel(names[0])
            ax.set_ylabel(label)
        else:
            grid = np.full((ys.size, xs.size), np.nan)
            for i, y in enumerate(ys):
                for j, x in enumerate(xs):
                    sel = (cols[names[0]] == x) & (cols[names[1]] == y) & np.isfinite(v)
                    if np.any(sel):
                        grid[i, j] = np.mean(v[sel])
            im = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap=cmap)
            fig.colorbar(im, ax=ax)
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
        ax.set_title(label, fontsize=10)
    return _save(fig, path)
