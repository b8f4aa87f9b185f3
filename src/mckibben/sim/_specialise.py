"""Kernels specialised per plug-in, compiled once and cached on disk.

The engine's compiled loops are written once, as *templates*: ordinary
modules whose compiled functions call a few named pieces (a controller law,
a plant's ``advance``, a friction force) that the template does not define
itself. :func:`specialise` writes a small module that binds those names to
the pieces of one plug-in and carries the template's code, imports it, and
returns it. Numba then inlines the pieces (no first-class-function call in
the inner loop) and caches the machine code next to the generated file, so
a second process finds it compiled.

Why not pass the pieces as arguments? Numba types a dispatcher argument by
the identity of the object, so its on-disk cache never hits across
processes (measured: a cache miss on every run, about 0.6 s of compilation
per first call). First-class function types do cache but are called
indirectly, which costs speed in the inner loop.

numba's disk cache is keyed on the generated file alone, while the code it
holds also depends on what that file imports (the layouts' indices, the
inlined pieces). So the generated file carries a digest of the source of
every package module it imports, transitively: a change in any of them (an
upgrade, an edited layout) gives a new file, never a stale compiled kernel.

The generated files live in ``$MCKIBBEN_CACHE_DIR`` if set, else in
``$XDG_CACHE_HOME/mckibben/kernels`` (``~/.cache/mckibben/kernels``), else
in the temporary directory. They are named by a hash of the template source
and the bindings, so a changed template or plug-in gets a new file.

A template marks the place of the bindings with two comment lines,
``# <bindings>`` and ``# </bindings>``; what lies between (default
bindings, so that the template imports and type-checks on its own) is
replaced.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType
from typing import Mapping

from ..errors import OutputError, ParameterError

__all__ = ["specialise", "cache_dir"]

_OPEN = "# <bindings>"
_CLOSE = "# </bindings>"
_LOADED: dict[str, ModuleType] = {}
_BY_REQUEST: dict[tuple, ModuleType] = {}
"""Modules already specialised in this process, by (template, bindings): a repeated request reads no file."""
_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Folder of the generated kernel modules (created on first use)."""
    env = os.environ.get("MCKIBBEN_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "mckibben" / "kernels"
    for candidate in (base, Path(tempfile.gettempdir()) / f"mckibben-kernels-{os.getuid() if hasattr(os, 'getuid') else 0}"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
            probe = candidate / ".write-test"
            probe.write_text("")
            probe.unlink()
            return candidate
        except OSError:
            continue
    raise OutputError(f"`MCKIBBEN_CACHE_DIR` must name a writable folder for compiled kernels; tried {base} and the temporary folder")


_IMPORT = re.compile(r"^\s*(?:from\s+(\.*[\w.]*)\s+import\s+([\w, ()]+)|import\s+([\w.]+))", re.MULTILINE)
_SOURCES: dict[str, str] = {}
"""Package modules' source text by name, read once per process (for the dependency digest)."""


def _module_source(name: str) -> str | None:
    """The source of module ``name`` if it is one of the package's files (else None)."""
    if name in _SOURCES:
        return _SOURCES[name]
    text = None
    if name == "mckibben" or name.startswith("mckibben."):
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        if spec is not None and spec.origin and spec.origin.endswith(".py"):
            text = Path(spec.origin).read_text(encoding="utf-8")
    _SOURCES[name] = text
    return text


def _imported(text: str, module: str, is_package: bool) -> set[str]:
    """Package modules that ``text`` (the source of ``module``) imports, relative imports resolved."""
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for base, names, plain in _IMPORT.findall(text):
        target = plain or base
        if target.startswith("."):
            try:
                target = importlib.util.resolve_name(target, package)
            except (ImportError, ValueError):
                continue
        if not (target == "mckibben" or target.startswith("mckibben.")):
            continue
        found.add(target)
        for n in (names or "").replace("(", " ").replace(")", " ").split(","):  # `from pkg import module`
            n = n.strip().split(" as ")[0].strip()
            if n.isidentifier():
                found.add(f"{target}.{n}")
    return found


def _dependency_digest(source: str) -> str:
    """A digest of the source of every package module ``source`` imports, transitively."""
    seen: dict[str, str] = {}
    todo = sorted(_imported(source, "mckibben.sim", True))
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        text = _module_source(name)
        if text is None:
            continue
        seen[name] = text
        todo.extend(sorted(_imported(text, name, _is_package(name)) - set(seen)))
    h = hashlib.sha1()
    for name in sorted(seen):
        h.update(name.encode("utf-8") + b"\0" + seen[name].encode("utf-8") + b"\0")
    return h.hexdigest()[:16]


def _is_package(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    return bool(spec is not None and spec.submodule_search_locations)


def _template_source(template: str) -> str:
    spec = importlib.util.find_spec(template)
    if spec is None or spec.origin is None:
        raise ParameterError(f"`template` must name an importable kernel module; got {template!r}")
    return Path(spec.origin).read_text(encoding="utf-8")


def _render(source: str, bindings: Mapping[str, str], template: str) -> str:
    head, sep, rest = source.partition(_OPEN)
    if not sep:
        raise ParameterError(f"`template` {template!r} must have a '{_OPEN}' line")
    _, sep2, tail = rest.partition(_CLOSE)
    if not sep2:
        raise ParameterError(f"`template` {template!r} must have a '{_CLOSE}' line")
    lines = [_OPEN]
    for name, target in sorted(bindings.items()):
        module, _, attr = target.partition(":")
        if not (name.isidentifier() and module and attr.isidentifier()):
            raise ParameterError(f"`bindings[{name!r}]` must be 'package.module:attribute'; got {target!r}")
        lines.append(f"from {module} import {attr} as {name}")
    lines.append(_CLOSE)
    body = head + "\n".join(lines) + tail
    banner = (f"# Generated by mckibben.sim from {template}; do not edit (rewritten when stale).\n"
              f"# Dependencies' digest: {_dependency_digest(body)}\n")
    return banner + body


def specialise(template: str, bindings: Mapping[str, str]) -> ModuleType:
    """The module ``template`` with ``bindings`` (name -> ``"module:attr"``), compiled lazily and cached.

    The returned module is the same object for the same template and
    bindings within a process; across processes numba's cache (next to the
    generated file) skips the compilation.
    """
    request = (template, tuple(sorted(bindings.items())))
    mod = _BY_REQUEST.get(request)
    if mod is not None:
        return mod
    source = _render(_template_source(template), bindings, template)
    digest = hashlib.sha1(source.encode("utf-8")).hexdigest()[:16]
    stem = f"{template.rsplit('.', 1)[-1].lstrip('_')}_{digest}"
    with _LOCK:
        mod = _LOADED.get(stem)
        if mod is not None:
            _BY_REQUEST[request] = mod
            return mod
        folder = cache_dir()
        path = folder / f"{stem}.py"
        if not path.exists() or path.read_text(encoding="utf-8") != source:
            tmp = folder / f".{stem}.{os.getpid()}.tmp"
            tmp.write_text(source, encoding="utf-8")
            os.replace(tmp, path)
        name = f"mckibben_kernels_{stem}"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        _LOADED[stem] = mod
        _BY_REQUEST[request] = mod
        return mod
