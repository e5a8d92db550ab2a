"""Compiled parts and the compiled loop of each (plant, controller) pair.

A plant or a controller with a compiled step hands the loop a :class:`CompiledPlant` or a
:class:`CompiledController`: its ``@njit(inline="always")`` step functions and its
parameters as a tuple (the state is the part's own flat array). :func:`loop_for` returns the
loop of :mod:`hystctl.loop.template` specialised to one pair of parts.

Why a generated module per pair
-------------------------------
Numba inlines a step function into a loop only where the loop names it as a global, and it
caches a compiled function on disk only when the function lives in a source file and its
globals are importable. So :func:`loop_for` writes a copy of the template with the pair's
imports (a few lines) into a cache folder and imports it: the first use of a pair compiles
(about 2 s for the DEA twin with DIHC + PI), every later process loads it from numba's cache
(tens of ms). The file name carries a fingerprint of the template, of every source file of
the hystctl package and of the parts' own modules, so an edit anywhere recompiles -- the
generated loops never run stale code (unlike a plain ``cache=True`` kernel whose inlined
callee changed, see the README).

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
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from hystctl.loop import template

__all__ = ["CompiledPlant", "CompiledController", "loop_for", "specialise", "cache_dir",
           "compiled_steps_apply"]

_PACKAGE = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class CompiledPlant:
    """A plant's compiled steps and parameters (the interface in :mod:`hystctl.loop.template`).

    Attributes
    ----------
    output : numba dispatcher
        ``output(state, params, noise, k, y)``.
    update : numba dispatcher
        ``update(u, state, params)``.
    params : tuple
        Numbers and float arrays, as the steps read them.
    """

    output: Callable
    update: Callable
    params: tuple


@dataclass(frozen=True)
class CompiledController:
    """A controller's compiled step and parameters.

    Attributes
    ----------
    step : numba dispatcher
        ``step(ref, k, y, state, params, out)``.
    params : tuple
        Numbers and float arrays.
    """

    step: Callable
    params: tuple


def cache_dir() -> Path:
    """The folder of the generated loops (module docstring); created if needed."""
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


def _source(imports: dict[str, tuple[str, str]] | None, module=template) -> str:
    text = inspect.getsource(module)
    lines = []
    for line in text.splitlines():
        if line.endswith("# PARTS"):
            continue
        lines.append(line)
        if line.startswith("from hystctl.loop.borrow import") and imports is not None:
            for alias, (mod, name) in imports.items():
                lines.append(f"from {mod} import {name} as {alias}")
    return "\n".join(lines) + "\n"


_LOOPS: dict[tuple, Callable] = {}


def loop_for(plant_output: Callable, plant_update: Callable, controller_step: Callable):
    """The compiled loop (:func:`hystctl.loop.template.run`) of one pair of parts.

    Parameters
    ----------
    plant_output, plant_update, controller_step : numba dispatchers
        The parts' steps (``@njit(inline="always")``), see :mod:`hystctl.loop.template`.

    Returns
    -------
    numba dispatcher
        ``run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, n_out,
        n_cmd)``; one per pair and process (memoized), compiled on first call.
    """
    key = (plant_output, plant_update, controller_step)
    if key in _LOOPS:
        return _LOOPS[key]
    run = specialise(template, plant_output=plant_output, plant_update=plant_update,
                     controller_step=controller_step).run
    _LOOPS[key] = run
    return run


_MODULES: dict[tuple, Any] = {}


def specialise(module, **parts: Callable):
    """A copy of a template module with its ``# PARTS`` imports replaced by ``parts``.

    The mechanism of :func:`loop_for` (module docstring) for any template: the real-time rig
    loop (:mod:`hystctl.rig.host_template`) and the emulator (:mod:`hystctl.rig.emulator_template`)
    use it so that they inline and cache the very steps the simulations run.

    Parameters
    ----------
    module : module
        The template: its lines ending ``# PARTS`` are dropped, and the imports of ``parts``
        are inserted after its ``from hystctl.loop.borrow import`` line.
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
    if all(w is not None for w in where.values()):
        made = _from_file(where, module)  # type: ignore[arg-type]
    else:
        made = _in_memory(parts, module)
    _MODULES[key] = made
    return made


def _from_file(imports: dict[str, tuple[str, str]], module=template):
    source = _source(imports, module)
    h = hashlib.sha256(source.encode())
    h.update(_package_fingerprint().encode())
    for mod, _ in imports.values():
        h.update(_module_source_hash(mod).encode())
    fp = h.hexdigest()[:20]
    slug = "_".join(name for _, name in imports.values())[:80]
    prefix = "loop" if module is template else module.__name__.rpartition(".")[2]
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


def _in_memory(names: dict[str, Any], module=template):
    import types

    source = _source(None, module).replace("@njit(cache=True)", "@njit")
    made = types.ModuleType(f"_hystctl_{module.__name__.rpartition('.')[2]}_in_memory")
    made.__dict__.update(names)
    exec(compile(source, "<hystctl generated loop>", "exec"), made.__dict__)  # noqa: S102
    return made


def compiled_steps_apply(obj: Any, python_steps: tuple[str, ...]) -> bool:
    """Whether ``obj``'s compiled steps compute what its Python steps compute.

    Every class that defines one of the Python steps must either define ``compiled`` too, or
    say that the compiled step it inherits implements its Python steps (a class attribute
    ``compiled_matches_python = True`` in its own body, as the built-in parts whose Python
    hooks feed the parameters of an inherited compiled step). A user's subclass that overrides
    a Python step does neither, so its parent's compiled step is never used in its place.
    """
    for cls in type(obj).__mro__:
        d = cls.__dict__
        if any(m in d for m in python_steps) and not (
            "compiled" in d or d.get("compiled_matches_python", False)
        ):
            return False
        if "compiled" in d:
            return True  # above here, the Python steps are the compiled step's own
    return True
