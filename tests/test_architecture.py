"""The package's layering, checked on its source: which subpackage may import which (ARCHITECTURE.md).

Every module of ``src/mckibben`` is parsed with :mod:`ast` (nothing is
imported) and every import it holds is collected: absolute (``mckibben.x``)
and relative ones, resolved, at module level or inside a function (a deferred
import is still an arrow), and a package's lazy re-exports (its ``_LAZY``
table: ``{name: ".module"}`` reads as ``from .module import name``). The
suite fails, with one line per offence, on

- an arrow the rules table does not allow (a ground module importing any
  subpackage among them; anything importing the CLI);
- an import of another subpackage's private module or private name (a name
  starting with ``_``);
- a cycle between subpackages (a strongly connected component of the
  subpackage graph with more than one member).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "mckibben"
PACKAGE = "mckibben"

GROUND = ("errors", "_validate", "_io", "layout", "_lazy")
"""The ground: top-level modules every layer may use; they import nothing of mckibben beyond the ground."""
CLI = ("cli", "__main__")
"""The command line's modules: they may import anything, and nothing imports them."""
EVERYTHING = "*"

RULES = {
    "ground": ("ground",),
    "models": ("ground", "models"),
    "control": ("ground", "models", "control"),
    "sim": ("ground", "models", "control", "sim"),
    "analysis": ("ground", "models", "control", "sim", "analysis"),
    "experiments": ("ground", "models", "control", "sim", "analysis", "experiments"),
    "report": ("ground", "models", "control", "sim", "analysis", "experiments", "report"),
    "rig": ("ground", "models", "control", "sim", "analysis", "rig"),
    "envs": ("ground", "models", "control", "sim", "analysis", "envs"),
    "mckibben": ("ground", "models", "control", "sim", "analysis", "experiments", "report", "rig", "mckibben"),
    "cli": (EVERYTHING,),
}
"""What each layer may import (itself included). ``mckibben`` is the package's own ``__init__`` (its
re-exports); ``*`` allows every layer. The same table is in ARCHITECTURE.md (a test checks that they agree)."""


def layer_of(module: str) -> str:
    """The layer of a dotted module name: ``ground``, ``cli``, ``mckibben`` (the root) or its subpackage."""
    parts = module.split(".")
    if len(parts) == 1:
        return PACKAGE
    if parts[1] in GROUND:
        return "ground"
    if parts[1] in CLI:
        return "cli"
    return parts[1]


def is_private(module: str) -> bool:
    """A module inside a subpackage whose path has a component starting with ``_`` (``sim._kernels``)."""
    return layer_of(module) not in ("ground", "mckibben") and any(
        p.startswith("_") and p != "__init__" for p in module.split(".")[2:])


def source_modules(root: Path = SRC) -> dict[str, tuple[str, bool]]:
    """``{dotted name: (source, is_package)}`` of every ``.py`` file under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("").parts
        is_package = rel[-1] == "__init__"
        name = ".".join((PACKAGE, *(rel[:-1] if is_package else rel)))
        out[name] = (path.read_text(encoding="utf-8"), is_package)
    return out


def _resolve(module: str | None, level: int, package: str) -> str:
    if level == 0:
        return module or ""
    base = package.split(".")
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _lazy_table(node: ast.AST):
    """``(name, ".module")`` pairs of a module-level ``_LAZY = {...}`` dict of string constants."""
    if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in node.targets):
        value = node.value
    elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id == "_LAZY":
        value = node.value
    else:
        return []
    if not isinstance(value, ast.Dict):
        return []
    return [(k.value, v.value) for k, v in zip(value.keys, value.values)
            if isinstance(k, ast.Constant) and isinstance(v, ast.Constant)]


def imports_of(name: str, source: str, is_package: bool, known: set[str]) -> list[tuple[int, str, str | None]]:
    """``(line, target module, imported name or None)`` for every import of mckibben in a module's source.

    ``from X import y`` targets the module ``X.y`` where that is a module of the package (``known``),
    else the module ``X`` with the name ``y``.
    """
    package = name if is_package else name.rpartition(".")[0]
    found = []

    def add_from(line, module, level, names):
        base = _resolve(module, level, package)
        for n in names:
            sub = f"{base}.{n}"
            found.append((line, sub, None) if sub in known else (line, base, n))

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            add_from(node.lineno, node.module, node.level, [a.name for a in node.names])
        for attr, where in _lazy_table(node):
            level = len(where) - len(where.lstrip("."))
            add_from(node.lineno, where.lstrip(".") or None, level, [attr])
    return [f for f in found if f[1] == PACKAGE or f[1].startswith(PACKAGE + ".")]


def _allowed(importer: str, target: str, rules: dict) -> bool:
    allowed = rules.get(layer_of(importer), ())
    return EVERYTHING in allowed or layer_of(target) in allowed


def _offences(name, line, target, names, rules):
    """The rules broken by one import statement's arrow to ``target``, as sentences (none when allowed).

    ``names`` are the names it takes from ``target`` (empty: the module itself).
    """
    src, dst = layer_of(name), layer_of(target)
    where = f"{name}:{line} imports {target}" + (f" ({', '.join(names)})" if names else "")
    out = []
    if src not in rules:
        out.append(f"{where}: layer {src!r} has no row in the rules table")
    elif dst == "cli" and src != "cli":
        out.append(f"{where}: nothing imports the CLI")
    elif not _allowed(name, target, rules):
        out.append(f"{where}: {src} may not import {dst} (allowed: {', '.join(rules[src])})")
    if src != dst and is_private(target):
        out.append(f"{where}: private module of another subpackage")
    hidden = [n for n in names if n.startswith("_")]
    if src != dst and hidden:
        out.append(f"{where}: private name {', '.join(hidden)} of another layer")
    return out


def layer_graph(modules: dict[str, tuple[str, bool]]) -> dict[str, set[str]]:
    """Arrows between layers (``models -> control`` ...), self-arrows left out."""
    known = set(modules)
    graph: dict[str, set[str]] = {}
    for name, (source, is_package) in modules.items():
        for _, target, _ in imports_of(name, source, is_package, known):
            if layer_of(name) != layer_of(target):
                graph.setdefault(layer_of(name), set()).add(layer_of(target))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one member (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(set(graph) | {w for ws in graph.values() for w in ws}):
        if v not in index:
            visit(v)
    return sorted(found)


def violations(modules: dict[str, tuple[str, bool]], rules: dict = RULES) -> list[str]:
    """Every broken rule of a set of modules, one readable line each."""
    known = set(modules)
    out = []
    for name, (source, is_package) in sorted(modules.items()):
        arrows: dict[tuple[int, str], list[str]] = {}
        for line, target, imported in imports_of(name, source, is_package, known):
            arrows.setdefault((line, target), []).extend([imported] if imported else [])
        for (line, target), names in sorted(arrows.items()):
            out += _offences(name, line, target, names, rules)
    for comp in cycles(layer_graph(modules)):
        out.append(f"cycle between subpackages: {' <-> '.join(comp)}")
    return out


def test_the_package_keeps_its_layering():
    found = violations(source_modules())
    assert not found, f"{len(found)} import(s) break ARCHITECTURE.md:\n" + "\n".join(found)


# ---- the checker itself -------------------------------------------------------------------------

BAD_MODULE = textwrap.dedent(
    """
    import mckibben.cli
    from ..sim._kernels import step
    from ..sim.engine import _grid, simulate
    from ..control import pressure

    def later():
        from mckibben.rig import loop
    """
)


def test_the_check_catches_a_planted_bad_module():
    modules = source_modules()
    modules["mckibben.models.bad"] = (BAD_MODULE, False)
    found = [v for v in violations(modules) if v.startswith("mckibben.models.bad:")]
    assert found == [
        "mckibben.models.bad:2 imports mckibben.cli: nothing imports the CLI",
        "mckibben.models.bad:3 imports mckibben.sim._kernels (step): models may not import sim "
        "(allowed: ground, models)",
        "mckibben.models.bad:3 imports mckibben.sim._kernels (step): private module of another subpackage",
        "mckibben.models.bad:4 imports mckibben.sim.engine (_grid, simulate): models may not import sim "
        "(allowed: ground, models)",
        "mckibben.models.bad:4 imports mckibben.sim.engine (_grid, simulate): private name _grid of another layer",
        "mckibben.models.bad:5 imports mckibben.control.pressure: models may not import control "
        "(allowed: ground, models)",
        "mckibben.models.bad:8 imports mckibben.rig.loop: models may not import rig (allowed: ground, models)",
    ]


def test_a_ground_module_may_import_no_subpackage_and_a_lazy_table_counts():
    modules = {
        "mckibben.errors": ("from .layout import Layout\n", False),
        "mckibben.layout": ("def f():\n    from .models import plant\n", False),
        "mckibben.models": ("_LAZY = {'step': '..sim.engine'}\n", True),
        "mckibben.models.plant": ("", False),
        "mckibben.sim.engine": ("", False),
    }
    assert violations(modules) == [
        "mckibben.layout:2 imports mckibben.models.plant: ground may not import models (allowed: ground)",
        "mckibben.models:1 imports mckibben.sim.engine (step): models may not import sim (allowed: ground, models)",
    ]


def test_the_check_finds_a_cycle_between_subpackages():
    modules = {
        "mckibben.models.a": ("from ..control import b\n", False),
        "mckibben.control.b": ("from ..sim import c\n", False),
        "mckibben.sim.c": ("import mckibben.models.a\n", False),
        "mckibben.rig.d": ("from ..sim import c\n", False),
    }
    assert cycles(layer_graph(modules)) == [["control", "models", "sim"]]
    assert "cycle between subpackages: control <-> models <-> sim" in violations(modules)


def test_relative_imports_resolve_from_a_package_and_from_a_module():
    known = {"mckibben.sim", "mckibben.sim.engine", "mckibben.analysis", "mckibben.analysis.metrics"}
    assert imports_of("mckibben.sim", "from .engine import simulate\nfrom ..analysis import metrics\n",
                      True, known) == [(1, "mckibben.sim.engine", "simulate"), (2, "mckibben.analysis.metrics", None)]
    assert imports_of("mckibben.sim.engine", "from . import batch\nfrom .. import errors\nimport numpy\n",
                      False, known) == [(1, "mckibben.sim", "batch"), (2, "mckibben", "errors")]


def _architecture_table() -> dict[str, tuple[str, ...]]:
    """The rules table of ARCHITECTURE.md: ``| layer | may import |`` rows."""
    text = (ROOT / "ARCHITECTURE.md").read_text(encoding="utf-8")
    start = text.index("| layer | may import |")
    rows = {}
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        layer, allowed = (c.strip() for c in line.strip("|").split("|")[:2])
        rows[layer.strip("`")] = tuple(a.strip().strip("`") for a in allowed.split(","))
    return rows


def test_architecture_md_states_the_same_rules():
    assert _architecture_table() == RULES
    text = (ROOT / "ARCHITECTURE.md").read_text(encoding="utf-8")
    for name in GROUND:
        assert re.search(rf"`{re.escape(name)}(\.py)?`", text), name


def test_every_subpackage_has_a_rule():
    layers = {layer_of(m) for m in source_modules()}
    assert layers <= set(RULES), sorted(layers - set(RULES))


def test_importing_the_cli_loads_no_numerical_library_nor_gymnasium():
    code = ("import sys, mckibben.cli; "
            "print(sorted(m for m in ('numba', 'scipy', 'matplotlib', 'gymnasium') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
