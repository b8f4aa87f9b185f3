"""Bad input to the CLI, every subcommand: one line on stderr, the documented status, no traceback, no hang.

``CASES`` is the matrix of issue 11, Section 5 (plus what a hostile probe found), the rig commands' rows
included (``tests/rig/bad_input_cases.py``); each case runs in process
through ``mckibben.cli.main``. What needs a process of its own (Ctrl-C during a sweep, a closed pipe) and what
needs a prepared sweep folder (resume) are separate tests below.
"""

import json
import re
import signal
import subprocess
import sys
import time

import pytest

from mckibben.cli import main
from tests.rig.bad_input_cases import RIG_CASES, write_rig_files

GARBAGE = bytes(range(0x80, 0x100)) * 4  # every byte >= 0x80: never valid UTF-8 from the first byte

TOML_OK = """[muscle]
length_m = 0.3
radius_m = 0.01
braid_angle_deg = 20
[friction]
fs_5bar_N = 1
fk_over_fs = 3
vk_m_per_s = 0.1
"""


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    """A folder of bad (and a few good) inputs; its path replaces ``{tmp}`` in the argv of a case."""
    from mckibben.experiments import identification as ei

    d = tmp_path_factory.mktemp("bad-input")
    for name in ("garbage.bin", "garbage.toml", "garbage.csv"):
        (d / name).write_bytes(GARBAGE)
    (d / "afile.txt").write_text("a regular file\n")
    (d / "adir").mkdir()
    rows = ["t,x,force_N"] + [f"{0.01 * i:.2f},{0.001 * i:.4f},{10 + 0.1 * i:.2f}" for i in range(40)]
    (d / "cut.csv").write_text("\n".join(rows) + "\n0.40,0.04,1")  # the last row stops mid-number: no line end
    ei.write_csv(ei.synth_friction_record().columns(), d / "friction.csv")
    lines = (d / "friction.csv").read_text().splitlines()
    (d / "wide.csv").write_text("\n".join(lines[:2] + [lines[2] + ",9"] + lines[3:]) + "\n")
    (d / "dup.csv").write_text("\n".join(["t,x,force_N,t"] + [r + ",0" for r in lines[1:]]) + "\n")
    back = ["t,x,force_N"] + [f"{0.01 * i:.2f},0,1" for i in range(10)]
    back.insert(10, "")  # a blank line is skipped but counted in the row numbers
    (d / "backwards.csv").write_text("\n".join(back + [f"{0.05 + 0.01 * i:.2f},0,1" for i in range(20)]) + "\n")
    ei.write_csv(ei.synth_static_data(force_noise_N=5.0).columns(), d / "static.csv")
    (d / "ok.toml").write_text(TOML_OK)
    (d / "str.toml").write_text(TOML_OK.replace("length_m = 0.3", 'length_m = "0.3"'))
    (d / "knan.toml").write_text(TOML_OK.replace("braid_angle_deg = 20", "braid_angle_deg = 20\nk = nan"))
    (d / "ctlnan.toml").write_text(TOML_OK + "[control]\npaper_k_i = nan\n")
    (d / "ctlneg.toml").write_text(TOML_OK + "[control]\ntuning_load_kg = -5\n")
    (d / "ctlstep.toml").write_text(TOML_OK + "[control]\ntuning_step_m = [0.02, 2.0]\n")
    write_rig_files(d)
    return d


SWEEP = ["sweep", "--grid", "ki=5:10:2", "--t-end", "1", "--no-progress"]

CASES = [
    # files that are not UTF-8
    pytest.param(["muscle", "--file", "{tmp}/garbage.toml"], 2, "not a UTF-8 text file", id="utf8-muscle-file"),
    pytest.param(["simulate", "--plant", "twin", "--file", "{tmp}/garbage.toml"], 2, "not a UTF-8 text file",
                 id="utf8-twin-file"),
    pytest.param([*SWEEP, "--plant", "twin", "--file", "{tmp}/garbage.toml", "--out", "{tmp}/sw-utf8"], 2,
                 "not a UTF-8 text file", id="utf8-sweep-twin-file"),
    pytest.param(["identify", "friction", "{tmp}/garbage.csv"], 2, "not a UTF-8 text file", id="utf8-friction-csv"),
    pytest.param(["identify", "static", "{tmp}/garbage.csv", "--length", "0.3"], 2, "not a UTF-8 text file",
                 id="utf8-static-csv"),
    pytest.param(["identify", "friction", "{tmp}/garbage.bin"], 2, "not a UTF-8 text file", id="utf8-binary"),
    # output paths
    pytest.param(["simulate", "--t-end", "1", "--csv", "{tmp}/adir"], 2, "must be a file path, not a folder",
                 id="out-csv-dir"),
    pytest.param(["simulate", "--t-end", "1", "--plot", "{tmp}/adir"], 2, "must be a file path, not a folder",
                 id="out-plot-dir"),
    pytest.param(["simulate", "--t-end", "1", "--csv", "{tmp}/afile.txt/x.csv"], 2, "cannot be created",
                 id="out-csv-under-a-file"),
    pytest.param(["simulate", "--t-end", "1", "--csv", "/proc/x"], 2, "cannot be written: '/proc/x'",
                 id="out-csv-proc"),
    pytest.param(["simulate", "--t-end", "1", "--csv", ""], 2, "`path` must be a non-empty path", id="out-csv-empty"),
    pytest.param([*SWEEP, "--out", "{tmp}/afile.txt"], 2, "`out_dir` must be a folder", id="out-sweep-file"),
    pytest.param([*SWEEP, "--out", "/proc/x"], 2, "`out_dir` cannot be created: '/proc/x'", id="out-sweep-proc"),
    pytest.param([*SWEEP, "--out", ""], 2, "`out_dir` must be a non-empty path", id="out-sweep-empty"),
    pytest.param(["reproduce", "--no-progress", "--out", "{tmp}/afile.txt"], 2, "`out_dir` must be a folder",
                 id="out-reproduce-file"),
    pytest.param(["reproduce", "--no-progress", "--out", "/proc/x"], 2, "`out_dir` cannot be created",
                 id="out-reproduce-proc"),
    pytest.param(["simulate", "--t-end", "1", "--plot", "{tmp}/run.txt"], 2, "`path` must end in a figure format",
                 id="out-plot-not-a-figure-format"),
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--plot", "{tmp}/fit"], 2,
                 "`path` must end in a figure format", id="out-identify-plot-no-suffix"),
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--plot", "{tmp}/adir"], 2,
                 "must be a file path, not a folder", id="out-identify-plot-dir"),
    # NaN or extreme numbers reaching the solvers
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--mass-kg", "nan"], 2,
                 "`mass_kg` must be a finite real number; got nan", id="nan-mass-kg"),
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--mass-kg", "-1"], 2,
                 "`mass_kg` must be >= 0 kg; got -1", id="negative-mass-kg"),
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--accel-tol", "nan"], 2,
                 "`accel_tol` must be a finite real number; got nan", id="nan-accel-tol"),
    pytest.param(["identify", "friction", "{tmp}/friction.csv", "--min-duration", "-1"], 2,
                 "`min_duration` must be >= 0 s; got -1", id="negative-min-duration"),
    pytest.param(["identify", "static", "{tmp}/static.csv", "--length", "0.36", "--fix", "r0_m=nan"], 2,
                 "`fix r0_m` must be a finite real number; got nan", id="nan-fix-r0"),
    pytest.param(["identify", "static", "{tmp}/static.csv", "--length", "0.36", "--fix", "alpha0_deg=90"], 2,
                 "`fix alpha0_deg` must lie in (0, 54.7356) deg; got 90", id="fix-alpha0-out-of-range"),
    pytest.param(["identify", "static", "{tmp}/static.csv", "--length", "0.36", "--fix", "k=-1"], 2,
                 "`fix k` must be > 0; got -1", id="fix-k-negative"),
    pytest.param(["stability", "--ki", "1e308"], 2, "`k_i` = 1e+308 is too large to linearise", id="huge-ki"),
    # sampled: 1e308 * z leaves the unclipped range at once, so the law is not differentiable there
    pytest.param(["stability", "--ki", "1e308", "--period", "0.01", "--lag", "0"], 2, "cannot be linearised",
                 id="huge-ki-sampled"),
    # a sampling period that leaves no update inside the horizon
    pytest.param(["simulate", "--period", "1e9"], 2,
                 "`controller.period` must be shorter than t_end = 10 s (at least one update after t = 0); got 1e+09 s",
                 id="period-past-horizon"),
    pytest.param(["simulate", "--plant", "twin", "--period", "2", "--t-end", "1"], 2,
                 "must be shorter than t_end = 1 s", id="period-past-horizon-twin"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-p", "--period", "5"], 2,
                 "run 0 (ki=5): `period` must be shorter than t_end = 1 s; got 5", id="period-past-horizon-sweep"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-p", "--grid", "period=0.01:2:2"], 2,
                 "(ki=5, period=2): `period` must be shorter than t_end = 1 s; got 2", id="period-grid-past-horizon"),
    pytest.param(["stability", "--period", "100", "--simulate", "--t-end", "5"], 2,
                 "must be shorter than t_end = 5 s", id="period-past-horizon-stability"),
    pytest.param(["muscle", "--preset", "rayon", "--pressure-bar", "-1"], 2, "`--pressure-bar` must be > 0 bar; got -1",
                 id="negative-pressure-bar"),
    pytest.param(["muscle", "--preset", "rayon", "--pressure-bar", "nan"], 2,
                 "`--pressure-bar` must be a finite real number; got nan", id="nan-pressure-bar"),
    pytest.param(["stability", "--ki", "inf"], 2, "`k_i` must be a finite real number; got inf", id="inf-ki"),
    pytest.param(["sweep", "--grid", "ki=1:10:1000000000", "--out", "{tmp}/sw-huge"], 2, "n must be <= 1e+07",
                 id="huge-grid"),
    pytest.param(["sweep", "--grid", "ki=1:10:100000", "--grid", "xd=0.01:0.09:1000", "--out", "{tmp}/sw-huge"], 2,
                 "a sweep must have <= 1e+07 runs", id="huge-sweep"),
    # flags that would be ignored are refused, saying why
    pytest.param(["simulate", "--vk", "nan"], 2, "`--vk` applies to the textile/lugre law only; got --friction viscous",
                 id="ignored-vk-viscous"),
    pytest.param(["simulate", "--fk-ratio", "0.5", "--friction", "coulomb"], 2,
                 "`--fk-ratio` applies to the textile/lugre law only", id="ignored-fk-coulomb"),
    pytest.param(["simulate", "--viscous-ratio", "1", "--friction", "textile"], 2,
                 "`--viscous-ratio` applies to the viscous law only", id="ignored-viscous-ratio"),
    pytest.param(["stability", "--vk", "nan"], 2, "`--vk` applies to the textile/lugre law only", id="ignored-vk-stability"),
    pytest.param(["simulate", "--plant", "twin", "--vk", "0.1"], 2, "`--vk` does not apply to --plant twin",
                 id="ignored-vk-twin"),
    pytest.param(["simulate", "--plant", "twin", "--lag-on", "reference"], 2,
                 "`--lag-on` does not apply to --plant twin", id="ignored-lag-on-twin"),
    pytest.param(["simulate", "--load-kg", "5"], 2, "`--load-kg` needs --plant twin or joint; got --plant phenomenological",
                 id="ignored-load-kg"),
    pytest.param(["simulate", "--file", "{tmp}/ok.toml"], 2, "`--file` needs --plant twin or joint", id="ignored-file"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-t", "--preset", "metal"], 2, "`--preset` needs --plant twin or joint",
                 id="ignored-preset-sweep"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-t", "--load-kg", "9"], 2, "`--load-kg` needs --plant twin or joint",
                 id="ignored-load-kg-sweep"),
    pytest.param(["stability", "--band", "nan"], 2, "`--band` applies only with --simulate", id="ignored-band"),
    pytest.param(["stability", "--t-end", "inf"], 2, "`--t-end` applies only with --simulate", id="ignored-t-end"),
    pytest.param(["stability", "--dt", "0.01"], 2, "`--dt` applies only with --simulate", id="ignored-dt"),
    pytest.param(["stability", "--simulate", "--band", "nan"], 2, "`band` must be a finite real number; got nan",
                 id="nan-band-simulate"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-d0", "--dask-local", "0"], 2,
                 "`dask_workers` (--dask-local) must be a whole number >= 1; got 0", id="dask-local-0"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-s", "--scheduler", "localhost"], 2,
                 "`scheduler` must look like tcp://HOST:PORT", id="scheduler-malformed"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-s", "--scheduler", "tcp://127.0.0.1:99999"], 2,
                 "`scheduler` must look like tcp://HOST:PORT (port 1-65535)", id="scheduler-bad-port"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-n", "--samples", "3"], 2,
                 "`samples` = 3 needs at least one distribution (--dist)", id="ignored-samples"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-n", "--seed", "-1"], 2, "`seed` must be a whole number >= 0; got -1",
                 id="negative-seed"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-n", "--t-end", "inf"], 2, "`t_end` must be a finite real number",
                 id="sweep-t-end-inf"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-n", "--plant", "twin", "--lag", "0.1"], 2,
                 "`--lag`/`--anti-windup` do not apply to a twin sweep", id="ignored-lag-twin-sweep"),
    pytest.param(["simulate", "--reference", "step:0.02:0.05:20"], 2,
                 "`reference` changes at t = 20 s, at or after t_end = 10 s, so that level is never reached",
                 id="reference-change-past-horizon"),
    # a CSV cut mid-number
    pytest.param(["identify", "friction", "{tmp}/cut.csv"], 2, "row 42 has no line end", id="csv-cut-mid-number"),
    pytest.param(["identify", "friction", "{tmp}/wide.csv"], 2, "row 3 has 4 field(s); the header has 3",
                 id="csv-extra-field"),
    pytest.param(["identify", "friction", "{tmp}/dup.csv"], 2, "column(s) 't' appear more than once",
                 id="csv-duplicate-column"),
    pytest.param(["identify", "friction", "{tmp}/backwards.csv"], 2,
                 "column 't' must increase strictly; row 13 (0.05) does not follow row 12 (0.09)",
                 id="csv-time-backwards"),
    # empty strings
    pytest.param(["simulate", "--reference", ""], 2, "`reference` must look like", id="empty-reference"),
    pytest.param(["muscle", "--file", ""], 2, "must be non-empty; got ''", id="empty-muscle-file"),
    pytest.param(["identify", "friction", ""], 2, "must be non-empty; got ''", id="empty-data-file"),
    # wrong types or values in a muscle file
    pytest.param(["muscle", "--file", "{tmp}/str.toml"], 2, "`[muscle] length_m` must be a number; got '0.3'",
                 id="toml-string-number"),
    pytest.param(["muscle", "--file", "{tmp}/knan.toml"], 2, "`k` must be a finite real number; got nan",
                 id="toml-nan"),
    pytest.param(["muscle", "--file", "{tmp}/ctlnan.toml"], 2, "`[control] paper_k_i` must be a finite real number",
                 id="toml-control-nan"),
    pytest.param(["muscle", "--file", "{tmp}/ctlneg.toml"], 2, "`[control] tuning_load_kg` must be >= 0 kg",
                 id="toml-control-negative"),
    pytest.param(["muscle", "--file", "{tmp}/ctlstep.toml"], 2, "`[control] tuning_step_m` must lie in [0,",
                 id="toml-control-step"),
    pytest.param(["muscle", "--file", "{tmp}/adir"], 2, "cannot be read (Is a directory)", id="toml-folder"),
    # usage errors are one line too
    pytest.param(["simulate", "--ki", "abc"], 2, "argument --ki: invalid float value: 'abc'", id="usage-not-a-number"),
    pytest.param(["stability", "--reference", "step:0.05"], 2, "unrecognized arguments: --reference",
                 id="usage-stability-reference"),
    pytest.param([*SWEEP, "--out", "{tmp}/sw-r", "--reference", "step:0.05"], 2, "unrecognized arguments: --reference",
                 id="usage-sweep-reference"),
    # a reference faster than its sampling runs, with one warning
    pytest.param(["simulate", "--t-end", "1", "--reference", "sine:0.05:0.01:600"], 0,
                 "warning: reference frequency 600 Hz is at or above the Nyquist frequency 500 Hz of `dt`",
                 id="alias-output"),
    pytest.param(["simulate", "--t-end", "1", "--period", "0.01", "--reference", "sine:0.05:0.01:60"], 0,
                 "Nyquist frequency 50 Hz of `period` = 0.01 s", id="alias-controller"),
]


def _run(argv, tmp, capsys):
    status = main([a.replace("{tmp}", str(tmp)) for a in argv])
    return status, capsys.readouterr()


@pytest.mark.parametrize("argv, status, match", CASES + RIG_CASES)
def test_bad_input(argv, status, match, tmp, capsys):
    got, cap = _run(argv, tmp, capsys)
    assert got == status, cap.err
    assert "Traceback" not in cap.err
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert match in lines[0]
    if status == 2:  # "mckibben: error: ..." or, for a usage error, "mckibben SUBCOMMAND: error: ..."
        assert re.match(r"mckibben( [a-z-]+)*: error: ", lines[0]), lines[0]


def test_reference_below_nyquist_gives_no_warning(tmp, capsys):
    got, cap = _run(["simulate", "--t-end", "1", "--reference", "sine:0.05:0.01:400"], tmp, capsys)
    assert got == 0 and "Nyquist" not in cap.err


def test_a_complete_last_row_is_read(tmp, capsys):
    f = tmp / "cut-fixed.csv"
    f.write_text((tmp / "friction.csv").read_text().rstrip("\n") + "\n")
    got, cap = _run(["identify", "friction", str(f), "--json"], tmp, capsys)
    assert got == 0 and json.loads(cap.out)["segments"] >= 4


def test_unreachable_scheduler_fails_within_the_timeout(tmp, capsys, monkeypatch):
    from mckibben.experiments import sweep

    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT_S", 1.0)
    got, cap = _run([*SWEEP, "--out", "{tmp}/sw-sched", "--scheduler", "tcp://127.0.0.1:1"], tmp, capsys)
    assert got == 2
    assert cap.err.strip().splitlines() == [cap.err.strip()]
    assert "`scheduler` tcp://127.0.0.1:1 did not answer within 1 s" in cap.err


# ------------------------------------------------------------ resuming a sweep
def _sweep(tmp, out, *extra):
    return ["sweep", "--grid", "ki=5:20:4", "--t-end", "1", "--chunk", "2", "--no-progress", "--out", str(out),
            *extra]


def test_resume_without_manifest_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(_sweep(tmp_path, out)) == 0
    (out / "manifest.json").unlink()
    capsys.readouterr()
    got, cap = _run(_sweep(tmp_path, out, "--friction", "textile"), tmp_path, capsys)
    assert got == 2
    assert "has 2 chunk(s) but no manifest.json" in cap.err and len(cap.err.strip().splitlines()) == 1


@pytest.mark.parametrize("content, why", [(GARBAGE, "can't decode"), (b"[1, 2]", "(not a JSON object)")])
def test_unreadable_manifest_is_named(content, why, tmp_path, capsys):
    out = tmp_path / "s"
    assert main(_sweep(tmp_path, out)) == 0
    (out / "manifest.json").write_bytes(content)
    capsys.readouterr()
    got, cap = _run(_sweep(tmp_path, out), tmp_path, capsys)
    assert got == 2 and "manifest.json: unreadable sweep manifest" in cap.err and why in cap.err
    assert len(cap.err.strip().splitlines()) == 1


@pytest.mark.parametrize("damage", ["cut", "garbage", "empty", "wrong-runs"])
def test_damaged_chunk_is_computed_again(damage, tmp_path, capsys):
    out = tmp_path / "s"
    assert main(_sweep(tmp_path, out)) == 0
    whole = (out / "results.csv").read_bytes()
    chunk = sorted((out / "chunks").glob("chunk-*.csv"))[1]
    text = chunk.read_text()
    if damage == "cut":
        chunk.write_text(text[: len(text) - 7])
    elif damage == "garbage":
        chunk.write_bytes(GARBAGE)
    elif damage == "empty":
        chunk.write_text("")
    else:
        lines = text.splitlines()
        chunk.write_text("\n".join([lines[0], lines[1].replace("2,", "7,", 1), *lines[2:]]) + "\n")
    capsys.readouterr()
    got, cap = _run(_sweep(tmp_path, out), tmp_path, capsys)
    assert got == 0, cap.err
    assert "1 damaged chunk(s)" in cap.err and "1 chunks computed, 1 reused" in cap.out
    assert (out / "results.csv").read_bytes() == whole


# --------------------------------------------------- what needs its own process
def test_ctrl_c_during_a_sweep_says_how_to_resume(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", "--grid", "ki=2:300:40", "--grid", "load-ratio=0.02:0.2:10", "--t-end", "60", "--chunk", "20",
            "--no-progress", "--out", str(out)]
    # A terminal's Ctrl-C: SIGINT at its default, unblocked. The test process may hand its children an ignored or
    # blocked SIGINT: both are inherited across exec, and a suite started as a background job of a non-interactive
    # shell (`bash -c 'pytest &'`, as our fresh-clone CI runs were) starts with SIGINT ignored (POSIX), where
    # the sweep twice ran to its end (rc 0). So the child resets both itself and notes what it inherited before
    # running the command line.
    inherited = tmp_path / "inherited.txt"
    boot = ("import runpy, signal, sys; "
            "was = (signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, []));"
            f"open({str(inherited)!r}, 'w').write(repr(was)); "
            "signal.signal(signal.SIGINT, signal.default_int_handler); "
            "signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT]); "
            f"sys.argv = ['mckibben'] + {args!r}; runpy.run_module('mckibben.cli', run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", boot], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    # Wait for the first chunk, however long the kernels take to compile on an empty cache (an interrupt
    # inside numba's compiler can be lost, and the sweep then runs to its end: it did, at a 120 s limit).
    while time.monotonic() - t0 < 600 and proc.poll() is None:
        if len(list((out / "chunks").glob("chunk-*.csv"))) >= 1 if (out / "chunks").exists() else False:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the sweep ended before its first chunk was seen"
    assert list((out / "chunks").glob("chunk-*.csv")), "no chunk within 600 s"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stderr, "inherited SIGINT handler, mask:", inherited.read_text())
    assert "Traceback" not in stderr
    line, = stderr.strip().splitlines()
    assert line.startswith("mckibben: interrupted: ") and "run the same command again to resume" in line
    saved = len(list((out / "chunks").glob("chunk-*.csv")))
    assert 1 <= saved < 20 and f"{saved} of 20 chunks saved" in line


def test_closed_pipe_exits_quietly():
    cmd = [sys.executable, "-m", "mckibben.cli", "simulate", "--csv", "/dev/stdout"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()  # like `| head -1`
    stderr = proc.stderr.read().decode()
    proc.stderr.close()
    proc.wait(timeout=60)
    assert first.startswith(b"t_s,")
    assert stderr == "" and proc.returncode == 141


@pytest.mark.parametrize("argv", [["sweep", "--help"], ["stability", "--json"], ["--version"]],
                         ids=["help", "json", "version"])
def test_output_into_a_pipe_closed_before_it_is_written(argv):
    proc = subprocess.Popen([sys.executable, "-m", "mckibben.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the command prints (`| head -c 0`)
    stderr = proc.stderr.read().decode()
    proc.stderr.close()
    proc.wait(timeout=60)
    # argparse drops a failed write of its help or version (status 0); our own output ends with 141 (SIGPIPE)
    assert stderr == "" and proc.returncode == (141 if argv[0] == "stability" else 0)


def test_a_final_flush_into_a_closed_pipe_returns_141(monkeypatch):
    class Closed:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise OSError("no descriptor")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["simulate", "--help"]) == 141
    assert main(["--version"]) == 141


def test_the_harness_files_are_what_they_claim(tmp):
    for name in ("garbage.bin", "garbage.toml", "garbage.csv"):
        with pytest.raises(UnicodeDecodeError):
            (tmp / name).read_bytes().decode("utf-8")
    assert (tmp / "afile.txt").is_file() and (tmp / "adir").is_dir() and not any((tmp / "adir").iterdir())
