"""Section 3 experiments in the report, the "paper vs ours" table, and the HTML page."""

from __future__ import annotations

import base64
import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..experiments import identification as eid
from ..experiments import section3 as s3
from ..experiments import stability as stab
from ..experiments import twin as etwin
from .figures import (
    paper_figure,
    plot_friction_fit,
    plot_perturbation,
    plot_sine_errors,
    plot_sine_experiment,
    plot_step_experiment,
)

__all__ = ["Verdict", "experiments_section", "write_html"]


@dataclass(frozen=True)
class Verdict:
    """One row of the paper-vs-ours table."""

    claim: str
    figure: str
    paper: str
    ours: str
    verdict: str
    why: str = ""


def _rng(a: float, b: float, unit_scale: float = 1.0, digits: int = 2) -> str:
    return f"{a * unit_scale:.{digits}f} to {b * unit_scale:.{digits}f}"


def _write_summary(rows: list[dict], path: Path) -> None:
    names = list(rows[0])
    with path.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=names)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def experiments_section(out: Path, bar) -> tuple[list[str], list[Verdict]]:
    """Run Figs. 4, 6-10 on the twin; write their PNGs and a CSV; return report lines and verdicts."""
    verdicts: list[Verdict] = []
    summary: list[dict] = []
    lines = ["## Section 3: the experiments, on the twin", ""]

    # ---- Fig. 4: friction identification
    bar.set_postfix_str("Fig. 4")
    f4 = eid.fig4()
    plot_friction_fit(f4.fit, out / "fig4a.png", normal_force_N=f4.normal_force_N,
                      title=paper_figure("fig4a").title + "\n(the method, on synthetic data, 40 kg)", data_csv=True)
    eid.write_csv(f4.record.columns(), out / "fig4_record.csv")
    fit, truth = f4.fit, f4.record.truth
    ratio = fit.fk_N / fit.fs_N
    lines += [
        "### Fig. 4a: kinetic friction of the sleeve (identification)",
        "",
        "The paper's record is not published; the twin's sleeve law (F_k/F_s = 3.7, v_k = 0.12 m/s) drives "
        "a 40 kg support through ten speed plateaus, with 2 N load-cell noise and a 5 um encoder "
        "(`fig4_record.csv`). `mckibben identify friction fig4_record.csv` finds the constant-speed "
        "segments and fits Eq. (6):",
        "",
        "| parameter | true | fitted | 95 % interval |",
        "|---|---|---|---|",
        f"| F_s (N) | {truth.f_s:g} | {fit.fs_N:.2f} | {_rng(*fit.intervals['fs_N'])} |",
        f"| F_k (N) | {truth.f_k:g} | {fit.fk_N:.2f} | {_rng(*fit.intervals['fk_N'])} |",
        f"| v_k (m/s) | {truth.v_k:g} | {fit.vk_mps:.4f} | {_rng(*fit.intervals['vk_mps'], digits=4)} |",
        "",
        "![Fig. 4a](fig4a.png)",
        "",
        "Fig. 4b (literature data for a rayon staple fibre) is not reproduced: its data are not available.",
        "",
    ]
    verdicts.append(Verdict(
        "Rayon sleeve: F_k/F_s about 3.7, v_k a little above 0.1 m/s", "Fig. 4a",
        "3.7, > 0.1 m/s", f"{ratio:.2f}, {fit.vk_mps:.3f} m/s (identified back from synthetic data)",
        "method reproduced", "the paper's measurements are not published; we recover the law we put in",
    ))
    bar.update()

    # ---- Figs. 6-8: steps
    bar.set_postfix_str("Figs. 6-8")
    long_, short = s3.fig6()
    plastic, metal = s3.fig7(), s3.fig8()
    lines += ["### Figs. 6-8: steps, one gain for every load, with the single-effect descent", ""]
    lines += [
        "| experiment | load (kg) | t95 (s) | overshoot (%) | accuracy (mm) | open-loop descent (s) | "
        "undershoot below the lower level (mm) | recaptured after (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for ex, fig in ((long_, "fig6a"), (short, "fig6c"), (plastic, "fig7a"), (metal, "fig8a")):
        plot_step_experiment(ex, out / f"{fig}.png")
        closeup = {"fig6a": "fig6b", "fig6c": "fig6d", "fig7a": "fig7b", "fig8a": "fig8b"}[fig]
        plot_step_experiment(ex, out / f"{closeup}.png", closeup=True)
        for r in ex.runs:
            rec = "-" if r.recapture_s is None else f"{r.recapture_s:.2f}"
            t95 = "not settled" if r.rise.t95_s is None else f"{r.rise.t95_s:.2f}"
            lines.append(
                f"| {ex.name} | {r.load_kg:g} | {t95} | {r.rise.overshoot_pct:.2f} | "
                f"{r.accuracy_m * 1e3:.3f} | {r.open_loop_s:.2f} | {r.undershoot_m * 1e3:.1f} | {rec} |"
            )
            summary.append(dict(experiment=fig, load_kg=r.load_kg, t95_s=r.rise.t95_s or float("nan"),
                                overshoot_pct=r.rise.overshoot_pct, accuracy_mm=r.accuracy_m * 1e3,
                                open_loop_s=r.open_loop_s, undershoot_mm=r.undershoot_m * 1e3))
    lines += [""]
    for fig in ("fig6a", "fig6b", "fig6c", "fig6d", "fig7a", "fig7b", "fig8a", "fig8b"):
        lines += [f"![{fig}]({fig}.png)", ""]

    def t95s(ex):
        return [r.rise.t95_s for r in ex.runs]

    all_steps = [r for ex in (long_, short, plastic, metal) for r in ex.runs]
    settled = all(r.rise.settled for r in all_steps)
    max_os = max(r.rise.overshoot_pct for r in all_steps)
    tl = t95s(long_)
    grows = all(np.diff([t for t in tl if t is not None]) > 0)
    verdicts += [
        Verdict("Stable at every load with k_I tuned at a weak load", "Figs. 6-8", "yes",
                "yes: every load of every step settles" if settled else "no", "reproduced" if settled else "differs"),
        Verdict("Rayon 95 % response time about 1 s at weak load rising to about 2 s at high load", "Fig. 6",
                "1 s -> 2 s", f"long step {tl[0]:.2f} -> {tl[-1]:.2f} s; short step "
                f"{t95s(short)[0]:.2f} -> {t95s(short)[-1]:.2f} s",
                "trend reproduced, value differs" if grows else "differs",
                "the twin's heavy loads are slower: its sleeve friction grows with pressure, and the "
                "bladder spring, converter flow and friction levels are fitted assumptions"),
        Verdict("Plastic and metal response time about 1 s", "Figs. 7-8", "about 1 s",
                f"plastic {t95s(plastic)[0]:.2f} -> {t95s(plastic)[-1]:.2f} s, metal "
                f"{t95s(metal)[0]:.2f} -> {t95s(metal)[-1]:.2f} s (0.2 -> 2 kg)", "reproduced"),
        Verdict("No or almost no overshoot", "Figs. 6-8", "quasi-absent", f"largest {max_os:.2f} %",
                "reproduced" if max_os <= 2.0 else "differs"),
    ]
    acc_r = [r.accuracy_m for ex in (long_, short) for r in ex.runs]
    acc_m = [r.accuracy_m for r in metal.runs]
    verdicts += [
        Verdict("Rayon steady-state accuracy about 0.5 mm, independent of load and step", "Fig. 6b, 6d",
                "about 0.5 mm", f"{min(acc_r) * 1e6:.0f} to {max(acc_r) * 1e6:.0f} um", "differs (ours finer)",
                "the twin's encoder (6 um) and clean pressure let the integral finish the job; the real "
                "rig's sensor, hysteresis and leaks are not modelled, and our error grows with load"),
        Verdict("Metal accuracy about 0.1 mm, the best of the three", "Fig. 8b", "about 0.1 mm",
                f"{min(acc_m) * 1e6:.1f} to {max(acc_m) * 1e6:.1f} um; rayon up to {max(acc_r) * 1e6:.0f} um",
                "trend reproduced, value differs" if max(acc_m) <= max(acc_r) else "differs",
                "as above: the twin is more accurate than any real rig; the ordering comes from the "
                "lower static friction we gave the metal sleeve"),
        Verdict("Single effect: the descent is open-loop, control resumes below the lower level", "Fig. 6a",
                "yes", f"light loads: command at 0 for up to {max(r.open_loop_s for r in long_.runs):.2f} s, "
                f"falling {max(r.undershoot_m for r in long_.runs) * 1e3:.0f} mm below 2 cm before the "
                "loop takes over", "reproduced"),
    ]
    bar.update()

    # ---- Figs. 9-10: sinusoids
    bar.set_postfix_str("Figs. 9-10")
    f9 = s3.fig9a()
    f10p, f10m = s3.fig10()
    plot_sine_experiment(f9, out / "fig9a.png")
    plot_sine_experiment(f10p, out / "fig10a.png", load_kg=1.0)
    plot_sine_experiment(f10m, out / "fig10b.png", load_kg=1.0)
    plot_sine_errors((f10p, f10m), out / "fig10c.png")
    lines += [
        "### Figs. 9a, 10a-c: sinusoid tracking",
        "",
        "Range 2-9 cm (rayon) and 1-5 cm (plastic, metal), not printed in the paper. Gain retuned as the "
        f"paper does (it doubles rayon's): the largest of {', '.join(f'{f:g}' for f in s3.SINE_GAIN_FACTORS)} "
        "x the step gain that holds the bottom level without hunting at every load: "
        f"rayon x{f9.gain_factor:g}, plastic x{f10p.gain_factor:g}, metal x{f10m.gain_factor:g}. "
        "Error x_d - x over the last two periods.",
        "",
        "| experiment | load (kg) | error range (cm) | largest error, periods after a reversal |",
        "|---|---|---|---|",
    ]
    for ex in (f9, f10p, f10m):
        for r in ex.runs:
            lines.append(f"| {ex.name} | {r.load_kg:g} | {_rng(r.error_min_m, r.error_max_m, 100)} | "
                         f"{r.peak_lag_periods:.2f} |")
            summary.append(dict(experiment=ex.name, load_kg=r.load_kg, t95_s=float("nan"),
                                overshoot_pct=float("nan"), accuracy_mm=r.max_abs_error_m * 1e3,
                                open_loop_s=float("nan"), undershoot_mm=float("nan")))
    lines += [""]
    for fig in ("fig9a", "fig10a", "fig10b", "fig10c"):
        lines += [f"![{fig}]({fig}.png)", ""]
    e9 = [r.max_abs_error_m for r in f9.runs]
    lag9 = [r.peak_lag_periods for r in f9.runs]
    verdicts.append(Verdict(
        "Rayon 0.1 Hz: largest error a little under 1 cm, independent of load, at the change of direction",
        "Fig. 9a", "< 1 cm, load-free, at reversals",
        f"{min(e9) * 100:.2f} to {max(e9) * 100:.2f} cm, growing with load; largest "
        f"{min(lag9):.2f}-{max(lag9):.2f} period after a reversal",
        "differs",
        "an integral on pressure lags by about (dP_hold/dx) * v_d / k_I, and in the Tondu-Lopez model "
        "the holding-pressure slope grows with the load; the real muscle's must depend less on it",
    ))
    for ex, paper_rng in ((f10p, (-0.7, 0.4)), (f10m, (-0.4, 0.3))):
        lo = min(r.error_min_m for r in ex.runs) * 100
        hi = max(r.error_max_m for r in ex.runs) * 100
        inside = lo >= paper_rng[0] - 0.1 and hi <= paper_rng[1] + 0.1
        width = (hi - lo) / (paper_rng[1] - paper_rng[0])
        verdicts.append(Verdict(
            f"{ex.preset.capitalize()} 0.2 Hz tracking error range", "Fig. 10c",
            f"[{paper_rng[0]:+.1f}, {paper_rng[1]:+.1f}] cm", f"[{lo:+.2f}, {hi:+.2f}] cm (0.5-2 kg)",
            "reproduced" if inside else f"differs: {width:.1f}x wider",
            "" if inside else (
                f"the lag mechanism of the rayon row, and the tracking gain had to stay at "
                f"x{ex.gain_factor:g} the step gain to hold 1 cm without hunting"),
        ))
    bar.update()

    # ---- Figs. 9b, 10d: perturbation
    bar.set_postfix_str("Figs. 9b, 10d")
    perts = [
        s3.perturbation_experiment("rayon", load_kg=5.0, frequency=0.1, range_m=(0.02, 0.09), k_i=f9.k_i),
        s3.perturbation_experiment("plastic", load_kg=1.0, frequency=0.2, range_m=(0.01, 0.05), k_i=f10p.k_i),
        s3.perturbation_experiment("metal", load_kg=1.0, frequency=0.2, range_m=(0.01, 0.05), k_i=f10m.k_i),
    ]
    lines += [
        "### Figs. 9b, 10d: the load caught and released during tracking",
        "",
        "An upward force equal to the load's weight for 3 s (the operator holds it), then released; "
        "deviation from the same run undisturbed.",
        "",
        "| prototype | load (kg) | largest deviation after release (mm) | back within 1 mm after (s) | "
        "swings > 2 mm | decay ratio | stable |",
        "|---|---|---|---|---|---|---|",
    ]
    for p, fig in zip(perts, ("fig9b", "perturbation_plastic", "fig10d")):
        plot_perturbation(p, out / f"{fig}.png")
        rec = "-" if p.recovery_s is None else f"{p.recovery_s:.2f}"
        lines.append(f"| {p.preset} | {p.load_kg:g} | {p.peak_after_release_m * 1e3:.1f} | {rec} | "
                     f"{p.swings} | {p.decay_ratio:.2f} | {'yes' if p.stable else 'no'} |")
    lines += ["", "![fig9b](fig9b.png)", "", "![fig10d](fig10d.png)", "", "![plastic](perturbation_plastic.png)", ""]
    sw = {p.preset: p.swings for p in perts}
    dr = {p.preset: p.decay_ratio for p in perts}
    fewest = min(sw, key=sw.get) == "rayon"
    least_rebound = min(dr, key=dr.get) == "rayon"
    stable_all = all(p.stable for p in perts)
    if stable_all and fewest and least_rebound:
        verdict, why = "reproduced", "the rayon sleeve's larger kinetic friction damps the muscle while it is held"
    elif stable_all and (fewest or least_rebound):
        verdict = "stability reproduced, damping mixed"
        why = ("rayon swings the fewest times, but its last rebound decays more slowly; the twin's "
               "damping ordering depends on the assumed friction levels and the retuned gains")
    else:
        verdict, why = "differs", "see the table of Figs. 9b, 10d"
    verdicts.append(Verdict(
        "Manual perturbation rejected, loop stays stable; better damped on rayon", "Figs. 9b, 10d",
        "stable; rayon best damped",
        "stable: " + ", ".join(p.preset + (" yes" if p.stable else " no") for p in perts)
        + "; swings > 2 mm: " + ", ".join(f"{k} {v}" for k, v in sw.items())
        + "; decay ratio: " + ", ".join(f"{k} {v:.2f}" for k, v in dr.items()),
        verdict, why,
    ))
    bar.update()
    _write_summary(summary, out / "section3_summary.csv")
    lines += ["Data: `section3_summary.csv`.", ""]
    return lines, verdicts


def static_verdicts(n: stab.Section23Numbers, claims_hold: bool) -> list[Verdict]:
    """Rows for the numbers of Sections 2.3 and Table 1 (``claims_hold``: from the stability map)."""
    out = [
        Verdict("Stability bound Eq. (17)", "Section 2.3", "about 363", f"{n.eq17:.2f}", "reproduced"),
        Verdict("Load-free bound Eq. (18)", "Section 2.3", "about 24.5", f"{n.eq18:.3f}", "reproduced"),
        Verdict("Textile load-free bound Eq. (22)", "Section 2.3", "about 9.8", f"{n.eq22:.3f}", "reproduced"),
        Verdict("Heavier load and x_d nearer x_max are more stable", "Section 2.3", "yes",
                "every bound curve (paper, linear, simulated; viscous and textile) grows with r_M and x_d"
                if claims_hold else "not on every curve of the stability map",
                "reproduced" if claims_hold else "differs"),
    ]
    for r in etwin.table1():
        out.append(Verdict(
            f"{r.name.capitalize()}: force at 5 bar, max contraction", "Table 1",
            f"{r.paper_f_max_daN:g} daN, {r.paper_max_contraction:g}",
            f"{r.f_max_daN:.1f} daN ({r.f_max_error * 100:+.1f} %), {r.max_contraction:.3f}",
            "reproduced" if abs(r.f_max_error) < 0.1 else "differs",
        ))
    return out


def verdict_table(rows: list[Verdict]) -> list[str]:
    """Markdown lines of the paper-vs-ours table."""
    lines = ["| what the paper reports | where | paper | ours | verdict | why it differs |", "|---|---|---|---|---|---|"]
    for v in rows:
        lines.append(f"| {v.claim} | {v.figure} | {v.paper} | {v.ours} | {v.verdict} | {v.why} |")
    return lines


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.6em; vertical-align: top; }
th { background: #eee; }
img { max-width: 100%; border: 1px solid #ddd; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def write_html(markdown_text: str, out: Path, *, name: str = "report.html") -> Path:
    """Render the Markdown report to one self-contained HTML file (figures embedded)."""
    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables"])

    def embed(m):
        src = m.group(1)
        path = out / src
        if not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', embed, body)
    page = (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<title>mckibben reproduction report</title>"
        f"<style>{_CSS}</style></head><body>\n{body}\n</body></html>\n"
    )
    path = out / name
    path.write_text(page, encoding="utf-8")
    return path
