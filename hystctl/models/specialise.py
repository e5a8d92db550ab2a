"""Copies of a numba template module with its parts' step functions imported by name.

Numba inlines a step function into a loop only where the loop names it as a global, and it
caches a compiled function on disk only when the function lives in a source file and its
globals are importable (a loop taking its steps as arguments is neither inlined nor cached:
the argument's type is the very dispatcher object, new in every process). So
:func:`specialise` writes a copy of a template -- its lines ending ``# PARTS`` replaced by the
imports of the given steps -- into a cache folder and imports it: the first use of a set of
parts compiles, every later process loads it from numba's cache. The file name carries a
fingerprint of the template, of every source file of the hystctl package and of the parts' own
modules, so an edit anywhere recompiles: a generated module never runs stale code.

The mechanism is shared by every layer that runs a per-sample recursion of some part: a
model's sequences (:mod:`hystctl.models.compiled`), the closed loops
(:mod:`hystctl.loop.compiled`), the rig's host and emulator loops. It lives here, the lowest
layer that compiles anything, so that the maths may use it.

The cache folder is ``$HYSTCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/hystctl`` or
``~/.cache/hystctl``, with a sub-folder ``loops``; where it cannot be written a temporary
folder of the process is used (nothing is kept). Steps that are not importable by name (a
function defined inside another, in ``__main__``) are compiled in memory, not cached.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
import tempfile
import types
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["specialise", "cache_dir"]

_PACKAGE = Path(__file__).resolve().parents[1]


def cache_dir() -> Path:
    """The folder of the generated modules (module docstring); created if needed."""
    base = os.environ.get("HYSTCTL_CACHE_DIR")
    if base:
        root = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "hystctl"
    folder = root / "loops"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return folder
    except OSError:
        return _temporary_dir()


@lru_cache(maxsize=1)
def _temporary_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="hystctl-loops-"))


@lru_cache(maxsize=1)
def _package_fingerprint() -> str:
    # every source file of the package: a loop inlines code from several modules, and numba's
    # cache would not notice an edit to any of them
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _importable(fn: Callable) -> tuple[str, str] | None:
    """``(module, name)`` under which ``fn`` can be imported, or None."""
    mod_name = getattr(fn, "__module__", None)
    name = getattr(fn, "__name__", None)
    module = sys.modules.get(mod_name) if mod_name else None
    if module is None or mod_name == "__main__" or getattr(module, name, None) is not fn:
        return None
    return mod_name, name


def _module_source_hash(mod_name: str) -> str:
    module = sys.modules[mod_name]
    path = getattr(module, "__file__", None)
    if path is None or Path(path).resolve().is_relative_to(_PACKAGE):
        return ""  # the package fingerprint covers it
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def _source(imports: dict[str, tuple[str, str]] | None, module) -> str:
    """The template's text, its ``# PARTS`` lines replaced by ``imports`` (after the
    ``from hystctl.loop.borrow import`` line where the template has one, else where its first
    ``# PARTS`` line was)."""
    text = inspect.getsource(module)
    anchor = "from hystctl.loop.borrow import" in text
    lines: list[str] = []
    placed = imports is None
    for line in text.splitlines():
        if line.endswith("# PARTS"):
            if not placed and not anchor:
                lines.extend(f"from {mod} import {name} as {alias}"
                             for alias, (mod, name) in imports.items())
                placed = True
            continue
        lines.append(line)
        if not placed and anchor and line.startswith("from hystctl.loop.borrow import"):
            lines.extend(f"from {mod} import {name} as {alias}"
                         for alias, (mod, name) in imports.items())
            placed = True
    return "\n".join(lines) + "\n"


_MODULES: dict[tuple, Any] = {}


def specialise(module, *, prefix: str | None = None, **parts: Callable):
    """A copy of a template module with its ``# PARTS`` imports replaced by ``parts``.

    Parameters
    ----------
    module : module
        The template: its lines ending ``# PARTS`` are dropped and the imports of ``parts``
        inserted in their place (module docstring).
    prefix : str, optional
        Start of the generated file's name (default: the template module's own name).
    **parts : numba dispatchers
        ``alias=step``: the names the template calls its parts by.

    Returns
    -------
    module
        The generated module (memoized per template and parts in this process).
    """
    key = (module.__name__, *sorted(parts.items(), key=lambda kv: kv[0]))
    if key in _MODULES:
        return _MODULES[key]
    where = {alias: _importable(fn) for alias, fn in parts.items()}
    prefix = prefix or module.__name__.rpartition(".")[2]
    if all(w is not None for w in where.values()):
        made = _from_file(where, module, prefix)  # type: ignore[arg-type]
    else:
        made = _in_memory(parts, module, prefix)
    _MODULES[key] = made
    return made


def _from_file(imports: dict[str, tuple[str, str]], module, prefix: str):
    source = _source(imports, module)
    h = hashlib.sha256(source.encode())
    h.update(_package_fingerprint().encode())
    for mod, _ in imports.values():
        h.update(_module_source_hash(mod).encode())
    fp = h.hexdigest()[:20]
    slug = "_".join(name for _, name in imports.values())[:80]
    folder = cache_dir()
    path = folder / f"{prefix}_{slug}_{fp}.py"
    if not path.is_file() or path.read_text(encoding="utf-8") != source:
        tmp = folder / f".{path.name}.{os.getpid()}.tmp"
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    mod_name = f"_hystctl_{prefix}_{fp}"
    made = sys.modules.get(mod_name)
    if made is None:
        spec = importlib.util.spec_from_file_location(mod_name, path)
        made = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = made
        spec.loader.exec_module(made)
    return made


def _in_memory(names: dict[str, Any], module, prefix: str):
    source = _source(None, module).replace("@njit(cache=True)", "@njit")
    made = types.ModuleType(f"_hystctl_{prefix}_in_memory")
    made.__dict__.update(names)
    exec(compile(source, "<hystctl generated loop>", "exec"), made.__dict__)  # noqa: S102
    return made
