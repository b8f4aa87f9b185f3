"""The README tells the truth: its snippets run, its commands parse, its lists are complete."""

import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mckibben.cli import build_parser, main
from mckibben.models import presets

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(lang):
    return re.findall(rf"^```{lang}\n(.*?)^```$", README, flags=re.S | re.M)


def _commands():
    """Every ``mckibben ...`` invocation in the README's bash blocks, comments stripped, as argv lists."""
    out = []
    for block in _blocks("bash"):
        for line in block.splitlines():
            for part in re.split(r"&&|;", line):
                words = shlex.split(part, comments=True)
                if words and words[0] == "mckibben":
                    out.append(words[1:])
    return out


PYTHON_BLOCKS = _blocks("python")
COMMANDS = _commands()


def test_the_readme_has_snippets_and_commands():
    assert len(PYTHON_BLOCKS) >= 2
    assert len(COMMANDS) >= 20


@pytest.mark.parametrize("code", PYTHON_BLOCKS, ids=[f"python-{i}" for i in range(len(PYTHON_BLOCKS))])
def test_each_python_snippet_runs_on_its_own(code, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr


CLAIM = re.compile(r"^print\((?P<expr>.*)\)\s+# (?P<num>-?[0-9]+\.[0-9]+):", flags=re.M)
CHECK = """
def _claim(value, shown, decimals):
    assert round(value, decimals) == shown, f"README shows {shown}, the code gives {value}"
"""


def test_numbers_shown_in_snippet_comments_are_what_the_code_prints(tmp_path):
    blocks = [b for b in PYTHON_BLOCKS if CLAIM.search(b)]
    assert blocks, "no snippet shows a number any more: drop this test"
    for code in blocks:
        checked = CHECK + CLAIM.sub(
            lambda m: f"_claim({m['expr']}, {m['num']}, {len(m['num'].split('.')[1])})  #", code
        )
        out = subprocess.run([sys.executable, "-c", checked], cwd=tmp_path, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("argv", COMMANDS, ids=[" ".join(c[:2]) for c in COMMANDS])
def test_each_shell_command_parses(argv):
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse reports a bad flag by exiting
        pytest.fail(f"`mckibben {shlex.join(argv)}` does not parse (exit {exc.code})")


def test_the_shown_error_is_the_real_one(capsys):
    shown = re.search(r"^\$ mckibben (.*)\n(mckibben: error: .*)$", README, flags=re.M)
    assert shown, "the README's example of an error is missing"
    assert main(shlex.split(shown.group(1))) == 2
    assert capsys.readouterr().err.strip() == shown.group(2)


def test_every_extra_is_listed_with_its_install_command():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert extras
    for name in extras:
        assert f'pip install -e ".[{name}]"' in README, name


def test_every_muscle_file_key_is_in_the_table():
    rows = set(re.findall(r"^\| `([a-zA-Z_0-9]+)`", README, flags=re.M))
    rows |= set(re.findall(r"^\| `[a-zA-Z_0-9]+`, `([a-zA-Z_0-9]+)`", README, flags=re.M))
    for table, keys in presets._KEYS.items():
        assert f"**`[{table}]`**" in README, table
        if keys is not None:  # [calibration] and [baseline] are read by analysis.calibration
            assert keys <= rows, (table, sorted(keys - rows))
    from mckibben.analysis.calibration.parameters import CALIBRATION_TABLE, PARAMETERS

    for kind in PARAMETERS.values():
        for p in kind.values():
            if p.table == CALIBRATION_TABLE:
                assert p.key in rows, p.key


@pytest.mark.parametrize("folder", ["examples", "benchmarks"])
def test_every_script_has_its_line(folder):
    scripts = sorted(p.name for p in (ROOT / folder).iterdir() if p.suffix in (".py", ".toml"))
    assert scripts
    for name in scripts:
        assert re.search(rf"^- `{folder}/{re.escape(name)}`: \S", README, flags=re.M), name
