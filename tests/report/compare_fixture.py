"""A synthetic controller-comparison study for the report's tests (no simulation).

:func:`fixture_study` builds a :class:`mckibben.experiments.compare.CompareStudy` whose
numbers are made up but shaped as the real one: the long results table, the gains table, the step overlays and
the meta. What it is made to show (so that the verdict's tests know what to look for):

- nominal: the integral action best or within 10 % on ``viscous``, ``rayon_1kg`` and ``joint``; 40 % behind
  ``pid`` on ``textile``;
- ``friction_x2``: ``pi`` and ``pid`` hunt (and score 50 % worse); the integral action does not;
- ``period_100ms``: ``pid`` diverges on every plant;
- tracking: the integral's rms error grows against the others' with the sinusoid's frequency;
- not applicable: friction conditions on ``viscous`` (no sleeve friction), 0.5 and 1 Hz off the joint.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mckibben.experiments.compare import CompareStudy


PLANTS = (("viscous", "muscle", "m"), ("textile", "muscle", "m"), ("rayon_1kg", "twin", "m"), ("joint", "joint", "rad"))
CONTENDERS = ("integral", "pi", "pid", "smc")
TASKS = ("steps", "sine_0.1Hz", "sine_0.2Hz", "sine_0.5Hz", "sine_1Hz", "load")
CONDITIONS = ("nominal", "load_x0.5", "load_x1.5", "friction_x0.5", "friction_x2", "noise", "period_10ms",
              "period_100ms", "delay_20ms")
GAINS = {"integral": "k_i=10 1/(m s)", "pi": "k_p=3 1/m, k_i=12 1/(m s)",
         "pid": "k_p=4 1/m, k_i=15 1/(m s), k_d=0.2 s/m", "smc": "k_s=0.5, lam=8 1/s, phi=0.05 m/s"}
NOMINAL_SCORE = {  # plant -> contender -> J on every task at the nominal condition (before the task's factor)
    "viscous": {"integral": 1.00, "pi": 1.05, "pid": 0.98, "smc": 1.30},
    "textile": {"integral": 1.00, "pi": 0.80, "pid": 0.7142857142857143, "smc": 1.20},
    "rayon_1kg": {"integral": 1.00, "pi": 1.20, "pid": 1.15, "smc": 1.25},
    "joint": {"integral": 1.00, "pi": 1.10, "pid": 0.95, "smc": 1.40},
}
LAG = {"integral": 0.8, "pi": 0.2, "pid": 0.15, "smc": 0.3}
"""Growth of each contender's rms tracking error with the frequency (per Hz)."""
RESULT_FLOATS = ("overshoot_pct", "t95_s", "steady_error", "iae", "score", "tracking_rms", "tracking_max",
                 "perturbation_peak", "recovery_s", "air_g")


def _applicable(plant: str, task: str, condition: str) -> str:
    """'' where the run applies, else why not."""
    if plant == "viscous" and condition.startswith("friction"):
        return "no sleeve friction on the viscous plant"
    if task in ("sine_0.5Hz", "sine_1Hz") and plant != "joint":
        return "0.5 and 1 Hz on the joint only"
    return ""


def _row(plant, kind, unit, contender, task, condition, rng) -> dict:
    note = _applicable(plant, task, condition)
    row = {"plant": plant, "plant_kind": kind, "position_unit": unit, "contender": contender, "task": task,
           "condition": condition, "applicable": not note, "note": note, "diverged": False,
           **{k: np.nan for k in RESULT_FLOATS}, "hunting_cycles": -1, "hunting": False}
    if note:
        return row
    jitter = 1.0 + 0.01 * rng.standard_normal()
    factor = 1.5 if (condition == "friction_x2" and contender in ("pi", "pid")) else 1.0
    if condition != "nominal":
        factor *= 1.05 if contender == "integral" else 1.0
    score = NOMINAL_SCORE[plant][contender] * (1.0 + 0.1 * TASKS.index(task)) * factor * jitter
    hunting = condition == "friction_x2" and contender in ("pi", "pid")
    row.update(score=score, iae=0.05 * score, hunting=hunting, hunting_cycles=6 if hunting else 0,
               air_g=np.nan if kind == "muscle" else 2.0 * score)
    if task == "steps":
        row.update(overshoot_pct={"integral": 0.5, "pi": 3.0, "pid": 6.0, "smc": 1.0}[contender],
                   t95_s=1.2 * score, steady_error=1e-4 * score)
    elif task.startswith("sine"):
        f = float(task[5:-2])
        rms = 1e-3 * (1.0 + LAG[contender] * f) * jitter
        row.update(tracking_rms=rms, tracking_max=2.5 * rms)
    else:
        row.update(perturbation_peak=4e-3 * score, recovery_s=0.8 * score)
    if condition == "period_100ms" and contender == "pid":
        row.update(diverged=True, note="diverged: position left the range", score=np.nan, iae=np.nan,
                   t95_s=np.nan, recovery_s=np.nan, tracking_rms=np.nan)
    return row


def _columns(rows: list[dict]) -> dict:
    cols = {k: [r[k] for r in rows] for k in rows[0]}
    out = {}
    for k, v in cols.items():
        if isinstance(v[0], str):
            out[k] = np.array(v, dtype=object)
        else:
            out[k] = np.asarray(v)
    return out


def _overlays(plants) -> dict:
    t = np.linspace(0.0, 10.0, 501)
    ref = np.where((t >= 1.0) & (t < 6.0), 0.07, 0.02)
    out = {}
    for plant, _, unit in plants:
        scale = 1.0 if unit == "m" else 5.0
        out[plant] = {}
        for i, c in enumerate(CONTENDERS):
            x = 0.02 + 0.05 * np.clip(1.0 - np.exp(-(t - 1.0) / (0.3 + 0.1 * i)), 0.0, None) * (t < 6.0)
            out[plant][c] = (t, scale * x, scale * ref)
    return out


def fixture_study(plants=PLANTS, conditions=CONDITIONS) -> CompareStudy:
    """The synthetic study described in the module docstring (deterministic); ``plants`` (rows of
    :data:`PLANTS`) and ``conditions`` a subset of its own for a smaller one (fewer cells to draw)."""
    rng = np.random.default_rng(17)
    rows = [_row(p, k, u, c, task, cond, rng) for p, k, u in plants for c in CONTENDERS for task in TASKS
            for cond in conditions]
    results = _columns(rows)
    grows = [{"plant": p, "contender": c, "gains": GAINS[c], "objective": NOMINAL_SCORE[p][c], "simulations": 96,
              "admissible": 90, "budget": 96, "note": ""} for p, _, _ in plants for c in CONTENDERS]
    meta = {"budget": 96, "seed": 0, "objective": "IAE plus 10 times the overshoot, per segment, over the step sizes",
            "margin": 0.5, "elapsed_s": 84.2, "simulations": int(96 * len(grows) + len(rows)), "tuning_s": 60.1,
            "evaluation_s": 24.1, "quick": False, "plants": tuple(p for p, _, _ in plants), "contenders": CONTENDERS,
            "tasks": TASKS, "conditions": tuple(conditions), "policy": None}
    return CompareStudy(results=results, gains=_columns(grows), overlays=_overlays(plants), meta=meta)


def small_study() -> CompareStudy:
    """The synthetic study on two plants (a muscle and the joint) and three conditions: for the tests of what
    is done with a study, whatever its size (the command, the files written); a third of the drawing time."""
    return fixture_study(plants=(PLANTS[1], PLANTS[3]), conditions=("nominal", "friction_x2", "period_100ms"))


def with_values(study: CompareStudy, column: str, value, **where) -> CompareStudy:
    """A copy of ``study`` with ``results[column]`` set to ``value`` on the rows matching ``where``
    (column -> value, or -> tuple of values)."""
    res = {k: np.array(v, copy=True) for k, v in study.results.items()}
    sel = np.ones(res["plant"].size, bool)
    for col, want in where.items():
        sel &= np.isin(res[col], want if isinstance(want, tuple) else (want,))
    res[column][sel] = value
    return replace(study, results=res)
