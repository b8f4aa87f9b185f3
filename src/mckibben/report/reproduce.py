"""``mckibben reproduce``: every figure built so far, as PNG + CSV, and report.md."""

from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path

from tqdm import tqdm

from .._io import output_dir, write_csv
from .._validate import validate_choice

from ..experiments import fig1
from ..experiments import stability as stab
from ..experiments import twin as etwin
from ..models.presets import load_preset
from .figures import plot_near_bound, plot_panel, plot_stability_map, plot_twin_steps
from .calibration import calibration_section
from .compare import compare_section
from .joint import joint_section
from .joint_data import real_data_section
from .paper import experiments_section, fig1_verdicts, static_verdicts, verdict_table, write_html

__all__ = ["reproduce"]


class _Progress:
    """The bar of ``reproduce``: every section owns a fixed share of the steps, so the bar ends at its total.

    A section that reports fewer steps than its share is completed when the
    next one starts (or at ``close``); one that reports more does not run
    into the next section's share.
    """

    SECTIONS = {"fig1": 4, "stability": 3, "twin": 2, "experiments": 4, "joint": 2, "calibration": 2, "compare": 2}

    def __init__(self, *, enabled: bool) -> None:
        self.total = sum(self.SECTIONS.values())
        self.n = 0
        self._end = 0
        self._bar = tqdm(total=self.total, desc="reproduce", unit="step", disable=not enabled)

    def section(self, name: str) -> None:
        """Start section ``name``: the bar first moves to the end of the previous section's share."""
        self.update(self._end - self.n)
        self._end = min(self.total, self._end + self.SECTIONS[name])

    def update(self, n: int = 1) -> None:
        n = min(n, self._end - self.n)
        if n > 0:
            self.n += n
            self._bar.update(n)

    def set_postfix_str(self, text: str) -> None:
        self._bar.set_postfix_str(text)

    def close(self) -> None:
        """Complete the last section (and any section never started) and close the bar."""
        self._end = self.total
        self.update(self._end - self.n)
        self._bar.close()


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


def _num(v, digits=1):
    if v is None:
        return "-"
    return f"{v:.{digits}f}"


def _write_map_csv(maps, path: Path) -> None:
    with path.open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["friction", "sweep", "load_ratio", "x_d_m", "lag_s", "ki_paper_per_m_s",
                     "ki_linear_no_lag_per_m_s", "ki_linear_per_m_s", "ki_simulated_per_m_s",
                     "simulated_non_monotone"])
        for m in maps:
            for sweep, rows in (("load", m.versus_load), ("x_d", m.versus_xd)):
                for r in rows:
                    wr.writerow([m.friction, sweep, f"{r.load_ratio:g}", f"{r.x_d:g}", f"{m.lag:g}",
                                 f"{r.ki_paper:.6g}", f"{r.ki_linear_no_lag:.6g}", f"{r.ki_linear:.6g}",
                                 "" if r.ki_simulated is None else f"{r.ki_simulated:.6g}",
                                 "" if r.simulated is None else int(r.simulated.non_monotone)])


def _bound_table_lines(rows_lag, rows_nolag, paper_eq: str) -> list[str]:
    lines = [
        f"| r_M | paper Eq. ({paper_eq}) | linear, T = 0 | simulated, T = 0 | linear, T = 0.05 s | "
        "simulated, T = 0.05 s | sim/linear - 1 (T = 0.05 s) | just above the simulated bound |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a, b in zip(rows_lag, rows_nolag):
        ff = a.simulated.first_failure
        why = "-" if ff is None else (
            f"{ff.reason}; max x {ff.max_x_m * 100:.2f} cm; {ff.stick_slip_transitions} stick-slip switches"
        )
        lines.append(
            f"| {a.load_ratio:g} | {_num(a.ki_paper)} | {_num(b.ki_linear)} | {_num(b.ki_simulated)} | "
            f"{_num(a.ki_linear)} | {_num(a.ki_simulated)} | {a.sim_vs_linear * 100:+.1f} % | {why} |"
        )
    return lines


def _stability_section(out: Path, bar) -> tuple[list[str], bool, object]:
    """Section 2.3: numbers, side-by-side table, stability map, the k_I = 363 runs.

    Returns the report lines, whether the paper's monotonicity claims hold on every curve, and the
    Section 2.3 numbers (for the verdicts).
    """
    bar.set_postfix_str("stability numbers")
    nums = stab.section23_numbers()
    tab_v = stab.bound_table("viscous")
    tab_v0 = stab.bound_table("viscous", lag=0.0)
    tex_r = stab.PAPER_LOAD_RATIOS[:3]
    tab_t = stab.bound_table("textile", load_ratios=tex_r)
    tab_t0 = stab.bound_table("textile", load_ratios=tex_r, lag=0.0)
    bar.update()
    maps = _stability_maps(out, bar)
    bar.set_postfix_str("k_I = 363 runs")
    near = stab.near_paper_bound()
    plot_near_bound(near, out / "stability_near_363.png", x_max=fig1.SECTION22["x_max"],
                    detail=f"viscous, r_M = 0.1, k_I = Eq. (17) = {nums.eq17:.1f} 1/(m s)")
    bar.update()
    lines = _stability_numbers_lines(nums, tab_v[0].simulated.criterion)
    lines += _bound_table_lines(tab_v, tab_v0, "17") + [""]
    lines += ["### Textile law: simulated against linear", ""]
    lines += _bound_table_lines(tab_t, tab_t0, "21") + [""]
    lines += _stability_map_lines(maps)
    lines += _near_bound_lines(near)
    claims_hold = all(m.increasing(sw, c) for m in maps for sw in ("load", "xd") for c in m.CURVES)
    return lines, claims_hold, nums


def _stability_maps(out: Path, bar) -> list:
    """The viscous and textile stability maps, drawn to ``stability_map.png`` with their data in CSV."""
    maps = []
    for fr in ("viscous", "textile"):
        maps.append(stab.stability_map(fr, progress=bar.set_postfix_str))
    plot_stability_map(maps, out / "stability_map.png")
    _write_map_csv(maps, out / "stability_map.csv")
    bar.update()
    return maps


def _stability_numbers_lines(nums, crit) -> list[str]:
    """The Section 2.3 heading, the closed-form and linear bounds against the paper, and the criterion."""
    return [
        "## Section 2.3: stability of the integral loop",
        "",
        "Computed at the Section 2.2 parameters (k_I in 1/(m s)):",
        "",
        "| bound | paper states | computed |",
        "|---|---|---|",
        f"| Eq. (17), viscous, x_d = 7 cm | about 363 | {nums.eq17:.2f} |",
        f"| Eq. (18), viscous, load- and x_d-free | about 24.5 | {nums.eq18:.3f} |",
        f"| Eq. (21), textile, x_d = 7 cm | (not evaluated) | {nums.eq21:.1f} |",
        f"| Eq. (22), textile, load- and x_d-free | about 9.8 | {nums.eq22:.3f} |",
        f"| exact linearisation, viscous, T = 0 | | {nums.linear_viscous_no_lag:.4f} |",
        f"| exact linearisation, viscous, T = {nums.lag:g} s | | {nums.linear_viscous_lag:.2f} |",
        f"| exact linearisation, textile, T = 0 | | {nums.linear_textile_no_lag:.1f} |",
        f"| exact linearisation, textile, T = {nums.lag:g} s | | {nums.linear_textile_lag:.1f} |",
        "",
        f"Without the lag the exact Jacobian of the simulated loop gives Eq. (17) to rounding. "
        f"The paper's lag T = {nums.lag:g} s (on the control) lowers the viscous bound by "
        f"{nums.lag_reduction_viscous * 100:.0f} %. For the textile law the exact bound differs "
        "from Eq. (21) even without lag: Eq. (6) scales the friction by u, so the equilibrium "
        "activation is u_d = Mg / (F_max (1 - x_d/x_max) - F_s) and the friction's u-dependence "
        "enters the Jacobian; the paper's Eq. (20) keeps F_s unscaled.",
        "",
        f"Simulated bound: the largest k_I whose 7 cm step response stays within "
        f"+-{crit.band * 100:g} % of the step over the last {crit.window * 100:g} % of a "
        f"{crit.t_end:g} s run (bisection to 0.1 %).",
        "",
        "### Viscous law: simulated against linear",
        "",
    ]


def _stability_map_lines(maps) -> list[str]:
    """The stability map, the paper's monotonicity claims checked on every curve, and any non-monotone outcome."""
    lines = [
        "(r_M = 0.2 is left out for the textile law: holding 7 cm on the slip branch would need u_d = 1.)",
        "",
        "### Stability map",
        "",
        "![stability map](stability_map.png)",
        "",
        "Data: `stability_map.csv`. The paper's claims, checked on every curve "
        "(does the bound grow with the load, and as x_d approaches x_max?):",
        "",
        "| law | bound | grows with r_M | grows with x_d |",
        "|---|---|---|---|",
    ]
    for m in maps:
        for name in m.CURVES:
            lines.append(
                f"| {m.friction} | {name} | {_fmt(m.increasing('load', name))} | {_fmt(m.increasing('xd', name))} |"
            )
    lines += [""]
    nm = [f"{m.friction} {'r_M' if r in m.versus_load else 'x_d'} = "
          f"{r.load_ratio if r in m.versus_load else r.x_d:g}"
          for m in maps for r in m.versus_load + m.versus_xd if r.simulated and r.simulated.non_monotone]
    if nm:
        lines += [f"Non-monotone simulated outcome (a gain below the bound failed to settle) at: "
                  f"{', '.join(nm)}.", ""]
    return lines


def _near_bound_lines(near) -> list[str]:
    """The runs at the paper's k_I = 363: peak contraction (cm), stop contacts, late oscillation (mm)."""
    lines = ["### At the paper's k_I = 363", "", "![k_I = 363](stability_near_363.png)", ""]
    for label, res in near.items():
        late = res.x[res.t >= res.t[-1] - 5.0]
        lines.append(
            f"- {label}: max x = {res.x.max() * 100:.2f} cm (x_max = 10 cm), hard-stop contacts "
            f"{res.counters['hard_stop_contacts']}, saturated: {_fmt(res.saturated)}, "
            f"peak-to-peak over the last 5 s: {(late.max() - late.min()) * 1e3:.2f} mm."
        )
    lines += [
        "",
        "The paper reports x exceeding 10 cm near k_I = 363. In this model u is clipped to [0, 1] "
        "and the muscle force vanishes at x_max, so the contraction stays below x_max: with the "
        "lag the loop is unstable at 363 and ends on a saturated limit cycle; without it the linear "
        "loop is exactly marginal at 363 and the oscillation is still there at the end of the run.",
        "",
    ]
    return lines


def _twin_section(out: Path, bar) -> list[str]:
    """Section 3 on the twin: Table 1, the gain's reading, tuning and load robustness."""
    bar.set_postfix_str("Table 1, gain readings")
    lines = _table1_lines(etwin.table1()) + _gain_reading_lines()
    bar.update()
    bar.set_postfix_str("tuning, load robustness")
    robust_lines, tuned, robust = _robustness_lines()
    lines += robust_lines
    plot_twin_steps(robust["rayon"], out / "twin_rayon_steps.png",
                    detail=f"2 -> 9 cm, k_I = {tuned['rayon'].k_i:.1f} bar/(m s) for every load")
    plot_twin_steps(robust["metal"], out / "twin_metal_steps.png",
                    detail=f"1 -> 5 cm, k_I = {tuned['metal'].k_i:.1f} bar/(m s) for every load")
    bar.update()
    lines += [
        "",
        "![rayon twin](twin_rayon_steps.png)",
        "",
        "![metal twin](twin_metal_steps.png)",
        "",
        "Twin parameters and where each comes from: `src/mckibben/models/presets/*.toml` "
        "(Table 1, Section 3.1/3.2, or marked as our assumption or fit).",
        "",
    ]
    return lines


def _table1_lines(rows) -> list[str]:
    """Table 1 recomputed from the geometry beside the paper's (F_max in daN at 5 bar, x_max in cm)."""
    lines = [
        "## Section 3: the physical muscle and the rig twin",
        "",
        "### Table 1 recomputed from the geometry (Tondu-Lopez, k = 1)",
        "",
        "| prototype | F_max at 5 bar, paper (daN) | ours (daN) | difference | max contraction, paper | ours | x_max (cm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.name} | {r.paper_f_max_daN:g} | {r.f_max_daN:.1f} | {r.f_max_error * 100:+.1f} % | "
            f"{r.paper_max_contraction:g} | {r.max_contraction:.3f} | {r.x_max_cm:.2f} |"
        )
    return lines


def _gain_reading_lines() -> list[str]:
    """The paper's printed gains under each reading, run on the twin (t95 and its bound in s)."""
    lines = [
        "",
        "### The paper's gain unit",
        "",
        "The printed gains (0.0075 bar m^-1 s^-1 for rayon, 0.04 for plastic and metal) under four "
        "readings, run on the twin (t95 from the step; `-`: not settled within 12 s). The bound is "
        "the shortest 95 % time the pressure could take to reach the frictionless holding pressure "
        "at 95 % of the step, rising at most k_I x step bar/s.",
        "",
        "| prototype | reading | k_I (bar/(m s)) | loads (kg) | t95 on the twin (s) | bound (s) | paper reports (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in ("rayon", "plastic"):
        pre = load_preset(name)
        for g in etwin.gain_readings(pre):
            loads = ", ".join(f"{s.load_kg:g}" for s in g.steps)
            t95 = ", ".join("-" if s.metrics.t95_s is None else f"{s.metrics.t95_s:.2f}" for s in g.steps)
            bounds = ", ".join(f"{b:.3g}" for b in g.bounds_s)
            rep = ", ".join(f"{v:g}" for v in etwin.REPORTED_T95_S[name].values())
            lines.append(f"| {name} | {g.reading} | {g.k_i:.4g} | {loads} | {t95} | {bounds} | {rep} |")
    return lines


def _robustness_lines() -> tuple[list[str], dict, dict]:
    """Each prototype's gain tuned at a light load and run at every load: ``(lines, tuned, runs)`` by name.

    Gains in bar/(m s), loads in kg, steps in cm, t95 in s, errors in mm.
    """
    lines = [
        "",
        "(metal behaves as plastic here: same geometry and gain.)",
        "",
        "### Tuned once at a light load, kept for every load",
        "",
        f"Rule: the fastest 95 % response that settles with at most {etwin.OVERSHOOT_LIMIT_PCT:g} % overshoot "
        f"and stays so with the gain raised {etwin.GAIN_MARGIN:g}x.",
        "",
        "| prototype | tuned at (kg) | step (cm) | k_I (bar/(m s)) | preset's k_I | load (kg) | t95 (s) | "
        "overshoot (%) | steady-state error (mm) | settled | stick-slip switches |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    tuned = {}
    robust = {}
    for name in ("rayon", "plastic", "metal"):
        pre = load_preset(name)
        tr = etwin.tune_gain(pre)
        tuned[name] = tr
        runs = etwin.load_robustness(pre, k_i=tr.k_i)
        robust[name] = runs
        lo, hi = tr.step
        for i, ts in enumerate(runs):
            m = ts.metrics
            head = (f"| {name} | {tr.load_kg:g} | {lo * 100:g} -> {hi * 100:g} | {tr.k_i:.1f} | {pre.k_i:g} "
                    if i == 0 else "| | | | | ")
            lines.append(
                head + f"| {ts.load_kg:g} | {_fmt(m.t95_s, 1.0, 2)} | {m.overshoot_pct:.2f} | "
                f"{m.steady_state_error_m * 1e3:.3f} | {_fmt(ts.acceptable)} | {m.stick_slip_transitions} |"
            )
    return lines, tuned, robust


def _write_verdicts_csv(verdicts, path: Path) -> None:
    """The paper-vs-ours table as CSV, one column per field of ``Verdict`` (read by the docs)."""
    write_csv({f.name: [getattr(v, f.name) for v in verdicts] for f in dataclasses.fields(verdicts[0])}, path)


def reproduce(out_dir, *, progress: bool = True, compare: str = "full", calibration: str = "full") -> Path:
    """Compute every reproduced figure into ``out_dir``; returns the path of ``report.md``.

    The antagonistic joint's section (:mod:`mckibben.report.joint`) comes after the paper's, then the joint
    calibrated on the LAAS elbow's logs (:func:`mckibben.report.calibration.calibration_section`;
    ``calibration``: ``"full"`` the full calibration, ``"quick"`` its quick search, ``"none"`` left out),
    then the controller comparison (:mod:`mckibben.report.compare`, files in ``compare/``; ``compare``:
    ``"full"`` the whole study, ``"quick"`` its quick form, ``"none"`` left out). Beside the report: each
    figure as PNG with its data as CSV, ``report.html``, and
    ``paper_vs_ours.csv`` (columns claim, figure, paper, ours, verdict, why),
    the table the documentation's "paper vs ours" page is rendered from.
    """
    validate_choice("compare", compare, ("full", "quick", "none"))
    validate_choice("calibration", calibration, ("full", "quick", "none"))
    out = output_dir(out_dir)
    start = time.perf_counter()
    bar = _Progress(enabled=progress)
    bar.section("fig1")
    panels = _fig1_panels(out, bar)
    bar.section("stability")
    stability_lines, claims_hold, numbers = _stability_section(out, bar)
    bar.section("twin")
    twin_lines = _twin_section(out, bar)
    bar.section("experiments")
    exp_lines, verdicts = experiments_section(out, bar)
    bar.section("joint")
    joint_lines, joint_rows = joint_section(out, bar)
    bar.set_postfix_str("LAAS elbow logs")
    data_lines, data_rows = real_data_section(out)
    joint_lines, joint_rows = joint_lines + data_lines, data_rows + joint_rows
    bar.section("calibration")
    cal_lines, cal_rows = (calibration_section(out, quick=calibration == "quick", bar=bar)
                           if calibration != "none" else ([], []))
    joint_lines, joint_rows = joint_lines + cal_lines, joint_rows + cal_rows
    bar.section("compare")
    compare_lines, compare_rows = (compare_section(out, bar, quick=compare == "quick") if compare != "none"
                                   else ([], []))
    verdicts = (fig1_verdicts(panels) + static_verdicts(numbers, claims_hold) + verdicts + joint_rows
                + compare_rows)
    _write_verdicts_csv(verdicts, out / "paper_vs_ours.csv")
    bar.close()
    elapsed = time.perf_counter() - start

    lines = _report_head(verdicts) + _fig1_lines(panels)
    lines += stability_lines
    lines += twin_lines
    lines += exp_lines
    lines += joint_lines
    lines += compare_lines
    lines += [f"Run time of the whole `reproduce`: {elapsed:.1f} s.", ""]
    report = out / "report.md"
    text = "\n".join(lines)
    report.write_text(text)
    write_html(text, out)
    return report


def _fig1_panels(out: Path, bar) -> list:
    """Fig. 1a-d: each panel computed, drawn to ``<name>.png`` and its data written to ``<name>.csv``."""
    jobs = [
        ("fig1a", fig1.fig1a),
        ("fig1b", fig1.fig1b),
        ("fig1c", fig1.fig1c),
        ("fig1d", fig1.fig1d),
    ]
    panels = []
    for name, fn in jobs:
        bar.set_postfix_str(name)
        panel = fn()
        plot_panel(panel, out / f"{name}.png")
        _write_panel_csv(panel, out / f"{name}.csv")
        panels.append(panel)
        bar.update()
    return panels


def _report_head(verdicts) -> list[str]:
    """Title, the Section 2.2 parameters, how to read the figures, and the paper-vs-ours table."""
    return [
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
        "Each figure is named after the paper's figure it reproduces (`fig6b.png` is Fig. 6b; the paper's "
        "text calls the error comparison Fig. 10b, its caption 10c, which we follow) and its data lie beside "
        "it in the CSV of the same name, the unit in every column name. Figures the paper does not have say "
        "so in their title.",
        "",
        "## Paper vs ours",
        "",
        "Every number the paper reports, beside ours (Section 3 on the rig twin; its assumptions are "
        "listed in `src/mckibben/models/presets/*.toml`).",
        "",
        *verdict_table(verdicts),
        "",
    ]


def _fig1_lines(panels) -> list[str]:
    """One report section per Fig. 1 panel: its figure, its CSV and, for step responses, the metrics table."""
    lines = []
    for p in panels:
        lines += [f"## {p.title}", "", f"![{p.name}]({p.name}.png)", "", f"Data: `{p.name}.csv`", ""]
        if p.curves:
            lines += _metrics_table(p) + [""]
    return lines
