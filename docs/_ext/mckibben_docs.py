"""Sphinx extension of the mckibben docs.

- Writes the API reference pages (``api/*.rst``) from the ``__all__`` of
  every public module, so that a new public name gets its page without
  editing the docs.
- Makes an unresolved Python cross-reference on a hand-written page (the
  equations page, the user guide, ...) a warning, so that
  ``sphinx-build -W`` fails on it.
- Runs :func:`mckibben.report.reproduce` once into a cache folder (rerun only
  when the package version or its source in git, committed or not, changes)
  and renders ``paper_vs_ours.csv`` and the reproduced figures with two
  directives, ``paper-vs-ours-table`` and ``reproduced-figure``.
"""

from __future__ import annotations

import csv
import hashlib
import importlib
import subprocess
import sys
import types
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)

#: Public modules, in the order that decides where a re-exported object is
#: documented; :func:`public_modules` appends any other it finds.
PREFERRED_MODULES = (
    "mckibben.models",
    "mckibben.control",
    "mckibben.sim",
    "mckibben.analysis",
    "mckibben.analysis.identification",
    "mckibben.experiments",
    "mckibben.experiments.stability",
    "mckibben.experiments.twin",
    "mckibben.experiments.section3",
    "mckibben.experiments.sweep",
    "mckibben.experiments.identification",
    "mckibben.report",
    "mckibben.rig",
    "mckibben.errors",
)
TOP = "mckibben"
#: Pages whose every Python cross-reference must resolve (the hand-written ones).
STRICT_DOCS = {"equations", "readings", "paper_vs_ours", "index"}
STRICT_PREFIXES = ("guide/",)
STAMP = "stamp.txt"


# -- API reference ---------------------------------------------------------------
def public_modules() -> tuple[str, ...]:
    """Every public module: the subpackages of ``mckibben``, the modules named in
    their ``__all__``, and the top-level modules without a leading underscore
    that define ``__all__``."""
    import pkgutil

    top = importlib.import_module(TOP)
    found = []
    for info in pkgutil.iter_modules(top.__path__, TOP + "."):
        if info.name.rpartition(".")[2].startswith("_"):
            continue
        mod = importlib.import_module(info.name)
        if info.ispkg or hasattr(mod, "__all__"):
            found.append(info.name)
        if info.ispkg:
            found += [getattr(mod, n).__name__ for n in mod.__all__
                      if isinstance(getattr(mod, n), types.ModuleType)]
    return PREFERRED_MODULES + tuple(m for m in dict.fromkeys(found) if m not in PREFERRED_MODULES)


def canonical_names() -> dict[int, str]:
    """``id(object) -> "module.name"`` where each public object is documented."""
    where: dict[int, str] = {}
    for modname in public_modules():
        mod = importlib.import_module(modname)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if isinstance(obj, types.ModuleType) or not _documentable(obj):
                continue
            where.setdefault(id(obj), f"{modname}.{name}")
    return where


def _documentable(obj) -> bool:
    # Classes and functions get a page each; plain values (ints, tuples, dicts,
    # may share their id with equal values elsewhere) are listed as constants.
    return callable(obj)


def _title(text: str) -> list[str]:
    return [text, "=" * len(text), ""]


def attribute_doc(modname: str, name: str, obj) -> str:
    """The docstring under ``name = ...`` in the module (or submodule) that assigns it."""
    for mname in sorted(m for m in sys.modules if m == modname or m.startswith(modname + ".")):
        if getattr(sys.modules[mname], name, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(mname).find_attr_docs()
        except Exception:  # noqa: BLE001 -- a module without source: look further
            continue
        if ("", name) in docs:
            return "\n".join(docs[("", name)]).strip()
    return ""


def _data_lines(modname: str, name: str, obj) -> list[str]:
    # autodoc would show the docstring of the value's type (float, tuple) for a
    # re-exported constant, since the package's own source does not document it.
    lines = [f".. py:data:: {name}"]
    text = repr(obj)
    if len(text) <= 100:
        lines.append(f"   :value: {text}")
    doc = "The package version." if name == "__version__" else attribute_doc(modname, name, obj)
    doc = doc or "(not documented)"
    return lines + [""] + [f"   {line}" for line in doc.splitlines()] + [""]


def _module_page(modname: str, where: dict[int, str]) -> list[str]:
    mod = importlib.import_module(modname)
    own, data, elsewhere, submodules = [], [], [], []
    for name in mod.__all__:
        obj = getattr(mod, name)
        full = f"{modname}.{name}"
        if isinstance(obj, types.ModuleType):
            submodules.append(obj.__name__)
        elif not _documentable(obj):
            data.append((name, obj))
        elif where.get(id(obj), full) != full:
            elsewhere.append((name, where[id(obj)]))
        else:
            own.append(name)
    lines = _title(f"``{modname}``") + [f".. automodule:: {modname}", "   :no-members:", ""]
    if own:
        lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in own] + [""]
    if data:
        lines += ["Constants", "---------", ""]
        for name, obj in data:
            lines += _data_lines(modname, name, obj)
    if elsewhere:
        lines += ["The names most programs need, re-exported from the subpackages:" if modname == TOP
                  else "Also exported here (documented where they are defined):", ""]
        lines += [f"- ``{modname}.{n}``: :py:obj:`{target}`" for n, target in elsewhere] + [""]
    if submodules:
        lines += ["Modules:", ""] + [f"- :doc:`{s}`" for s in submodules] + [""]
    return lines


def write_api_pages(app, config) -> None:
    """Write ``api/index.rst`` and one page per public module (config-inited)."""
    out = Path(app.srcdir) / "api"
    out.mkdir(exist_ok=True)
    where = canonical_names()
    pages = {m: _module_page(m, where) for m in (TOP, *public_modules())}
    for name, lines in pages.items():
        _write_if_changed(out / f"{name}.rst", "\n".join(lines))
    _prune_stubs(out / "generated", pages)
    # Name the pages: with ``True`` autosummary scans the documents found by the
    # previous build, and would miss the stubs of a page that is new.
    config.autosummary_generate = [f"api/{name}.rst" for name in pages]
    index = _title("API reference") + [
        "Every public name (the ``__all__`` of each module below), generated from the",
        "docstrings. Units are SI unless a name says otherwise (``p_max_bar``).",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ] + [f"   {name}" for name in pages]
    _write_if_changed(out / "index.rst", "\n".join(index) + "\n")


def _prune_stubs(folder: Path, pages: dict[str, list[str]]) -> None:
    # autosummary never deletes the stub of a name that left __all__, nor we the
    # page of a module that stopped being public.
    for page in folder.parent.glob("*.rst"):
        if page.stem not in pages and page.stem != "index":
            page.unlink()
    listed = {f"{mod}.{line.strip()}" for mod, lines in pages.items() for line in lines
              if line.startswith("   ") and line.strip().isidentifier()}
    for stub in folder.glob("*.rst"):
        if stub.stem not in listed:
            stub.unlink()


def _write_if_changed(path: Path, text: str) -> None:
    # Rewriting an unchanged page would make Sphinx rebuild it every time.
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


# -- strict references on the equations page --------------------------------------
def warn_unresolved(app, env, node, contnode):
    """Warn about an unresolved reference on a strict page; resolve nothing."""
    doc = node.get("refdoc", "")
    if (doc in STRICT_DOCS or doc.startswith(STRICT_PREFIXES)) and node.get("refdomain") == "py":
        logger.warning("unresolved link %r on %s", node.get("reftarget"), node["refdoc"],
                       location=node, type="mckibben", subtype="unresolved-link")
    return None


# -- paper vs ours ----------------------------------------------------------------
def _git(*args: str, cwd: Path) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, cwd=cwd, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "no-git"


def _stamp() -> str:
    """Version, committed source tree and uncommitted source changes of the package."""
    import mckibben

    src = Path(mckibben.__file__).resolve().parent
    tree = _git("rev-parse", "HEAD:./", cwd=src).strip()
    dirty = hashlib.sha1(_git("diff", "HEAD", "--", ".", cwd=src).encode()).hexdigest()[:12]
    return f"mckibben {mckibben.__version__} tree {tree} diff {dirty}\n"


def run_reproduce(app) -> None:
    """Run the reproduction into the cache unless it is there for this version and commit."""
    if not app.config.mckibben_reproduce:
        return
    cache = Path(app.config.mckibben_reproduce_cache)
    stamp = cache / STAMP
    want = _stamp()
    if stamp.exists() and stamp.read_text() == want and (cache / "paper_vs_ours.csv").exists():
        logger.info("mckibben: reproduce cache is current (%s)", cache)
        return
    from mckibben.report import reproduce

    logger.info("mckibben: running reproduce into %s", cache)
    stamp.unlink(missing_ok=True)
    reproduce(cache, progress=False)  # the full calibration: ~35 s on two cores since the starts are screened
    stamp.write_text(want)


def _cache(env) -> Path:
    return Path(env.config.mckibben_reproduce_cache)


class PaperVsOursTable(SphinxDirective):
    """The rows of ``paper_vs_ours.csv`` as a table, or a note when it is not built."""

    has_content = False

    def run(self):
        path = _cache(self.env) / "paper_vs_ours.csv"
        self.env.note_dependency(str(path))
        if not path.exists():
            para = nodes.paragraph(text="This build skipped the reproduction (MCKIBBEN_DOCS_FAST); "
                                        "the full build fills this table.")
            return [nodes.note("", para)]
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        return [_table(rows[0], rows[1:])]


#: Relative column widths of the paper-vs-ours table: with equal widths the
#: long "why" texts made rows a screen tall; a column not named here gets 10.
COLUMN_WIDTHS = {"claim": 16, "figure": 9, "paper": 13, "ours": 19, "verdict": 13, "why": 30}


def _table(header: list[str], body: list[list[str]]) -> nodes.table:
    table = nodes.table(classes=["paper-vs-ours", "colwidths-given"])
    group = nodes.tgroup(cols=len(header))
    table += group
    group += [nodes.colspec(colwidth=COLUMN_WIDTHS.get(name, 10)) for name in header]
    group += nodes.thead("", _row(header))
    group += nodes.tbody("", *[_row(r) for r in body])
    return table


def _row(cells: list[str]) -> nodes.row:
    row = nodes.row()
    for text in cells:
        row += nodes.entry("", nodes.paragraph(text=text))
    return row


class ReproducedFigure(SphinxDirective):
    """A figure written by the reproduction: ``.. reproduced-figure:: fig1d.png``."""

    required_arguments = 1
    has_content = True
    option_spec = {"width": directives.unchanged}

    def run(self):
        name = self.arguments[0]
        cache = _cache(self.env)
        if not (cache / name).exists():
            return [nodes.paragraph(text=f"(figure {name}: built by the full documentation build)")]
        rel = (cache / name).resolve().relative_to(Path(self.env.srcdir).resolve())
        lines = [f".. figure:: /{rel.as_posix()}", f"   :width: {self.options.get('width', '90%')}", ""]
        lines += [f"   {line}" for line in self.content]
        holder = nodes.container()
        self.state.nested_parse(StringList(lines, source=self.get_source_info()[0]), self.content_offset,
                                holder)
        return holder.children


def _summary_abbreviations() -> None:
    """Teach autosummary that "Eq." and "Eqs." do not end a sentence.

    The API tables show each object's first sentence; autosummary cut
    "... of Eq. (6), scaled by pressure" to "... of Eq.".
    """
    from sphinx.ext import autosummary

    known = autosummary.WELL_KNOWN_ABBREVIATIONS
    extra = tuple(a for a in ("Eq.", "Eqs.") if a not in known)
    autosummary.WELL_KNOWN_ABBREVIATIONS += extra


def setup(app):
    _summary_abbreviations()
    app.add_config_value("mckibben_reproduce_cache", "_build/reproduce-cache", "env")
    app.add_config_value("mckibben_reproduce", True, "env")
    app.connect("config-inited", write_api_pages)
    app.connect("builder-inited", run_reproduce)
    app.connect("missing-reference", warn_unresolved)
    app.add_directive("paper-vs-ours-table", PaperVsOursTable)
    app.add_directive("reproduced-figure", ReproducedFigure)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
