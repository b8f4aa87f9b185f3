"""The calibration's cost (issue 15, section 5: a 60 s log at 100 Hz, 6 free parameters, under 30 s on two cores).

Settings, each timed through the public API (``mckibben.analysis.calibration.calibrate``, the defaults of
``mckibben calibrate``: the six default free parameters, 3 starts, 30 residual evaluations per start, pressures
fitted where logged; the linear baseline left out, ``baseline=False``), the first call of the process timed
apart (it loads the compiled replay kernels from numba's cache, or compiles them), then 3 repeats (``--quick``
3, tiny settings), median and minimum:

(a) synthetic muscle log: the rayon twin at 5 kg with six known parameters moved off the preset's (the recovery
    test's truth, ``tests/analysis/test_calibration.py``), driven by a pressure staircase (1 s vented, then a
    random level in 0.8-4.5 bar every 2 s), 60 s at 100 Hz; its position with 20 um white noise quantised to the
    encoder's 6.3 um, its pressure with 300 Pa noise. The fit starts from the preset; the error of each fitted
    parameter against the truth is shown with its interval.
(b) the real LAAS elbow: ``simwithinitpres6step1.csv`` from 10 to 70 s (60 s at 100 Hz, pressure steps),
    from the ``laas-elbow`` preset, the six default joint parameters.
(c) the whole fit set of the LAAS logs (``experiments.joint_data.FIT_LOGS``, four logs, 768 s), the same.

Per setting: wall time, simulations (replays: parameter sets times logs), compiled batch calls, evaluations
(residual evaluations and Jacobians; a residual costs one batch call of one set, a Jacobian one of six, so both
follow from the two counts), the final cost (half the sum of squared noise-weighted residuals), the output's rms,
the seconds spent inside ``replay_batch`` (the rest: the search, building each candidate's plant from the model
file's text, packing the runs), and the parameters with their 95 % intervals.

The replay engine itself, on a Jacobian's worth of runs (the start model and its six forward-difference
neighbours, each replaying the 60 s log of (a) or (b); the same runs and output grid for every contender, in
turns, the first call apart):

* ``replay_batch``, the seven runs in one compiled call shared among numba's threads (what the fit does);
* ``replay_batch(parallel=False)``, one compiled call on one thread: **the reference** of the error column;
* ``replay_batch`` once per run (what ``experiments.joint_data.replay_log`` does for one log);
* a Python loop over the plant's own compiled piece (``advance`` / ``advance_pressures``), one call per
  sample, as ``tests/sim/test_replay.py`` checks the engine against.

The error column is the largest difference of the output (m or rad) from the reference, over every sample of
every run. No scipy ``solve_ivp`` contender: the twin's states (stiction, the rest stop, the converter's and the
orifice's regimes) have no ODE form in the package outside its compiled pieces, and a regularised copy written
for scipy would not replay the same model.

Run: python benchmarks/bench_calibrate.py [--quick] [--only a,b,c,replay] [--out FILE.md]
(the full run writes ``benchmarks/results/bench_calibrate.md`` unless ``--out`` names another file).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "bench_calibrate.md"
EXCERPT = HERE.parent / "tests" / "data" / "laas_elbow_steps_excerpt.csv"
"""42 s of simwithinitpres6step1.csv (the tests' copy): the real log of ``--quick``, which needs no data folder."""
REPEATS = 3
DT = 0.01
"""Sample interval of the logs, s (100 Hz)."""
LOAD_KG = 5.0
TRUTH = {"converter_lag": 0.07, "orifice_conductance": 3e-9, "bladder_stiffness": 900.0, "friction_fs": 22.0,
         "friction_fk_ratio": 3.0, "k": 1.1}
"""The synthetic log's true parameters (units of PARAMETERS["muscle"]): the recovery test's."""
NOISE_M, NOISE_PA, Q_ENCODER = 2e-5, 300.0, 6.3e-6
"""Position noise (m), pressure noise (Pa) and the rayon encoder's quantum (m) of the synthetic log."""
WINDOW_S = (10.0, 70.0)
"""The real 60 s window of (b), s into simwithinitpres6step1.csv."""


# ----------------------------------------------------------------------------- the settings' logs
def staircase(seconds: float, seed: int, plateau_s: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """``(t s, pressure bar)`` at 100 Hz: vented for 1 s, then a random level in 0.8-4.5 bar every ``plateau_s``."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds / DT))) * DT
    levels = rng.uniform(0.8, 4.5, int(math.ceil(seconds / plateau_s)))
    p = levels[np.minimum((t / plateau_s).astype(int), levels.size - 1)]
    p[t < 1.0] = 0.0
    return t, p


def synthetic_muscle(seconds: float, seed: int = 1):
    """``(start spec, log)``: the rayon twin at 5 kg with :data:`TRUTH`, noisy and quantised, from the preset."""
    import mckibben.analysis.calibration as cal
    from mckibben.models.mckibben import BAR

    nominal = cal.ModelSpec.from_preset("rayon", "muscle").with_values({"load": LOAD_KG})
    t, p = staircase(seconds, seed)
    cmd = (p * BAR)[:, None]
    blank = cal.CalibrationLog("blank", "muscle", t, cmd, np.zeros(t.size), np.zeros((t.size, 1)), "muscle-log")
    sim = cal.simulate_logs(nominal.with_values(TRUTH), [blank])[0][0]
    rng = np.random.default_rng(7)
    x = np.round((sim["output"] + NOISE_M * rng.standard_normal(t.size)) / Q_ENCODER) * Q_ENCODER
    pm = sim["pressures"] + NOISE_PA * rng.standard_normal(sim["pressures"].shape)
    return nominal, cal.CalibrationLog(f"synthetic rayon 5 kg ({seconds:g} s)", "muscle", t, cmd, x, pm,
                                       "muscle-log")


def laas_window(quick: bool):
    """The real 60 s window of (b), two pressure steps (``--quick``: 12 s of the tests' excerpt of the same log,
    one step)."""
    from mckibben.analysis.calibration import read_csv_log
    from mckibben.experiments.joint_data import data_dir

    if quick:
        return read_csv_log(EXCERPT).excerpt(0.0, 12.0)
    return read_csv_log(data_dir() / "simwithinitpres6step1.csv").excerpt(*WINDOW_S)


def laas_fit_set():
    """The four fit logs of the LAAS elbow, whole."""
    from mckibben.analysis.calibration import read_csv_log
    from mckibben.experiments.joint_data import FIT_LOGS, data_dir

    return [read_csv_log(data_dir() / f) for f in FIT_LOGS]


def joint_start():
    from mckibben.analysis.calibration import ModelSpec

    return ModelSpec.from_preset("laas-elbow", "joint")


# ----------------------------------------------------------------------------- one setting's fit
def evaluations(simulations: int, calls: int, n_logs: int, k: int) -> tuple[int, int]:
    """``(residual evaluations, Jacobians)`` from the fit's counts: a residual is a batch call of one set, a
    Jacobian one of ``k`` sets, each replaying every log."""
    sets = simulations // n_logs
    jac = (sets - calls) // (k - 1)
    return calls - jac, jac


def time_fit(logs, spec, repeats: int, **kw) -> dict:
    """Fit ``logs`` from ``spec`` once apart and ``repeats`` times; the fits, their wall times (s) and the
    seconds each spent inside ``replay_batch`` (the compiled replays; the rest is the search, building the
    plants from the model text and packing the runs)."""
    import mckibben.sim.replay as replay
    from mckibben.analysis.calibration import calibrate

    fits, inside, plain = [], [0.0], replay.replay_batch

    def clocked(*a, **k):
        t0 = time.perf_counter()
        try:
            return plain(*a, **k)
        finally:
            inside[0] += time.perf_counter() - t0

    def one():
        inside[0] = 0.0
        fits.append(calibrate(logs, spec, baseline=False, **kw))
        shares.append(inside[0])
        return fits[-1]

    shares = []
    replay.replay_batch = clocked  # simulate_logs imports it from the module at each call
    try:
        t = C.timed(one, repeats)
    finally:
        replay.replay_batch = plain
    counts = {(f.simulations, f.batch_calls, round(f.cost, 6)) for f in fits}
    return {"timing": t, "fit": fits[-1], "same": len(counts) == 1, "load": C.load_text(),
            "replay_s": statistics.median(shares[1:])}


def summary_lines(label: str, logs, res: dict, before_rms: float) -> list[str]:
    """The setting's timing and counts as a Markdown table."""
    fit, t = res["fit"], res["timing"]
    k = len(fit.free)
    n_res, n_jac = evaluations(fit.simulations, fit.batch_calls, len(logs), k)
    unit = logs[0].output_unit
    samples = sum(lg.t.size for lg in logs)
    pooled = math.sqrt(sum(fit.rms[lg.name] ** 2 * lg.t.size for lg in logs) / samples)
    same = "every repeat the same counts and cost" if res["same"] else "THE REPEATS DIFFERED"
    return [f"| setting | logs, samples | free | starts | first call | median | min | simulations | batch calls "
            f"| residuals + Jacobians | in replay_batch | final cost | rms ({unit}) | rms of the start ({unit}) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            f"| {label} | {len(logs)}, {samples} | {k} | {fit.starts} | {t.first:.2f} s | {t.median:.2f} s "
            f"| {t.minimum:.2f} s | {fit.simulations} | {fit.batch_calls} | {n_res} + {n_jac} "
            f"| {res['replay_s']:.2f} s | {fit.cost:.6g} | {pooled:.4g} | {before_rms:.4g} |", "",
            f"{len(t.times)} repeats ({same}); \"in replay_batch\": the median of the repeats' seconds inside the "
            f"compiled replays. Load average (1, 5, 15 min) after them {res['load']}.", ""]


def parameter_lines(fit, truth: dict | None) -> list[str]:
    """Each free parameter: start, fitted, 95 % interval, pinned; with a truth, its error and whether the
    interval holds it."""
    from mckibben.analysis.calibration import PARAMETERS

    head = "| parameter | unit | start | fitted | 95 % interval | pinned |"
    rule = "|---|---|---:|---:|---|---|"
    if truth:
        head += " true | error | truth inside |"
        rule += "---:|---:|---|"
    lines = [head, rule]
    for n in fit.free:
        a, b = fit.intervals[n]
        row = (f"| {n} | {PARAMETERS[fit.spec.kind][n].unit or '-'} | {fit.start_values[n]:.4g} | "
               f"{fit.values[n]:.5g} | {a:.4g} to {b:.4g} | {'yes' if fit.pinned[n] else 'no'} |")
        if truth:
            err = (fit.values[n] - truth[n]) / truth[n]
            row += f" {truth[n]:.4g} | {err * 100:+.3f} % | {'yes' if a <= truth[n] <= b else 'no'} |"
        lines.append(row)
    return lines + [""] + [f"- {note}" for note in fit.notes] + ([""] if fit.notes else [])


def setting(title: str, label: str, logs, spec, repeats: int, truth=None, **kw) -> tuple[list[str], dict]:
    from mckibben.analysis.calibration import validate

    print(f"== {title}: {len(logs)} log(s), load {C.load_text()}", flush=True)
    before = validate(spec, logs, baseline=None).pooled
    res = time_fit(logs, spec, repeats, **kw)
    unit = logs[0].output_unit
    lines = [f"## {title}", ""] + summary_lines(label, logs, res, before[f"rms_{unit}"])
    return lines + parameter_lines(res["fit"], truth), res


# ----------------------------------------------------------------------------- the replay engine's contenders
def jacobian_runs(spec, log) -> list:
    """The start model and its forward-difference neighbours (one per default free parameter), replaying ``log``."""
    from mckibben.analysis.calibration import DEFAULT_FREE, PARAMETERS
    from mckibben.analysis.calibration.fit import LINEAR_STEP, LOG_STEP, commands_of, initial_state_of
    from mckibben.sim.replay import ReplayRun

    specs = [spec]
    for n, v in spec.values(DEFAULT_FREE[spec.kind]).items():
        p = PARAMETERS[spec.kind][n]
        specs.append(spec.with_values({n: v * math.exp(LOG_STEP) if p.log else v + LINEAR_STEP * (p.hi - p.lo)}))
    runs = []
    for s in specs:
        plant = s.plant()
        x0, p0 = initial_state_of(plant, log, s.command_gain, s.offset)
        runs.append(ReplayRun(plant=plant, t=log.t, commands=commands_of(plant, s.command_gain * log.commands),
                              x0=x0, pressures0=p0))
    return runs


def python_loop(run) -> np.ndarray:
    """``x`` of one run: the plant's compiled piece called once per sample from Python (the engine's rule:
    the start state, ``start``, no external force, RK4 substeps of ``dt_max / substeps(dt_max)``)."""
    from mckibben.sim.counters import COUNTERS
    from mckibben.sim.kernels import plant_kernels
    from mckibben.sim.replay import EXTERNAL_SLOTS, PRESSURE_STATES

    plant, t, cmd = run.plant, run.t, run.commands
    kern, q = plant_kernels(plant), plant.pack()
    params, layout = plant.layouts()
    st = plant.initial_state(float(np.clip(run.x0, plant.x_min, plant.x_max)))
    for chamber, p in zip(PRESSURE_STATES[cmd.shape[1]], () if run.pressures0 is None else run.pressures0):
        for name in chamber:
            st[layout.index(name)] = p
    for name in EXTERNAL_SLOTS:
        if name in params:
            q[params.index(name)] = 0.0
    kern.start(q, st)
    steps = np.diff(t)
    hsub = float(np.max(steps)) / plant.substeps(float(np.max(steps)))
    cnt = np.zeros(COUNTERS.size, dtype=np.int64)
    ix = layout.index("x")
    x = np.full(t.size, np.nan)
    x[0] = st[ix]
    two = cmd.shape[1] == 2
    for k in range(t.size - 1):
        ok = (kern.advance_pressures(q, st, cmd[k, 0], cmd[k, 1], steps[k], hsub, cnt) if two
              else kern.advance(q, st, cmd[k, 0], 0.0, steps[k], hsub, True, cnt))
        if not ok:
            break
        x[k + 1] = st[ix]
    return x


def replay_lines(title: str, runs, repeats: int, unit: str) -> list[str]:
    """The contenders on ``runs`` in turns; their times and their largest error against the serial call."""
    from mckibben.sim.replay import replay_batch

    fns = {"replay_batch, one call (numba threads)": lambda: replay_batch(runs).outputs["x"],
           "replay_batch, one call, parallel=False": lambda: replay_batch(runs, parallel=False).outputs["x"],
           "replay_batch, one call per run": lambda: [replay_batch([r]).outputs["x"][0] for r in runs],
           "Python loop over the compiled piece": lambda: [python_loop(r) for r in runs]}
    print(f"== replay: {title}, load {C.load_text()}", flush=True)
    res = C.interleaved(fns, repeats, budget=0.0)
    ref = res["replay_batch, one call, parallel=False"].out
    samples = sum(r.t.size for r in runs)
    lines = [f"## Replay engine: {title}", "",
             f"{len(runs)} runs x {runs[0].t.size} samples ({samples} in all), {repeats} repeats in turns; "
             f"load average after them {C.load_text()}.", "",
             f"| contender | first call | median | min | samples/s (median) | max abs error vs reference ({unit}) |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, t in res.items():
        err = max(float(np.max(np.abs(a - b))) for a, b in zip(t.out, ref))
        shown = "0 (reference)" if name.endswith("parallel=False") else f"{err:.3g}"
        lines.append(f"| {name} | {C.fmt_s(t.first)} | {C.fmt_s(t.median)} | {C.fmt_s(t.minimum)} | "
                     f"{samples / t.median:,.0f} | {shown} |")
    return lines + [""]


# ----------------------------------------------------------------------------- the run
SETTINGS = ("a", "b", "c", "replay")


def run(only: tuple[str, ...], quick: bool) -> tuple[list[str], list[tuple[str, float, float]]]:
    """The chosen settings' Markdown sections, and the (label, median s, min s) of the 60 s fits."""
    repeats = C.QUICK_REPEATS if quick else REPEATS
    kw = {"starts": 1, "max_evaluations": 3} if quick else {}
    seconds = 10.0 if quick else 60.0
    lines, timed_60 = [], []
    nominal, syn = synthetic_muscle(seconds)
    real = laas_window(quick)
    if "a" in only:
        sec, res = setting(f"(a) synthetic muscle log, {seconds:g} s at 100 Hz, rayon twin at {LOAD_KG:g} kg",
                           "(a) synthetic", [syn], nominal, repeats, truth=TRUTH, **kw)
        lines += sec
        timed_60.append(("(a) synthetic muscle", res["timing"].median, res["timing"].minimum))
    if "b" in only:
        sec, res = setting(f"(b) real LAAS elbow, {real.name}", "(b) LAAS window", [real], joint_start(), repeats,
                           **kw)
        lines += sec
        timed_60.append(("(b) LAAS elbow window", res["timing"].median, res["timing"].minimum))
    if "c" in only and not quick:
        sec, _ = setting("(c) real LAAS elbow, the four fit logs whole", "(c) LAAS fit set", laas_fit_set(),
                         joint_start(), repeats)
        lines += sec
    if "replay" in only:
        lines += replay_lines(f"muscle, the Jacobian of (a) ({seconds:g} s)", jacobian_runs(nominal, syn),
                              repeats, "m")
        lines += replay_lines(f"joint, the Jacobian of (b) ({seconds:g} s)", jacobian_runs(joint_start(), real),
                              repeats, "rad")
    return lines, timed_60


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 s logs, 1 start of 3 evaluations, no (c) (CI smoke run)")
    ap.add_argument("--only", default=",".join(SETTINGS), help="comma-separated settings to run: a, b, c, replay")
    ap.add_argument("--out", help=f"write the tables to this Markdown file (full run: {RESULTS.relative_to(HERE.parent)})")
    args = ap.parse_args()
    only = tuple(s.strip() for s in args.only.split(",") if s.strip())
    unknown = [s for s in only if s not in SETTINGS]
    if unknown:
        ap.error(f"--only names unknown settings {', '.join(unknown)}; allowed: {', '.join(SETTINGS)}")
    t0 = time.perf_counter()
    head = [f"# benchmarks/bench_calibrate.py{' --quick' if args.quick else ''}", "",
            C.machine_line() + " at the start.", ""]
    lines, timed_60 = run(only, args.quick)
    lines.append(f"Whole benchmark: {time.perf_counter() - t0:.1f} s; load average at the end {C.load_text()}.")
    text = "\n".join(head + lines)
    print(text)
    for label, med, mn in timed_60:
        if not args.quick:
            C.target(f"{label}: 60 s at 100 Hz, 6 free parameters", med, "<", 30.0, f"{med:.2f} s median",
                     from_min=mn)
    out = args.out or (None if args.quick else RESULTS)
    if out:
        Path(out).write_text(text + "\n", encoding="utf-8")
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
