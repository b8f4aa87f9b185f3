"""The documentation builds with warnings as errors, and its links resolve.

One build per session, with ``MCKIBBEN_DOCS_FAST=1``: the gallery pages are
made without running the examples and the reproduction is skipped (``.ci/run``
does the full ``sphinx-build -W`` build, which runs both). The test build uses
Sphinx's ``basic`` theme and every core (``-j auto``): furo, the site's theme,
rebuilds its whole navigation tree on each of the ~350 pages, three quarters of
a build's time, while what is checked here (the page bodies, their links, the
inventory, the warnings of the sources and docstrings) does not depend on the
theme; the full build in ``.ci/run`` uses furo with ``-W``.
"""

from __future__ import annotations

import csv
import importlib
import os
import posixpath
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest
from docutils import nodes
from sphinx import addnodes
from sphinx.util.inventory import InventoryFile

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

import mckibben_docs  # noqa: E402

PUBLIC = ("mckibben",) + mckibben_docs.public_modules()
XREF = re.compile(r'(<a class="reference internal" href="([^"]*)"[^>]*>)?<code class="xref py[^"]*">')


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs")
    env = dict(os.environ, MCKIBBEN_DOCS_FAST="1", MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", "-j", "auto", "-D", "html_theme=basic",
           "-d", str(out / "doctrees"), str(DOCS), str(out / "html")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    return proc, out / "html"


def _html(built, name: str) -> str:
    proc, html = built
    assert proc.returncode == 0, proc.stderr[-4000:]
    return (html / name).read_text(encoding="utf-8")


def _inventory(built) -> dict:
    proc, html = built
    assert proc.returncode == 0, proc.stderr[-4000:]
    with (html / "objects.inv").open("rb") as fh:
        inv = InventoryFile.load(fh, "", posixpath.join)
    return {name: entry for kind in inv.values() for name, entry in kind.items()}


def test_build_succeeds_with_warnings_as_errors(built):
    proc, html = built
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr
    assert (html / "index.html").exists()


def test_every_equation_has_its_formula_and_its_code_or_says_it_has_none(built):
    page = _html(built, "equations.html")
    entries = dict(re.findall(r"<dt>Eq\. \((\d+)\)</dt><dd>(.*?)</dd>", page, flags=re.S))
    assert sorted(map(int, entries)) == list(range(1, 23))
    for n, body in entries.items():
        assert 'class="math' in body, n
        linked = re.search(r'<a class="reference internal"[^>]*><code class="xref py', body)
        assert linked or "not implemented" in body, n


def test_every_equation_link_resolves(built):
    proc, html = built
    page = _html(built, "equations.html")
    links = XREF.findall(page)
    assert len(links) >= 22
    unresolved = [m.group(0) for m in XREF.finditer(page) if not m.group(1)]
    assert unresolved == []
    for _, href in links:
        target, _, anchor = href.partition("#")
        text = (html / target).read_text(encoding="utf-8")
        assert f'id="{anchor}"' in text, href


def test_gallery_has_a_page_per_example(built):
    proc, html = built
    examples = sorted(p.stem for p in (ROOT / "examples").glob("*.py"))
    assert examples
    index = _html(built, "gallery/index.html")
    for stem in examples:
        page = _html(built, f"gallery/{stem}.html")
        assert "<h1>" in page, stem
        assert f"{stem}.html" in index, stem


def _public_names():
    for modname in PUBLIC:
        mod = importlib.import_module(modname)
        for name in mod.__all__:
            yield modname, name, getattr(mod, name)


def test_api_reference_lists_every_public_name(built):
    inv = _inventory(built)
    documented = {}
    for full in inv:
        modname, _, name = full.rpartition(".")
        if modname in PUBLIC:
            documented.setdefault(name, []).append(getattr(importlib.import_module(modname), name, None))
    missing = []
    for modname, name, obj in _public_names():
        if isinstance(obj, types.ModuleType):
            ok = obj.__name__ in inv
        else:
            ok = f"{modname}.{name}" in inv or any(o is obj for o in documented.get(name, []))
        if not ok:
            missing.append(f"{modname}.{name}")
    assert missing == []


def test_every_public_object_and_constant_has_a_docstring():
    where = mckibben_docs.canonical_names()
    undocumented = []
    for modname, name, obj in _public_names():
        if isinstance(obj, types.ModuleType) or name == "__version__":
            continue
        if id(obj) in where:
            doc = obj.__doc__ or ""
        else:  # a constant: the string under its assignment
            doc = mckibben_docs.attribute_doc(modname, name, obj)
        if not doc.strip():
            undocumented.append(f"{modname}.{name}")
    assert undocumented == []


def test_paper_vs_ours_page_without_the_reproduction_says_so(built):
    page = _html(built, "paper_vs_ours.html")
    cache = DOCS / "_build" / "reproduce-cache" / "paper_vs_ours.csv"
    if cache.exists():
        with cache.open(newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == ["claim", "figure", "paper", "ours", "verdict", "why"]
        assert page.count("<tr") == len(rows)
    else:
        assert "skipped the reproduction" in page


def test_unresolved_link_on_a_hand_written_page_is_a_warning(monkeypatch):
    said = []
    monkeypatch.setattr(mckibben_docs.logger, "warning", lambda *a, **k: said.append(a))
    node = addnodes.pending_xref("", refdomain="py", reftype="func", reftarget="mckibben.nope",
                                 refdoc="equations")
    assert mckibben_docs.warn_unresolved(None, None, node, nodes.literal()) is None
    assert said and "mckibben.nope" in said[0]
    said.clear()
    node["refdoc"] = "guide/simulate"
    mckibben_docs.warn_unresolved(None, None, node, nodes.literal())
    assert said and "guide/simulate" in said[0]
    said.clear()
    node["refdoc"] = "api/generated/mckibben.sim.simulate"
    mckibben_docs.warn_unresolved(None, None, node, nodes.literal())
    assert said == []
