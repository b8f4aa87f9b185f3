"""Figures: the paper's numbering, a CSV beside every figure, axes that show the data, no global state."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import mckibben as mk
from mckibben.experiments import fig1
from mckibben.experiments.section3 import PerturbationRun, SineExperiment, SineRun, StepExperiment, StepRun
from mckibben.report import figures

# The paper's numbering, read off its captions (Tondu 2014, Figs. 1-10): file stem -> number.
# Figs. 6b/6d, 7b, 8b are the close-ups of 6a/6c, 7a, 8a; 9b and 10d the manual perturbations;
# 10c compares the tracking errors of the plastic and metal muscles.
PAPER_NUMBERING = {
    "fig1a": "Fig. 1a", "fig1b": "Fig. 1b", "fig1c": "Fig. 1c", "fig1d": "Fig. 1d",
    "fig4a": "Fig. 4a",
    "fig6a": "Fig. 6a", "fig6b": "Fig. 6b", "fig6c": "Fig. 6c", "fig6d": "Fig. 6d",
    "fig7a": "Fig. 7a", "fig7b": "Fig. 7b", "fig8a": "Fig. 8a", "fig8b": "Fig. 8b",
    "fig9a": "Fig. 9a", "fig9b": "Fig. 9b",
    "fig10a": "Fig. 10a", "fig10b": "Fig. 10b", "fig10c": "Fig. 10c", "fig10d": "Fig. 10d",
}
NOT_IN_PAPER = {"perturbation_plastic", "stability_map", "stability_near_363", "twin_rayon_steps",
                "twin_metal_steps", "joint_steps", "joint_sines", "joint_perturbation", "joint_stiffness",
                "joint_stability_map"}


def _res(t, x, x_ref, *, u=None, extras=None):
    """A stand-in for SimulationResult with the arrays the figures read (s, m, [0, 1])."""
    return SimpleNamespace(t=t, x=x, x_ref=x_ref, u=np.zeros_like(t) if u is None else u, extras=extras or {})


def _step_experiment(offset_m=1e-6, loads=(0.5, 2.0)):
    """Low 1 cm to 2 s, high 5 cm to 6 s, low to 8 s; the high level reached within ``offset_m``."""
    t = np.linspace(0.0, 8.0, 801)
    lo, hi = 0.01, 0.05
    ref = np.where((t >= 2.0) & (t < 6.0), hi, lo)
    runs = []
    for k, load in enumerate(loads):
        x = np.where((t >= 2.0) & (t < 6.0), hi - (k + 1) * offset_m, lo)
        runs.append(StepRun(load, _res(t, x, ref), None, (k + 1) * offset_m, 0.1, 0.0, None, None))
    return StepExperiment("steps", "metal", (lo, hi), 40.0, (2.0, 6.0, 8.0), tuple(runs))


def _sine_experiment(preset="metal", loads=(0.5, 1.0, 2.0)):
    t = np.linspace(0.0, 10.0, 501)
    ref = 0.03 - 0.02 * np.cos(2 * np.pi * 0.2 * t)
    runs = []
    for load in loads:
        x = ref - 0.001 * load * np.sin(2 * np.pi * 0.2 * t)
        sel = t >= 0.0
        e = (ref - x)[sel]
        runs.append(SineRun(load, _res(t, x, ref), t[sel], e, float(e.min()), float(e.max()), True, 0.1, None))
    return SineExperiment("sine", preset, 0.2, (0.01, 0.05), 60.0, tuple(runs), 1.5)


def _perturbation():
    t = np.linspace(0.0, 10.0, 1001)
    ref = 0.03 + 0.01 * np.sin(t)
    dev = np.where((t > 4.0) & (t < 7.0), 0.005, 0.0)
    return PerturbationRun("metal", 1.0, (4.0, 7.0), _res(t, ref + dev, ref), _res(t, ref, ref), dev,
                           0.005, 0.5, 0.1, 2, True, 0)


def _curve_panel(name):
    t = np.linspace(0.0, 5.0, 51)
    curves = tuple(fig1.Curve(f"k_I = {k}", "k_i", k, _res(t, 0.07 * (1 - np.exp(-k * t)), np.full_like(t, 0.07)),
                              None) for k in (2.0, 5.0))
    return fig1.Figure1Panel(name, "experiment's own title", curves)


def _twin_steps():
    t = np.linspace(0.0, 4.0, 41)
    return [SimpleNamespace(load_kg=m, result=_res(t, 0.02 + 0.0 * t, np.full_like(t, 0.02),
                                                   extras={"p_muscle_bar": 0.5 * m + 0 * t})) for m in (1.0, 5.0)]


def _friction_fit():
    segs = [SimpleNamespace(speed=v, force=100 + 50 * v, force_std=1.0) for v in (0.05, 0.1, 0.2)]
    return SimpleNamespace(segments=segs, fs_N=100.0, fk_N=300.0, vk_mps=0.12,
                           force=lambda v: 100 + 50 * np.asarray(v))


# stem -> (draw into tmp_path, expected CSV columns or None where the caller writes the CSV)
DRAW = {
    "fig1a": (lambda p: figures.plot_panel(_curve_panel("fig1a"), p), None),
    "fig1c": (lambda p: figures.plot_panel(fig1.fig1c(n=21), p), None),
    "fig4a": (lambda p: figures.plot_friction_fit(_friction_fit(), p, normal_force_N=400.0, data_csv=True,
                                                  title=figures.paper_figure("fig4a").title),
              ["speed_mps", "friction_force_N", "friction_force_std_N", "fitted_force_N",
               "friction_coefficient", "fitted_coefficient"]),
    "fig6a": (lambda p: figures.plot_step_experiment(_step_experiment(), p), ["load_kg", "t_s", "x_m", "x_d_m"]),
    "fig6b": (lambda p: figures.plot_step_experiment(_step_experiment(), p, closeup=True),
              ["load_kg", "t_s", "error_m"]),
    "fig7a": (lambda p: figures.plot_step_experiment(_step_experiment(), p), ["load_kg", "t_s", "x_m", "x_d_m"]),
    "fig8b": (lambda p: figures.plot_step_experiment(_step_experiment(), p, closeup=True),
              ["load_kg", "t_s", "error_m"]),
    "fig9a": (lambda p: figures.plot_sine_experiment(_sine_experiment("rayon"), p),
              ["load_kg", "t_s", "x_m", "x_d_m"]),
    "fig10b": (lambda p: figures.plot_sine_experiment(_sine_experiment(), p, load_kg=1.0),
               ["load_kg", "t_s", "x_m", "x_d_m"]),
    "fig10c": (lambda p: figures.plot_sine_errors([_sine_experiment("plastic"), _sine_experiment("metal")], p),
               ["muscle", "load_kg", "t_s", "error_m"]),
    "fig9b": (lambda p: figures.plot_perturbation(_perturbation(), p),
              ["t_s", "x_m", "x_undisturbed_m", "x_d_m", "deviation_m", "load_held"]),
    "fig10d": (lambda p: figures.plot_perturbation(_perturbation(), p),
               ["t_s", "x_m", "x_undisturbed_m", "x_d_m", "deviation_m", "load_held"]),
    "perturbation_plastic": (lambda p: figures.plot_perturbation(_perturbation(), p),
                             ["t_s", "x_m", "x_undisturbed_m", "x_d_m", "deviation_m", "load_held"]),
    "twin_rayon_steps": (lambda p: figures.plot_twin_steps(_twin_steps(), p, detail="2 -> 9 cm"),
                         ["load_kg", "t_s", "x_m", "x_d_m", "p_muscle_bar"]),
    "stability_near_363": (lambda p: figures.plot_near_bound(
        {"no lag": _res(np.linspace(0, 1, 11), np.full(11, 0.07), np.full(11, 0.07))}, p, x_max=0.1,
        detail="k_I = 363"), ["curve", "t_s", "x_m", "x_d_m", "u"]),
}


@pytest.fixture
def drawn(monkeypatch):
    """Keep every figure the module saves, to read its axes."""
    kept = []
    save = figures._save

    def keep(fig, path):
        kept.append(fig)
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", keep)
    return kept


def _title(fig) -> str:
    if fig._suptitle is not None:
        return fig._suptitle.get_text()
    return fig.axes[0].get_title()


def test_public_names_exist():
    assert [n for n in figures.__all__ if not hasattr(figures, n)] == []


def test_table_follows_the_papers_numbering():
    table = {f.stem: f.number for f in figures.PAPER_FIGURES}
    assert {s: n for s, n in table.items() if n} == PAPER_NUMBERING
    assert {s for s, n in table.items() if not n} == NOT_IN_PAPER
    for f in figures.PAPER_FIGURES:
        assert f.title.startswith(f"{f.number}: ") if f.number else f.title.endswith("(not a figure of the paper)")


@pytest.mark.parametrize("stem", sorted(DRAW))
def test_title_file_name_and_csv_match_the_papers_figure(stem, tmp_path, drawn):
    draw, columns = DRAW[stem]
    png = draw(tmp_path / f"{stem}.png")
    assert png == tmp_path / f"{stem}.png" and png.read_bytes()[:4] == b"\x89PNG"
    title = _title(drawn[-1])
    if stem in PAPER_NUMBERING:
        assert title.startswith(PAPER_NUMBERING[stem] + ":"), title
    else:
        assert "not a figure of the paper" in title and not title.startswith("Fig.")
    if columns is not None:
        with (tmp_path / f"{stem}.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == columns
        assert len(rows) > 3 and all(len(r) == len(columns) for r in rows)


def test_every_axis_of_the_reproduced_figures_is_labelled(tmp_path, drawn):
    for stem, (draw, _) in DRAW.items():
        draw(tmp_path / f"{stem}.png")
    for fig in drawn:
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                continue
            assert ax.get_ylabel(), _title(fig)
            shared_bottom = ax.get_xlabel() or any(o.get_xlabel() for o in fig.axes if o is not ax)
            assert shared_bottom, _title(fig)


def test_a_stem_outside_the_table_is_refused(tmp_path):
    with pytest.raises(mk.ParameterError, match=r"`path` must name a figure of the report, its stem one of "
                                                r"fig1a, .*; got '.*fig7.png'"):
        figures.plot_step_experiment(_step_experiment(), tmp_path / "fig7.png")
    with pytest.raises(mk.ParameterError, match=r"`stem` must be one of fig1a, .*; got 'fig6'"):
        figures.paper_figure("fig6")
    assert not list(tmp_path.iterdir())
    with pytest.raises(mk.ParameterError, match=r"`load_kg` must be one of the experiment's loads \(0.5, 1, 2\) kg"):
        figures.plot_sine_experiment(_sine_experiment(), tmp_path / "fig10a.png", load_kg=3.0)


@pytest.mark.parametrize("name", ["run.txt", "run", "run.zzz"])
def test_a_path_without_a_figure_format_is_refused(name, tmp_path):
    res = mk.simulate(mk.MusclePlant.from_ratios(), mk.IntegralController(10.0), mk.Step(0.05), t_end=0.1)
    with pytest.raises(mk.ParameterError, match=r"`path` must end in a figure format \(.*\.pdf, .*\.png, .*\); "
                                                rf"got '.*{name}'"):
        figures.plot_result(res, tmp_path / "new" / name)
    assert not list(tmp_path.iterdir())  # no folder made; matplotlib would have written run.png for "run"
    assert figures.plot_result(res, tmp_path / "run.SVG").read_bytes().lstrip().startswith(b"<?xml")


@pytest.mark.parametrize("offset_m, unit", [(1e-6, "µm"), (4e-4, "mm")])
def test_closeup_scales_to_the_data(offset_m, unit, tmp_path, drawn):
    """Micrometre errors get a micrometre axis that they fill (Figs. 7b, 8b were empty at +-0.6 mm)."""
    ex = _step_experiment(offset_m=offset_m)
    figures.plot_step_experiment(ex, tmp_path / "fig8b.png", closeup=True)
    ax = drawn[-1].axes[0]
    assert f"({unit})" in ax.get_ylabel()
    scale = 1e6 if unit == "µm" else 1e3
    largest = 2 * offset_m * scale  # the heavier load's offset
    lo, hi = ax.get_ylim()
    assert largest <= hi < 1.3 * largest and lo == -hi
    note = " ".join(t.get_text() for t in drawn[-1].texts)
    assert "paper: an accuracy of 0.1 mm" in note and unit in note


def test_fig10ab_show_the_papers_load_only(tmp_path, drawn):
    figures.plot_sine_experiment(_sine_experiment(), tmp_path / "fig10a.png", load_kg=1.0)
    labels = drawn[-1].axes[0].get_legend_handles_labels()[1]
    assert labels == ["1 kg", "x_d"]


def _sweep_table(names_values):
    grids = np.meshgrid(*[np.asarray(v, dtype=float) for v in names_values.values()], indexing="ij")
    cols = {n: g.ravel() for n, g in zip(names_values, grids)}
    n = next(iter(cols.values())).size
    rng = np.random.default_rng(0)
    cols.update(settled=rng.integers(0, 2, n).astype(float), overshoot_pct=rng.random(n),
                t95_s=rng.random(n), stable=np.full(n, np.nan))
    return cols


def test_one_dimensional_sweep_draws_curves(tmp_path, drawn):
    table = _sweep_table({"ki": [1.0, 2.0, 3.0, 4.0], "xd": [0.07]})
    table["t95_s"][:3] = np.nan  # only the last gain settles
    spec = SimpleNamespace(grids={"ki": [1.0, 2.0, 3.0, 4.0], "xd": [0.07]}, plant="phenomenological", dists={})
    assert figures.sweep_figures(table, spec, tmp_path) == [tmp_path / "heatmaps.png"]
    axes = drawn[-1].axes
    assert len(axes) == 4  # no colour bars
    for ax in axes[:3]:
        assert not ax.collections and len(ax.get_lines()) == 1
        assert ax.get_lines()[0].get_xdata().size == 4
        assert ax.get_xlabel() == "k_I (1/(m s))"
    assert "not computed" in axes[3].texts[0].get_text()  # the twin-less 'stable' column is all NaN
    assert drawn[-1]._suptitle.get_text() == "sweep of 4 runs over ki"
    assert len({ax.get_xlim() for ax in axes[:3]}) == 1  # one span, even for a metric with gaps


def test_two_dimensional_sweep_heat_maps_carry_units(tmp_path, drawn):
    table = _sweep_table({"ki": [1.0, 2.0, 3.0], "load-kg": [1.0, 5.0]})
    spec = SimpleNamespace(grids={"ki": [1.0, 2.0, 3.0], "load-kg": [1.0, 5.0]}, plant="twin",
                           dists={"xd": ("uniform", 0.04, 0.05)})
    figures.sweep_figures(table, spec, tmp_path)
    fig = drawn[-1]
    assert fig._suptitle.get_text() == "sweep of 6 runs over ki and load-kg, means over random xd"
    maps = [ax for ax in fig.axes if ax.collections and ax.get_label() != "<colorbar>"]
    assert len(maps) == 3
    for ax in maps:
        assert ax.get_xlabel() == "k_I (bar/(m s))" and ax.get_ylabel() == "load (kg)"
        assert ax.collections[0].get_array().shape == (2, 3)
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert {b.get_ylabel() for b in bars} == {"settled (fraction of runs)", "overshoot (% of the step, mean)",
                                             "t95 (s, mean of settled runs)"}


def test_a_sweep_of_random_parameters_only_draws_nothing(tmp_path):
    spec = SimpleNamespace(grids={"ki": [5.0]}, plant="phenomenological", dists={})
    assert figures.sweep_figures(_sweep_table({"ki": [5.0]}), spec, tmp_path) == []
    assert not (tmp_path / "heatmaps.png").exists()


_NO_GLOBAL_CHANGE = r"""
import json, sys
from types import SimpleNamespace
import matplotlib
import numpy as np
backend, rc = matplotlib.get_backend(), dict(matplotlib.rcParams)
import mckibben, mckibben.cli, mckibben.report, mckibben.report.figures as f
t = np.linspace(0, 1, 11)
f.plot_result(SimpleNamespace(t=t, x=t * 0.01, x_ref=t * 0 + 0.01, u=t), sys.argv[1], title="x")
print(json.dumps({"backend": matplotlib.get_backend(), "same_rc": dict(matplotlib.rcParams) == rc,
                  "pyplot": "matplotlib.pyplot" in sys.modules, "before": backend}))
"""


def test_importing_and_drawing_change_nothing_global(tmp_path):
    env = dict(os.environ, MPLBACKEND="svg")  # a backend that is not the one the module used to force
    out = subprocess.run([sys.executable, "-c", _NO_GLOBAL_CHANGE, str(tmp_path / "run.png")], env=env,
                         check=True, capture_output=True, text=True).stdout
    got = json.loads(out)
    assert got == {"backend": "svg", "same_rc": True, "pyplot": False, "before": "svg"}
    assert Path(tmp_path / "run.png").read_bytes()[:4] == b"\x89PNG"


def _stability_maps():
    """Two stand-in maps (viscous, textile): bounds in 1/(m s), x_d in m; one point without a simulated bound."""
    from mckibben.experiments.stability import BoundRow, StabilityMap

    def rows(friction, sweep):
        out = []
        for i, p in enumerate((0.1, 0.2, 0.4)):
            sim = None if i == 1 else SimpleNamespace(ki_max=30.0 * (i + 1), non_monotone=False, first_failure=None)
            r_m, x_d = (p, 0.07) if sweep == "load" else (0.1, p / 4)
            out.append(BoundRow(friction, r_m, x_d, 100.0 * (i + 1), 90.0 * (i + 1), 40.0 * (i + 1), sim))
        return tuple(out)

    return [StabilityMap(f, 0.05, 0.07, 0.1, rows(f, "load"), rows(f, "xd")) for f in ("viscous", "textile")]


def test_stability_map_draws_every_curve_of_both_sweeps(tmp_path, drawn):
    maps = _stability_maps()
    path = figures.plot_stability_map(maps, tmp_path / "stability_map.png")
    assert path.is_file()
    (fig,) = drawn
    assert fig._suptitle.get_text() == figures.paper_figure("stability_map").title
    axes = fig.axes
    assert len(axes) == 4
    for m, row in zip(maps, (axes[:2], axes[2:])):
        for ax, sweep, scale in zip(row, ("load", "xd"), (1.0, 100.0)):
            assert ax.get_yscale() == "log" and ax.get_xlabel() and ax.get_ylabel()
            lines = ax.get_lines()
            assert len(lines) == len(m.CURVES)
            for line, name in zip(lines, m.CURVES):
                xs, ys = m.curve(sweep, name)
                np.testing.assert_array_equal(line.get_xdata(), xs * scale)  # x_d drawn in cm
                np.testing.assert_array_equal(line.get_ydata(), ys)
            labels = [ln.get_label() for ln in lines]
            assert labels[0] == ("paper: Eq. (17)" if m.friction == "viscous" else "paper: Eq. (21)")
            assert "exact linear, lag T = 0.05 s" in labels and ax.get_legend() is not None
    assert np.isnan(axes[0].get_lines()[3].get_ydata()[1])  # the point without a simulated bound is a gap


def test_static_fit_draws_the_data_and_the_fitted_curve_per_pressure(tmp_path, drawn):
    fit = SimpleNamespace(r0_m=7.2e-3, alpha0_deg=23.456, k=1.1234,
                          force=lambda p_bar, e: 100.0 * p_bar * (1 - e / 0.3))
    e = np.tile(np.linspace(0.0, 0.2, 5), 2)
    p = np.repeat([2.0, 4.0], 5)
    figures.plot_static_fit(fit, {"pressure_bar": p, "contraction": e, "force_N": fit.force(p, e) + 1.0},
                            tmp_path / "static.png")
    (fig,) = drawn
    (ax,) = fig.axes
    assert ax.get_title() == "Tondu-Lopez fit: r0 = 7.20 mm, alpha0 = 23.46 deg, k = 1.123"
    data, curves = ax.get_lines()[0::2], ax.get_lines()[1::2]
    assert [ln.get_label() for ln in data] == ["2 bar", "4 bar"]
    for ln, pb in zip(curves, (2.0, 4.0)):
        x = ln.get_xdata()
        assert x[-1] == pytest.approx(0.2 * 1.05)
        np.testing.assert_allclose(ln.get_ydata(), fit.force(pb, x))
    assert ax.get_xlabel() and ax.get_ylabel()
