"""Matplotlib figures drawn from experiment data (no simulation here)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plot_panel", "plot_result"]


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
