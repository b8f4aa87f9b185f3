"""The report's real-data section: without the logs a one-line note; with logs the figure, tables and row.

The "with logs" case uses a folder of synthetic logs whose plateaus the fitted model's own kind of joint
produces (so the numbers are known), written in the logs' file names; the real logs are not needed.
"""

import csv

from mckibben.experiments import joint_data as jd
from mckibben.models.joint_presets import load_joint_preset
from mckibben.models.mckibben import BAR
from mckibben.report.joint_data import SECTION_TITLE, real_data_section

X = (1.5, -0.02, 4.0, 0.3, 20.0)  # theta_s rad, theta_g rad, G N m, threshold bar, F_s N (logs' frame)
PLANS = {"simwithinitpres": [(0.8, 3.4), (2.8, 1.4), (0.8, 3.4)], "compliancetest": [(1.0, 2.0), (2.5, 3.5), (1.0, 2.0)]}


def _write_logs(folder, rest=-0.01, seconds=3.0, dt=0.01):
    """Every log file name of LOG_FILES, each: vented, three plateaus at the model's settled angles, vented."""
    joint = jd.fitted_joint(load_joint_preset("laas-elbow").joint, X, rest)
    for k, name in enumerate(jd.LOG_FILES):
        plan = [(p1 + 0.1 * k, p2 + 0.1 * k) for p1, p2 in PLANS[name[:14] if name.startswith("compliance")
                                                                else "simwithinitpres"]]
        th = jd.quasi_static_path(joint, [p[0] * BAR for p in plan], [p[1] * BAR for p in plan], X[4])
        rows, t = [], 0.0
        for (p1, p2), angle in zip([(0.0, 0.0)] + plan + [(0.0, 0.0)], [rest, *th, rest]):
            for _ in range(int(seconds / dt)):
                rows.append((t, p1, p2, angle))
                t += dt
        with open(folder / name, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(jd.COLUMNS)
            w.writerows(rows)
    return folder


def test_without_the_data_folder_the_section_is_one_note(tmp_path, monkeypatch):
    monkeypatch.setenv(jd.DATA_ENV, str(tmp_path / "missing"))
    lines, rows = real_data_section(tmp_path)
    text = "\n".join(lines)
    assert lines[0] == SECTION_TITLE and rows == []
    assert jd.DATA_ENV in text and "not found" in text
    assert not (tmp_path / "joint_static_map.png").exists()


def test_with_logs_the_section_has_the_figure_the_split_and_the_row(tmp_path):
    (tmp_path / "logs").mkdir()
    (tmp_path / "out").mkdir()
    folder, out = _write_logs(tmp_path / "logs"), tmp_path / "out"
    lines, rows = real_data_section(out, path=folder)
    text = "\n".join(lines)
    assert (out / "joint_static_map.png").stat().st_size > 1000
    with open(out / "joint_static_map.csv") as fh:
        series = {r["series"] for r in csv.DictReader(fh)}
    assert series == {"model_up", "model_down", "measured_up", "measured_down"}
    with open(out / "joint_data_rms.csv") as fh:
        rms = {(r["set"], r["what"]): float(r["rms_rad"]) for r in csv.DictReader(fh)}
    # the logs are the model's own: the fit and validation errors are small
    assert rms[("fit", "pooled")] < 5e-3 and rms[("validation", "pooled")] < 5e-3
    for f in jd.VALIDATION_LOGS:
        assert ("validation", f) in rms and ("fit", f) not in rms
        assert f"| {f} | validation |" in text
    assert "no paper data: compared with the LAAS logs" == rows[0].paper
    assert f"| G = m g l_c | {X[2]:.3f} N m |" in text  # the fitted G is recovered and printed
    # the dynamics: the preset replayed on every log, one figure of two logs (one fit, one validation)
    assert (out / "joint_dynamics.png").stat().st_size > 1000
    with open(out / "joint_dynamics.csv") as fh:
        drawn = {r["file"] for r in csv.DictReader(fh)}
    assert drawn == {jd.FIT_LOGS[0], jd.VALIDATION_LOGS[0]}
    with open(out / "joint_dynamics_steps.csv") as fh:
        steps = list(csv.DictReader(fh))
    assert len(steps) == 2 * len(jd.LOG_FILES)  # two steps between the three pressurised plateaus of each log
    for f in jd.LOG_FILES:
        assert sum(ln.startswith(f"| {f} |") for ln in lines) == 3  # static rms, hysteresis pair, dynamic rms
    assert "### Dynamics" in text and "What the dynamics reproduce" in text and "What they do not" in text
    assert len(rows) == 2 and rows[1].claim.endswith("step responses")
    assert "theta_log - theta_model" not in text and "no offset" in text  # one frame: the logs are the model's
