"""The report's "Controller comparison" section: the study's tables as CSV/Parquet, heat maps, step overlays,
the markdown and the verdict.

Everything here is read off a study's tables (:class:`mckibben.experiments.compare.CompareStudy`:
``results``, one row per plant, contender, task and condition; ``gains``, one row per plant and
contender; ``overlays``, the nominal steps run of each; ``meta``); nothing is simulated. The verdict's
sentences are computed from those numbers, none is written in advance.

Relative measures: for a lower-is-better measure each run is divided by the best contender's value on
the same plant, task and condition (1.00 = the best). A run whose value is missing while another
contender's is not (diverged, never settled, never recovered) counts as infinitely worse ("fail"); a
measure no contender has on that plant and task (a step metric on a sinusoid) is not compared. Values
below 0.1 % of the group's largest are raised to that floor, so that a best of exactly zero still
divides. A heat map's cell is the median over the plants and tasks of the contender's relative values
under that condition.

Units: positions in the plant's unit (m or rad; figures in cm or rad), times in s, air in g, the score
``J`` (the tuning objective) in s.

References
----------
Tondu 2014, Section 3 (the single integral action's robustness and accuracy, the claim under test).
"""

from __future__ import annotations

import importlib.util
import math
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import output_dir, write_csv, write_parquet
from .._validate import validate_choice
from ..errors import ParameterError
from .figures import _save_with_data, _stack, _subplots

__all__ = [
    "HEATMAP_MEASURES",
    "INTEGRAL",
    "PD_GAIN_NAMES",
    "TOLERANCE",
    "HeatMap",
    "relative_to_best",
    "heatmap",
    "verdict",
    "compare_lines",
    "write_compare",
    "compare_section",
    "claim_row",
]

HEATMAP_MEASURES = ("score", "iae", "overshoot_pct", "t95_s", "steady_error", "tracking_rms", "recovery_s",
                    "air_g", "hunting_cycles")
"""Measures drawn as ``heatmap_<measure>.png``: relative to the best but ``overshoot_pct`` (raw median, %) and
``hunting_cycles`` (the count of hunting runs)."""
INTEGRAL = "integral"
"""The contender whose case the verdict argues: the paper's single integral action (its registry name)."""
PD_GAIN_NAMES = ("k_p", "k_d", "k_s", "lam")
"""Gain names that denote a proportional or derivative action (PI/PID's ``k_p``, ``k_d``; the sliding
surface's ``k_s``, ``lam``): a contender whose gains name one "has a P or D term"."""
TOLERANCE = 0.10
"""The integral action is "as good" where its median relative score is within this share of the best's."""
_FLOOR = 1e-3
"""Values below this share of a group's largest count as that floor when divided (a best of zero)."""
_RAW = {"overshoot_pct": "overshoot (%), median over plants and tasks (raw)",
        "hunting_cycles": "runs hunting (a sustained limit cycle), of the steps and load runs"}
_RESULTS = ("plant", "plant_kind", "position_unit", "contender", "task", "condition", "applicable", "note",
            "diverged", "overshoot_pct", "t95_s", "steady_error", "iae", "score", "tracking_rms", "tracking_max",
            "perturbation_peak", "recovery_s", "air_g", "hunting_cycles", "hunting")
_GAINS = ("plant", "contender", "gains", "objective", "simulations", "admissible", "budget", "note")
_FLOAT_MEASURES = ("overshoot_pct", "t95_s", "steady_error", "iae", "score", "tracking_rms", "tracking_max",
                   "perturbation_peak", "recovery_s", "air_g")
_BOOLS = ("applicable", "diverged", "hunting")
_STRINGS = ("plant", "plant_kind", "position_unit", "contender", "task", "condition", "note", "gains")
_INTS = ("hunting_cycles", "simulations", "admissible", "budget")
_SINE = re.compile(r"sine_([0-9.]+)Hz")


# -- the tables ----------------------------------------------------------------------------------------------
def _columns(table: dict, names: tuple[str, ...], what: str) -> dict:
    """The table's columns as arrays, in its order (strings as str, flags as bool), checked: ``names`` present,
    every column of one length. Columns beyond ``names`` are kept as they are."""
    missing = [n for n in names if n not in table]
    if missing:
        raise ParameterError(f"`study.{what}` must have the columns {', '.join(names)}; missing {', '.join(missing)}")
    sizes = {n: np.asarray(v).size for n, v in table.items()}
    if len(set(sizes.values())) > 1:
        raise ParameterError(f"`study.{what}` must have columns of one length; got {sizes}")
    out = {}
    for n, v in table.items():
        v = np.asarray(v)
        out[n] = (v if n not in names else v.astype(str) if n in _STRINGS else v.astype(bool) if n in _BOOLS
                  else v.astype(np.int64) if n in _INTS else v.astype(float))
    return out


def _results(study) -> dict:
    return _columns(study.results, _RESULTS, "results")


def _order(study, key: str, values) -> tuple[str, ...]:
    """The names of ``meta[key]`` (the study's order), else those of the table in order of appearance."""
    given = tuple((study.meta or {}).get(key) or ())
    seen = tuple(dict.fromkeys(np.asarray(values).astype(str).tolist()))
    return tuple(v for v in given if v in seen) + tuple(v for v in seen if v not in given)


def _plain_columns(cols: dict) -> dict:
    """Columns as Python values for the CSV writer: flags as "True"/"False", strings, integers, floats."""
    out = {}
    for n, v in cols.items():
        v = np.asarray(v)
        if v.dtype == bool:
            out[n] = [str(bool(b)) for b in v]
        elif v.dtype.kind in "OUS":
            out[n] = [str(x) for x in v]
        else:
            out[n] = v.tolist()
    return out


def _codes(keys) -> np.ndarray:
    """An integer per key, equal for equal keys."""
    seen: dict = {}
    return np.array([seen.setdefault(k, len(seen)) for k in keys], dtype=np.int64)


def relative_to_best(study, measure: str) -> np.ndarray:
    """Each run's ``measure`` over the best contender's on the same plant, task and condition.

    Parameters
    ----------
    study : CompareStudy
        The study (its ``results``).
    measure : str
        A lower-is-better column of the results (``score``, ``iae``, ``t95_s`` ...).

    Returns
    -------
    numpy.ndarray
        One value per results row (dimensionless, >= 1; 1 = the best): ``inf`` where the run applies but
        has no value while another contender has one, or diverged; NaN where not applicable or where no
        contender has a value on that plant, task and condition.
    """
    r = _results(study)
    validate_choice("measure", measure, _FLOAT_MEASURES)
    v, ok = r[measure], r["applicable"]
    group = _codes(zip(r["plant"], r["task"], r["condition"]))
    out = np.full(v.size, np.nan)
    for g in np.unique(group):
        sel = (group == g) & ok
        good = sel & np.isfinite(v) & ~r["diverged"]
        if not good.any():
            continue
        floor = _FLOOR * np.max(np.abs(v[good]))
        best = max(np.min(v[good]), floor)
        out[good] = 1.0 if best == 0.0 else np.maximum(v[good], floor) / best
        out[sel & ~good] = np.inf
    return out


def _medians(keys_a, keys_b, values, sel) -> dict:
    """(a, b) -> median of ``values`` over the selected rows of that pair, NaN left out (inf kept)."""
    buckets: dict = {}
    for a, b, v, s in zip(keys_a, keys_b, values, sel):
        if s and not np.isnan(v):
            buckets.setdefault((a, b), []).append(v)
    return {k: float(np.median(v)) for k, v in buckets.items()}


# -- heat maps -----------------------------------------------------------------------------------------------
_LABELS = {"score": "score J", "iae": "IAE", "t95_s": "t95", "steady_error": "steady error",
           "tracking_rms": "rms tracking error", "recovery_s": "recovery time", "air_g": "air exhausted"}


@dataclass(frozen=True)
class HeatMap:
    """One heat map of :func:`heatmap`: a measure over contenders (rows) and conditions (columns).

    Attributes
    ----------
    measure : str
        The results column.
    kind : {"relative", "raw", "count"}
        Median of each run over the best contender's (dimensionless, 1 = best; ``inf``: the median run
        failed), raw median (the measure's unit), or count of hunting runs.
    contenders, conditions : tuple of str
        Row and column names, in the study's order.
    values : numpy.ndarray
        Shape (contenders, conditions); NaN where no run applies.
    runs : numpy.ndarray
        The number of runs behind each cell (int).
    title : str
        What a cell is, for the figure.
    """

    measure: str
    kind: str
    contenders: tuple
    conditions: tuple
    values: np.ndarray
    runs: np.ndarray
    title: str


def heatmap(study, measure: str) -> HeatMap:
    """The cells of ``heatmap_<measure>.png``: each contender under each condition, over the plants and tasks.

    Parameters
    ----------
    study : CompareStudy
    measure : str
        One of :data:`HEATMAP_MEASURES`.

    Returns
    -------
    HeatMap
        A relative measure's median over the applicable runs of :func:`relative_to_best`; for
        ``overshoot_pct`` the raw median (%) of the runs that did not diverge; for ``hunting_cycles`` the
        number of applicable runs that hunted.
    """
    validate_choice("measure", measure, HEATMAP_MEASURES)
    r = _results(study)
    cons, conds = _order(study, "contenders", r["contender"]), _order(study, "conditions", r["condition"])
    kind = {"overshoot_pct": "raw", "hunting_cycles": "count"}.get(measure, "relative")
    if kind == "count":
        per = r["hunting"].astype(float)
    elif kind == "raw":
        per = np.where(r["diverged"], np.nan, r[measure])
    else:
        per = relative_to_best(study, measure)
    values, runs = np.full((len(cons), len(conds)), np.nan), np.zeros((len(cons), len(conds)), np.int64)
    for i, c in enumerate(cons):
        for j, k in enumerate(conds):
            sel = (r["contender"] == c) & (r["condition"] == k) & r["applicable"]
            x = per[sel & (r["hunting_cycles"] >= 0)] if kind == "count" else per[sel]
            x = x if kind == "count" else x[~np.isnan(x)]
            runs[i, j] = x.size
            if x.size:
                values[i, j] = np.sum(x) if kind == "count" else np.median(x)
    title = _RAW.get(measure) or (f"{_LABELS[measure]}: median over plants and tasks of each run / the best "
                                  "contender's (1.00 = best)")
    return HeatMap(measure, kind, cons, conds, values, runs, title)


def _cell(v: float, kind: str) -> str:
    """A heat map's or table's cell as text: n/a (no run), fail (inf), the value."""
    if np.isnan(v):
        return "n/a"
    if np.isinf(v):
        return "fail"
    return f"{int(v)}" if kind == "count" else f"{v:.2f}" if kind == "relative" else f"{v:.1f}"


def _plot_heatmap(hm: HeatMap, path) -> Path:
    """The heat map as PNG, its cells beside it as CSV (contender, condition, value, runs)."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    shown = hm.values.copy()
    finite = shown[np.isfinite(shown)]
    if hm.kind == "relative":
        top = float(np.clip(finite.max(), 2.0, 10.0)) if finite.size else 2.0
        shown[np.isinf(shown)] = 10.0 * top
        norm, cmap = Normalize(1.0, top), colormaps["RdYlGn_r"].with_extremes(bad="0.85", over="darkred")
    else:
        norm = Normalize(0.0, max(1.0, float(finite.max())) if finite.size else 1.0)
        cmap = colormaps["Reds"].with_extremes(bad="0.85")
    nc, nk = shown.shape
    fig, ax = _subplots(figsize=(1.0 * nk + 3.0, 0.5 * nc + 2.0))
    im = ax.imshow(np.ma.masked_invalid(shown), cmap=cmap, norm=norm, aspect="auto")
    fig.colorbar(im, ax=ax, extend="max" if hm.kind == "relative" else "neither",
                 label=_BAR_LABEL[hm.kind])
    for i in range(nc):
        for j in range(nk):
            ink = _ink(cmap, norm, shown[i, j])
            ax.text(j, i - 0.12, _cell(hm.values[i, j], hm.kind), ha="center", va="center", fontsize=8, color=ink)
            if hm.runs[i, j]:
                ax.text(j, i + 0.25, f"n={hm.runs[i, j]}", ha="center", va="center", fontsize=5.5, color=ink)
    ax.set_xticks(range(nk), hm.conditions, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(nc), hm.contenders, fontsize=8)
    fail = "; fail: the median run diverged or never settled" if hm.kind == "relative" else ""
    ax.set_title(f"{hm.title}\n(n: the runs behind a cell; grey: n/a, no run applies{fail})", fontsize=8.5)
    cols = {"contender": np.repeat(hm.contenders, nk), "condition": np.tile(hm.conditions, nc),
            "value": hm.values.ravel(), "runs": hm.runs.ravel()}
    return _save_with_data(fig, cols, path)


_BAR_LABEL = {"relative": "relative to the best (1 = best)", "raw": "overshoot (%)", "count": "runs hunting"}


def _ink(cmap, norm, value: float) -> str:
    """Black or white text, whichever reads on the cell's colour."""
    if np.isnan(value):
        return "black"
    red, green, blue, _ = cmap(norm(value))
    return "white" if 0.299 * red + 0.587 * green + 0.114 * blue < 0.5 else "black"


# -- step overlays -------------------------------------------------------------------------------------------
def _stem(plant: str) -> str:
    """A plant's name as a file stem (characters outside [A-Za-z0-9_.-] as ``_``)."""
    return "steps_" + re.sub(r"[^A-Za-z0-9_.-]+", "_", plant)


def _unit_of(r: dict, plant: str) -> str:
    rows = r["position_unit"][r["plant"] == plant]
    return str(rows[0]) if rows.size else "m"


def _plot_steps(runs: dict, plant: str, unit: str, contenders, path) -> Path:
    """Position and reference against time for each contender's nominal steps run; PNG and CSV (SI)."""
    scale, label = (100.0, "position x (cm)") if unit == "m" else (1.0, "angle (rad)")
    fig, ax = _subplots(figsize=(8.5, 4.0))
    parts = []
    names = [c for c in contenders if c in runs] + [c for c in runs if c not in contenders]
    for i, c in enumerate(names):
        t, x, ref = (np.asarray(a, float) for a in runs[c])
        ax.plot(t, x * scale, color=f"C{i}", lw=1.2, label=c)
        parts.append({"contender": np.full(t.size, c), "t_s": t, f"x_{unit}": x, f"x_ref_{unit}": ref})
    t, _, ref = runs[names[0]]
    ax.plot(t, np.asarray(ref, float) * scale, "k--", lw=0.8, label="reference")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_title(f"{plant}: nominal steps, each contender at its tuned gains (not a figure of the paper)",
                 fontsize=9.5)
    return _save_with_data(fig, _stack(parts), path)


# -- the verdict ---------------------------------------------------------------------------------------------
def _ratio(a: float, b: float) -> float:
    """a / b for relative scores (>= 1 or inf): two failures tie."""
    if np.isinf(a) and np.isinf(b):
        return 1.0
    return a / b


def _x(ratio: float) -> str:
    """A ratio as "1.40x (+40 %)" (or "fails" for inf)."""
    if np.isinf(ratio):
        return "fails where the other does not"
    return f"{ratio:.2f}x ({(ratio - 1.0) * 100:+.0f} %)"


def _paired(r: dict, rel: np.ndarray, sel: np.ndarray, column: str, key, contenders) -> tuple[str, float] | None:
    """The other contender the integral action trails most at ``r[column] == key`` and the ratio of the two
    medians, each pair compared on the runs (plant, task, condition) both have (None: no such pair).

    A contender run on fewer plants (the policy) is so compared on its own plants only."""
    out = _paired_all(r, rel, sel, column, key, contenders)
    if not out:
        return None
    best = max(out, key=out.get)
    return best, out[best]


def _paired_all(r: dict, rel: np.ndarray, sel: np.ndarray, column: str, key, contenders) -> dict:
    """Other contender -> the integral's median over its median, on the runs both have (see :func:`_paired`)."""
    here = sel & (r[column] == key) & ~np.isnan(rel)
    mine = {(p, t, k): v for p, t, k, c, v, h in zip(r["plant"], r["task"], r["condition"], r["contender"], rel, here)
            if h and c == INTEGRAL}
    out = {}
    for c in contenders:
        if c == INTEGRAL:
            continue
        pairs = [(mine[tuple(g)], v) for *g, cc, v, h in zip(r["plant"], r["task"], r["condition"], r["contender"], rel, here)
                 if h and cc == c and tuple(g) in mine]
        if pairs:
            a, b = np.array(pairs).T
            out[c] = _ratio(float(np.median(a)), float(np.median(b)))
    return out


def _steps_why(r: dict, plant: str, best: str) -> str:
    """The nominal steps' t95 and overshoot of the integral action against ``best`` on ``plant``, if measured."""
    sel = (r["plant"] == plant) & (r["task"] == "steps") & (r["condition"] == "nominal") & r["applicable"]
    mine, theirs = sel & (r["contender"] == INTEGRAL), sel & (r["contender"] == best)
    if not (mine.any() and theirs.any()):
        return ""
    a, b = (float(r["t95_s"][m][0]) for m in (mine, theirs))
    oa, ob = (float(r["overshoot_pct"][m][0]) for m in (mine, theirs))
    return f"; its steps: t95 {_num(a, 2)} s against {_num(b, 2)} s, overshoot {_num(oa, 1)} % against {_num(ob, 1)} %"


def _num(v: float, digits: int) -> str:
    return "n/a" if np.isnan(v) else "inf" if np.isinf(v) else f"{v:.{digits}f}"


def _nominal_verdict(r: dict, rel: np.ndarray, plants, contenders) -> list[str]:
    nom = (r["condition"] == "nominal") & r["applicable"]
    found = [(p, vs) for p in plants if (vs := _paired(r, rel, nom, "plant", p, contenders)) is not None]
    if not found:
        return ["No plant has the integral action and another contender measured at the nominal condition."]
    good = [f"{p} ({q:.2f}x {best})" for p, (best, q) in found if q <= 1.0 + TOLERANCE]
    bad = sorted(((q, p, best) for p, (best, q) in found if q > 1.0 + TOLERANCE), reverse=True)
    lines = [f"At the nominal condition (the tuning objective itself, on the runs it was tuned on) the integral "
             f"action is within {TOLERANCE * 100:g} % of the best other contender's score J on {len(good)} of "
             f"{len(found)} plants"
             + (f" ({', '.join(good)})." if good else ".")]
    if bad:
        winners = Counter(best for _, _, best in bad)
        (q_hi, p_hi, b_hi), (q_lo, p_lo, b_lo) = bad[0], bad[-1]
        lead = "Elsewhere it" if good else "It"
        span = (f"{lead} trails by {_x(q_hi)} ({p_hi}, behind {b_hi})" if len(bad) == 1 else
                f"{lead} trails by {_x(q_lo)} ({p_lo}, behind {b_lo}) to {_x(q_hi)} ({p_hi}, behind {b_hi}); "
                "the best other contender there is " + ", ".join(f"{c} on {n}" for c, n in winners.most_common())
                + " plant(s)")
        lines.append(f"{span}. Its largest gap, on {p_hi}{_steps_why(r, p_hi, b_hi)}.")
    return lines


def _robust_verdict(r: dict, rel: np.ndarray, conditions, contenders) -> list[str]:
    sel = (r["condition"] != "nominal") & r["applicable"]
    found = [(k, vs) for k in conditions
             if k != "nominal" and (vs := _paired(r, rel, sel, "condition", k, contenders)) is not None]
    if not found:
        return []
    good = [k for k, (_, q) in found if q <= 1.0 + TOLERANCE]
    lines = [f"With the nominal gains kept, its median relative score on the steps task is within "
             f"{TOLERANCE * 100:g} % of the best other contender's under {len(good)} of {len(found)} perturbed "
             f"conditions{' (' + ', '.join(good) + ')' if good else ''}."]
    drift = _drift(r, rel, found, contenders)
    if drift:
        lo, hi = min(drift), max(drift)
        lines.append(f"Against its nominal standing on the same plants and the same contender, a perturbation "
                     f"changes that ratio by {lo[0]:.2f}x ({lo[1]}, against {lo[2]}) to {hi[0]:.2f}x ({hi[1]}, "
                     f"against {hi[2]}); below 1 it gains ground, above 1 it loses more than at nominal.")
    return lines


def _drift(r: dict, rel: np.ndarray, found, contenders) -> list[tuple[float, str, str]]:
    """(ratio under the condition / ratio at nominal on the plants that condition applies to, condition, rival)."""
    out = []
    for k, (rival, q) in found:
        plants = set(r["plant"][(r["condition"] == k) & r["applicable"] & (r["contender"] == INTEGRAL)])
        nom = (r["condition"] == "nominal") & r["applicable"] & np.isin(r["plant"], list(plants))
        q0 = _paired_all(r, rel, nom, "condition", "nominal", contenders).get(rival)
        if q0 and np.isfinite(q0) and np.isfinite(q):
            out.append((q / q0, k, rival))
    return out


def _gain_names(gains: dict) -> dict:
    """Contender -> the set of gain names its rows of the gains table give (``k_p=...`` -> ``k_p``)."""
    out: dict = {}
    for c, text in zip(gains["contender"], gains["gains"]):
        out.setdefault(c, set()).update(re.findall(r"([A-Za-z_]\w*)\s*=", text))
    return out


def _hunting_verdict(r: dict, gains: dict, conditions, contenders) -> list[str]:
    names = _gain_names(gains)
    pd = [c for c in contenders if c != INTEGRAL and names.get(c, set()) & set(PD_GAIN_NAMES)]
    ok = r["applicable"]
    count = Counter((k, c) for k, c, h, a in zip(r["condition"], r["contender"], r["hunting"], ok) if h and a)
    if not count:
        return ["No run hunted (no limit cycle detected)."]
    runs = Counter(c for c, a, n in zip(r["contender"], ok, r["hunting_cycles"]) if a and n >= 0)
    total = {c: sum(count[(k, c)] for k in conditions) for c in contenders}
    each = ", ".join(f"{c} {total[c]} of {runs[c]}" for c in contenders if runs[c])
    lines = [f"Runs that hunted (a sustained limit cycle about a level, in the steps and load runs): {each}."]
    gaps = sorted(((max(count[(k, c)] for c in pd) - count[(k, INTEGRAL)], k) for k in conditions if pd),
                  reverse=True)
    gaps = [(g, k) for g, k in gaps if g > 0][:2]
    if gaps:
        lines.append("The contenders with a P or D term hunt most, against the integral action, under "
                     + " and ".join(f"{k} (" + ", ".join(f"{c} {count[(k, c)]}" for c in pd
                                                         if count[(k, c)] > count[(k, INTEGRAL)])
                                    + f"; integral {count[(k, INTEGRAL)]})" for _, k in gaps) + ".")
    return lines


OVERSHOOT_POINTS = 1.0
"""The integral's overshoot is "as good" within this many percentage points of the best's (a ratio to a best
of 0.01 % would say nothing)."""
_OTHER_MEASURES = {"recovery_s": "recovery time",
                   "air_g": "air exhausted", "tracking_rms": "rms tracking error"}
"""Measures besides the score that the verdict checks for where the integral action is as good."""


def _overshoot_pairs(r: dict) -> list[bool]:
    """Per nominal steps run of the integral action: its overshoot within OVERSHOOT_POINTS of the best's."""
    sel = (r["condition"] == "nominal") & r["applicable"] & (r["task"] == "steps") & ~r["diverged"]
    out = []
    for p in dict.fromkeys(r["plant"][sel]):
        here = sel & (r["plant"] == p)
        mine = here & (r["contender"] == INTEGRAL)
        if mine.any() and np.isfinite(r["overshoot_pct"][here]).any():
            out.append(bool(r["overshoot_pct"][mine][0] <= np.nanmin(r["overshoot_pct"][here]) + OVERSHOOT_POINTS))
    return out


def _other_measures_verdict(study, r: dict) -> list[str]:
    """On how many nominal (plant, task) pairs the integral action is within the tolerance of the best, by measure."""
    nom = (r["condition"] == "nominal") & r["applicable"] & (r["contender"] == INTEGRAL)
    parts = []
    for measure, label in _OTHER_MEASURES.items():
        rel = relative_to_best(study, measure)[nom]
        rel = rel[~np.isnan(rel)]
        if rel.size:
            parts.append(f"{label} on {int(np.sum(rel <= 1.0 + TOLERANCE))} of {rel.size}")
    over = _overshoot_pairs(r)
    if over:
        parts.insert(0, f"overshoot (within {OVERSHOOT_POINTS:g} point) on {sum(over)} of {len(over)}")
    if not parts:
        return []
    steps = nom & (r["task"] == "steps") & np.isfinite(r["steady_error"])
    worst = []
    for unit, scale, name in (("m", 1e3, "mm"), ("rad", 1e3, "mrad")):
        sel = steps & (r["position_unit"] == unit)
        if sel.any():
            k = np.flatnonzero(sel)[np.argmax(r["steady_error"][sel])]
            worst.append(f"{r['steady_error'][k] * scale:.3g} {name} ({r['plant'][k]})")
    tail = (f" Its largest steady error after a nominal step is {' and '.join(worst)} (the others' are in the "
            "nominal steps table)." if worst else "")
    return [f"By the other measures (nominal plant, plant and task pairs where the integral action is within "
            f"{TOLERANCE * 100:g} % of the best or is the best): {'; '.join(parts)}." + tail]


def _sine_tasks(tasks) -> list[tuple[float, str]]:
    """(frequency Hz, task) of the sinusoid tasks (``sine_<f>Hz``), by frequency."""
    found = [(float(m.group(1)), t) for t in tasks if (m := _SINE.fullmatch(t))]
    return sorted(found)


def _tracking_verdict(r: dict, study, tasks, contenders) -> list[str]:
    rel = relative_to_best(study, "tracking_rms")
    sel = (r["condition"] == "nominal") & r["applicable"]
    found = [(f, vs) for f, t in _sine_tasks(tasks) if (vs := _paired(r, rel, sel, "task", t, contenders)) is not None]
    if not found:
        return []
    ratios = [vs[1] for _, vs in found]
    each = ", ".join(f"{_ratio_text(vs)} at {f:g} Hz" for f, vs in found)
    if all(q <= 1.0 + TOLERANCE for q in ratios):
        how = f": within {TOLERANCE * 100:g} % at every frequency"
    elif len(found) > 1 and all(b > a for a, b in zip(ratios, ratios[1:])):
        how = ": it grows with the frequency, the phase lag of an integral action with no proportional term"
    else:
        how = ""
    return [f"In sinusoid tracking (nominal) the integral's rms error is {each}{how}."]


def _ratio_text(vs: tuple[str, float]) -> str:
    best, q = vs
    return f"missing (failed) where {best}'s is not" if np.isinf(q) else f"{q:.2f}x the best other's ({best})"


def _divergence_verdict(r: dict, conditions, contenders) -> list[str]:
    count = Counter((c, k) for c, k, d, a in zip(r["contender"], r["condition"], r["diverged"], r["applicable"])
                    if d and a)
    if not count:
        return ["No run diverged."]
    items = []
    for c in contenders:
        by = [(k, count[(c, k)]) for k in conditions if count[(c, k)]]
        if by:
            items.append(f"{c} in {sum(n for _, n in by)} ({', '.join(f'{k}: {n}' for k, n in by)})")
    mine = "" if any(c == INTEGRAL for c, _ in count) else "; the integral action in none"
    return [f"Runs diverged: {'; '.join(items)}{mine}."]


def verdict(study) -> list[str]:
    """The verdict in a few sentences, each computed from the study's tables.

    Where the integral action (contender :data:`INTEGRAL`) is as good as or better than the best other
    contender (its median relative score within :data:`TOLERANCE`), per plant at the nominal condition and
    per robustness condition over the plants; where it is not, by how much; and what the data show as
    causes: hunting of the contenders with a P or D term (:data:`PD_GAIN_NAMES`), the growth of the
    integral's tracking error with the sinusoid's frequency, divergence.

    Parameters
    ----------
    study : CompareStudy

    Returns
    -------
    list of str
        Sentences (markdown), in that order.
    """
    r = _results(study)
    contenders = _order(study, "contenders", r["contender"])
    if INTEGRAL not in contenders:
        return [f"No contender is the integral action ({INTEGRAL!r}): the study says nothing about it."]
    gains = _columns(study.gains, _GAINS, "gains")
    conditions, plants = _order(study, "conditions", r["condition"]), _order(study, "plants", r["plant"])
    rel = relative_to_best(study, "score")
    return (_nominal_verdict(r, rel, plants, contenders) + _robust_verdict(r, rel, conditions, contenders)
            + _other_measures_verdict(study, r) + _hunting_verdict(r, gains, conditions, contenders)
            + _tracking_verdict(r, study, _order(study, "tasks", r["task"]), contenders)
            + _divergence_verdict(r, conditions, contenders))


# -- the markdown --------------------------------------------------------------------------------------------
def _has_pyarrow() -> bool:
    return importlib.util.find_spec("pyarrow") is not None


def _meta(study, key: str, default=None):
    return (study.meta or {}).get(key, default)


def _fnum(v, fmt: str) -> str:
    return "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else format(v, fmt)


def _method_lines(study, r: dict, gains: dict) -> list[str]:
    m = lambda k: _meta(study, k)  # noqa: E731
    cons = _order(study, "contenders", r["contender"])
    sizes = [len(_order(study, k, r[c])) for k, c in (("plants", "plant"), ("tasks", "task"),
                                                       ("conditions", "condition"))]
    text = (f"Each contender ({', '.join(cons)}) is tuned on each plant's nominal model by the same optimiser "
            f"with the same budget of {_fnum(m('budget'), 'd')} simulations (seed {_fnum(m('seed'), 'd')}), "
            f"for the same objective, {m('objective') or 'n/a'} (a simulated gain margin of "
            f"{_fnum(m('margin'), 'g')}); every run keeps the gains tuned on the nominal "
            f"plant. {sizes[0]} plants, {sizes[1]} tasks, {sizes[2]} conditions ({r['plant'].size} rows); "
            f"{_fnum(m('simulations'), 'd')} simulations in {_fnum(m('elapsed_s'), '.1f')} s "
            f"({_fnum(m('tuning_s'), '.1f')} s tuning, {_fnum(m('evaluation_s'), '.1f')} s evaluation).")
    if m("quick"):
        text += " A quick study (a subset of plants and tasks)."
    if m("policy"):
        text += f" Learned policy: `{m('policy')}`."
    return ["## Controller comparison", "", text, "", _budget_line(gains), ""]


def _budget_line(gains: dict) -> str:
    """Whether every contender spent its budget; the rows that did not, with their note."""
    off = [(p, c, n, b, note) for p, c, n, b, note in zip(gains["plant"], gains["contender"], gains["simulations"],
                                                         gains["budget"], gains["note"]) if n != b]
    if not off:
        return (f"Tuning simulations: every contender used its full budget on every plant "
                f"({gains['plant'].size} tunings).")
    listed = "; ".join(f"{c} on {p}: {n} of {b}" + (f" ({note})" if note else "") for p, c, n, b, note in off)
    return f"Tuning simulations that differ from the budget: {listed}."


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def _gain_lines(gains: dict) -> list[str]:
    rows = [[p, c, g, f"{j:.4g}", str(n), str(a), str(b), note] for p, c, g, j, n, a, b, note in
            zip(*(gains[k] for k in _GAINS))]
    return ["### Tuned gains", "", "J: the objective at the tuned gains (s); simulations: spent by the tuning "
            "(admissible: of those, within the stability margin). Data: `gains.csv`.", "",
            *_table(["plant", "contender", "gains", "J", "simulations", "admissible", "budget", "note"], rows), ""]


def _nominal_lines(study, r: dict, rel: np.ndarray) -> list[str]:
    plants, cons = _order(study, "plants", r["plant"]), _order(study, "contenders", r["contender"])
    nom = (r["condition"] == "nominal") & r["applicable"]
    med = _medians(r["plant"], r["contender"], rel, nom)
    steps = nom & (r["task"] == "steps")
    rows = []
    for c in cons:
        cells = []
        for p in plants:
            j = r["score"][steps & (r["plant"] == p) & (r["contender"] == c)]
            raw = _num(float(j[0]), 3) if j.size else "n/a"
            cells.append(f"{raw} ({_cell(med.get((p, c), np.nan), 'relative')})")
        rows.append([c, *cells])
    return ["### Nominal plants", "", "Each cell: the score J (s) of the steps task, and in brackets J relative "
            "to the best contender on that plant (1.00 = best; fail: the run diverged). This is the tuning "
            "objective itself, on the runs it was tuned on: the contenders with more gains (whose boxes "
            "contain the integral law) can only match or beat it here; the other tasks and the perturbed "
            "conditions are where the gains meet what they were not tuned for.", "", *_table(["contender", *plants], rows), ""] + _steps_lines(study, r)


def _steps_lines(study, r: dict) -> list[str]:
    sel = (r["condition"] == "nominal") & (r["task"] == "steps") & r["applicable"]
    rows = []
    for p in _order(study, "plants", r["plant"]):
        for c in _order(study, "contenders", r["contender"]):
            i = np.flatnonzero(sel & (r["plant"] == p) & (r["contender"] == c))
            if i.size:
                k, milli = i[0], "mm" if r["position_unit"][i[0]] == "m" else "mrad"
                rows.append([p, c, _num(r["overshoot_pct"][k], 2), _num(r["t95_s"][k], 2),
                             f"{_num(r['steady_error'][k] * 1e3, 3)} {milli}", _num(r["iae"][k], 4),
                             "yes" if r["hunting"][k] else "no", "yes" if r["diverged"][k] else "no"])
    head = ["plant", "contender", "overshoot (%)", "t95 (s)", "steady error", "IAE (unit s)", "hunting", "diverged"]
    return ["The nominal steps (worst step's overshoot, slowest step's t95, n/a: a step never settled; largest "
            "steady error; IAE in m s or rad s):", "", *_table(head, rows), ""]


def _matrix_lines(hm: HeatMap, kind: str) -> list[str]:
    rows = []
    for i, c in enumerate(hm.contenders):
        if kind == "count":
            rows.append([c, *(f"{_cell(v, 'count')}/{n}" if n else "n/a" for v, n in zip(hm.values[i], hm.runs[i]))])
        else:
            rows.append([c, *(_cell(v, "relative") for v in hm.values[i])])
    return _table(["contender", *hm.conditions], rows)


def _robust_lines(study) -> list[str]:
    return ["### Robustness", "", "Median over the plants of the score J of the steps task relative to the best "
            "contender on the same plant and condition (1.00 = best), the gains tuned on the nominal plant "
            "(the nominal column is the tuning objective itself):", "", *_matrix_lines(heatmap(study, "score"), "relative"), "",
            "### Hunting", "", "Runs that hunted (a sustained limit cycle about a level: the steps task, and the load task after the "
            "release) over the runs where it was measured:", "",
            *_matrix_lines(heatmap(study, "hunting_cycles"), "count"), ""]


_KEYS = (("plants", "plant"), ("contenders", "contender"), ("tasks", "task"), ("conditions", "condition"))


def _span(study, r: dict, idx) -> str:
    """Which plants, contenders, tasks and conditions the rows ``idx`` cover ("every ..." where all)."""
    parts = []
    for key, col in _KEYS:
        seen = tuple(dict.fromkeys(r[col][idx].tolist()))
        parts.append(f"every {col}" if set(seen) == set(_order(study, key, r[col])) and len(seen) > 1
                     else f"{col} {', '.join(seen)}")
    return "; ".join(parts)


def _grouped_notes(study, r: dict, sel) -> list[str]:
    notes: dict = {}
    for i in np.flatnonzero(sel):
        notes.setdefault(r["note"][i] or "(no note given)", []).append(i)
    return [f"- {note}: {len(idx)} runs ({_span(study, r, np.asarray(idx))})" for note, idx in notes.items()]


def _na_lines(study, r: dict) -> list[str]:
    na = _grouped_notes(study, r, ~r["applicable"])
    other = _grouped_notes(study, r, r["applicable"] & (r["note"] != ""))
    lines = ["### Not applicable", "", *(na or ["Every run of the matrix applies."]), ""]
    if other:
        lines += ["Notes on runs that did run:", "", *other, ""]
    return lines


def _figure_lines(study, r: dict, prefix: str) -> list[str]:
    lines = ["### Figures", "", "Heat maps: rows are contenders, columns conditions; each cell the median over "
             "the plants and tasks where the run applies, relative to the best contender of each plant, task and "
             "condition (1.00 = best) but for the overshoot (raw median, %) and hunting (count of runs); grey "
             "cells: n/a. Each map's cells are in the CSV of the same stem.", ""]
    for m in HEATMAP_MEASURES:
        lines += [f"![heat map: {m}]({prefix}heatmap_{m}.png)", ""]
    for p in _overlay_plants(study):
        lines += [f"![nominal steps on {p}]({prefix}{_stem(p)}.png)", ""]
    return lines


def _overlay_plants(study) -> list[str]:
    """Plants with at least one overlay run, in the study's order."""
    runs = study.overlays or {}
    plants = _order(study, "plants", np.array(list(runs), dtype=str))
    return [p for p in plants if runs.get(p)]


def _data_lines(parquet: bool) -> list[str]:
    table = ("`compare.csv` and `compare.parquet`" if parquet else
             "`compare.csv` (for `compare.parquet` too, install pyarrow: `pip install 'mckibben[parquet]'`)")
    return [f"Data: the results, one row per plant, contender, task and condition, in {table}; the tuned gains "
            "in `gains.csv`; each step overlay's traces in the CSV of its stem (SI: m or rad, s).", ""]


def compare_lines(study, figures_prefix: str = "", *, parquet: bool | None = None) -> list[str]:
    """The markdown of the "Controller comparison" section.

    Parameters
    ----------
    study : CompareStudy
    figures_prefix : str
        Put before each figure's file name (``"compare/"`` where the figures lie in a subfolder).
    parquet : bool, optional
        Whether ``compare.parquet`` is written (default: whether pyarrow is installed).

    Returns
    -------
    list of str
        The section's lines: the method, the verdict, the tuned gains, the nominal tables, robustness,
        hunting, what does not apply and the figures.
    """
    r = _results(study)
    gains = _columns(study.gains, _GAINS, "gains")
    rel = relative_to_best(study, "score")
    parquet = _has_pyarrow() if parquet is None else parquet
    return (_method_lines(study, r, gains) + ["### Verdict", "", " ".join(verdict(study)), ""]
            + _gain_lines(gains) + _nominal_lines(study, r, rel) + _robust_lines(study) + _na_lines(study, r)
            + _figure_lines(study, r, figures_prefix) + _data_lines(parquet))


def write_compare(study, out_dir) -> Path:
    """Write the study's files into ``out_dir``; return the path of ``compare.md``.

    Files: ``compare.csv`` and ``compare.parquet`` (the results; Parquet only where pyarrow is installed),
    ``gains.csv``, ``heatmap_<measure>.png`` for each of :data:`HEATMAP_MEASURES` (with its cells as
    CSV), ``steps_<plant>.png`` (with its traces as CSV) for each plant with overlays, and ``compare.md``
    (:func:`compare_lines`).

    Parameters
    ----------
    study : CompareStudy
    out_dir : path-like
        Created if needed.

    Raises
    ------
    ParameterError
        A table misses a column or has columns of different lengths.
    OutputError
        ``out_dir`` cannot be created or written.
    """
    r = _results(study)
    gains = _columns(study.gains, _GAINS, "gains")
    out = output_dir(out_dir)
    write_csv(_plain_columns(r), out / "compare.csv", float_format="")
    parquet = _has_pyarrow()
    if parquet:
        write_parquet(_plain_parquet(r), out / "compare.parquet", metadata={"study": _plain(study.meta or {})})
    write_csv(_plain_columns(gains), out / "gains.csv", float_format="")
    for m in HEATMAP_MEASURES:
        _plot_heatmap(heatmap(study, m), out / f"heatmap_{m}.png")
    cons = _order(study, "contenders", r["contender"])
    for p in _overlay_plants(study):
        _plot_steps(study.overlays[p], p, _unit_of(r, p), cons, out / f"{_stem(p)}.png")
    md = out / "compare.md"
    md.write_text("\n".join(compare_lines(study, parquet=parquet)) + "\n")
    return md


def _plain_parquet(r: dict) -> dict:
    """The results as Parquet columns: flags as booleans, the rest as in the table."""
    return {n: ([str(x) for x in v] if np.asarray(v).dtype.kind in "OUS" else v) for n, v in r.items()}


def _plain(o):
    """``o`` with numpy scalars and tuples made JSON-friendly (for the Parquet file's metadata)."""
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.generic):
        return o.item()
    return o if isinstance(o, (str, int, float, bool)) or o is None else str(o)


def claim_row(study):
    """The paper-vs-ours row of the claim under test: a single integral action is robust and accurate.

    The paper compares it with no other controller; the row gives, from the study's tables, how the
    integral action's nominal score J compares with the best other contender's and how often each hunts.
    """
    from .paper import DIFFERS, PARTLY, Verdict

    r = _results(study)
    rel = relative_to_best(study, "score")
    nom = (r["condition"] == "nominal") & r["applicable"]
    contenders = _order(study, "contenders", r["contender"])
    ratios = [vs[1] for p in _order(study, "plants", r["plant"]) if (vs := _paired(r, rel, nom, "plant", p, contenders))]
    ok = r["applicable"]
    measured = ok & (r["hunting_cycles"] >= 0)
    hunt = {c: int(np.sum(r["hunting"] & measured & (r["contender"] == c))) for c in contenders}
    runs = {c: int(np.sum(measured & (r["contender"] == c))) for c in contenders}
    within = sum(q <= 1.0 + TOLERANCE for q in ratios)
    ours = (f"equal tuning budget, {len(ratios)} plants: the integral's nominal score J is within "
            f"{TOLERANCE * 100:g} % of the best other contender's on {within}"
            + (f", {min(ratios):.2f}x to {max(ratios):.2f}x the best" if ratios else "")
            + "; runs hunting: " + ", ".join(f"{c} {hunt[c]}/{runs[c]}" for c in contenders if runs[c]))
    verdict_code = PARTLY if within * 2 >= len(ratios) else DIFFERS
    found = [vs for p in _order(study, "plants", r["plant"]) if (vs := _paired(r, rel, nom, "plant", p, contenders))]
    winners = Counter(best for best, q in found if q > 1.0 + TOLERANCE)
    rate = {c: hunt[c] / runs[c] for c in contenders if runs[c]}
    fewest = min(rate.values()) if rate else math.nan
    why = ("ahead of it at nominal: " + (", ".join(f"{c} on {n} plant(s)" for c, n in winners.most_common())
                                          if winners else "no contender")
           + f"; its share of hunting runs {rate.get(INTEGRAL, math.nan):.2f} against the fewest's {fewest:.2f}"
           + " (see the Controller comparison section)")
    return Verdict("A single integral action is robust and accurate without P or D terms", "Section 2.3, Conclusion",
                   "claimed; compared with no other controller", ours, verdict_code, why)


def compare_section(out, bar=None, **settings) -> tuple[list[str], list]:
    """Run the study (``settings`` go to :func:`mckibben.experiments.compare.run_study`), write its files into
    ``out/compare`` and return the report's markdown lines (figures under ``compare/``) and its paper-vs-ours row.
    ``bar``: the reproduce progress bar (or None)."""
    from ..experiments.compare import run_study

    def tick(done, total, label):
        if bar is not None:
            bar.set_postfix_str(f"compare: {label} ({done}/{total})")

    study = run_study(progress=tick, **settings)
    if bar is not None:
        bar.update()
    write_compare(study, Path(out) / "compare")
    if bar is not None:
        bar.update()
    return compare_lines(study, "compare/"), [claim_row(study)]
