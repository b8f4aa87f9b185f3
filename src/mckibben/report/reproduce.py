"""``mckibben reproduce``: every figure built so far, as PNG + CSV, and report.md."""

from __future__ import annotations

import csv
import time
from pathlib import Path

from tqdm import tqdm

from ..experiments import fig1
from .figures import plot_panel

__all__ = ["reproduce"]


def _fmt(v, unit_scale=1.0, digits=3):
    if v is None:
        return "not settled"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v * unit_scale:.{digits}f}"


def _write_panel_csv(panel, path: Path) -> None:
    with path.open("w", newline="") as fh:
        wr = csv.writer(fh)
        if panel.speed is not None:
            wr.writerow(["speed_mps", "friction_over_fmax"])
            for v, f in zip(panel.speed, panel.friction_ratio):
                wr.writerow([f"{v:.6g}", f"{f:.6g}"])
            return
        wr.writerow(["t_s"] + [f"x_m[{c.label}]" for c in panel.curves])
        t = panel.curves[0].result.t
        for i in range(t.size):
            wr.writerow([f"{t[i]:.6g}"] + [f"{c.result.x[i]:.9g}" for c in panel.curves])


def _metrics_table(panel) -> list[str]:
    lines = [
        "| curve | final x (cm) | overshoot (%) | t95 (s) | steady-state error (mm) | "
        "saturated | limit contact | stick-slip transitions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in panel.curves:
        m = c.metrics
        lines.append(
            f"| {c.label} | {m.final_x_m * 100:.3f} | {m.overshoot_pct:.2f} | {_fmt(m.t95_s)} | "
            f"{m.steady_state_error_m * 1e3:.3f} | {_fmt(m.saturated)} | {_fmt(m.limit_contact)} | "
            f"{m.stick_slip_transitions} |"
        )
    return lines


def reproduce(out_dir, *, progress: bool = True) -> Path:
    """Compute every reproduced figure into ``out_dir``; returns the path of ``report.md``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    jobs = [
        ("fig1a", fig1.fig1a),
        ("fig1b", fig1.fig1b),
        ("fig1c", fig1.fig1c),
        ("fig1d", fig1.fig1d),
    ]
    panels = []
    bar = tqdm(jobs, desc="reproduce", unit="figure", disable=not progress)
    for name, fn in bar:
        bar.set_postfix_str(name)
        panel = fn()
        plot_panel(panel, out / f"{name}.png")
        _write_panel_csv(panel, out / f"{name}.csv")
        panels.append(panel)
    elapsed = time.perf_counter() - start

    lines = [
        "# mckibben reproduction report",
        "",
        "Tondu 2014, *Robust and Accurate Closed-Loop Control of McKibben Artificial Muscle "
        "Contraction with a Linear Single Integral Action*. Section 2.2 parameters: "
        "x_d = 7 cm, x_max = 10 cm, f_v/F_max = 0.5 s/m, r_m = 0.05, g = 9.81 m/s^2, "
        "lag T = 0.05 s on the control.",
        "",
        "t95: time after which |x - x_d| stays within 5 % of the step. "
        "Overshoot: % of the step.",
        "",
    ]
    for p in panels:
        lines += [f"## {p.title}", "", f"![{p.name}]({p.name}.png)", "", f"Data: `{p.name}.csv`", ""]
        if p.curves:
            lines += _metrics_table(p) + [""]
    lines += [f"Run time: {elapsed:.1f} s.", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
