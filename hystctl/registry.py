"""The registries: every kind of part hystctl knows, listed once.

A *part* is a plant, a controller, a hysteresis model, a reference signal, a model stage or a
report section. Each has one :class:`Registry` here, a plain mapping from the ``kind:`` a spec
or a model file writes to the ``"module:Class"`` that implements it. Specs, ``hystctl
validate``, the CLI's choices, the runner and the report all read these; adding a kind is one
entry.

The entries are *names*, imported when a kind is first used, so that reading the registry
(``hystctl --help`` lists the model kinds) imports nothing heavy. A spec may also name its own
class, ``kind: python`` with ``target: "package.module:Class"``, for a plant or a controller
(:meth:`Registry.resolve`); the class must derive from the part's base class and implement its
interface (``docs/parts.md``).

====================  =====================================================================
:data:`PLANTS`        simulated and real actuators (``hystctl.plants``)
:data:`CONTROLLERS`   feedforward, feedback and combined controllers (``hystctl.controllers``)
:data:`MODELS`        hysteresis models and their inverses (model files, ``identify``)
:data:`SIGNALS`       references, drives and excitations of a spec (``hystctl.signals``)
:data:`SECTIONS`      report sections, one per paper (``hystctl.report``)
:data:`STAGES`        model stages: a spec's ``model:`` fitted on the plant before the runs
                      (``hystctl.stages.base``)
====================  =====================================================================

:data:`DISTRIBUTIONS` lists the distributions a Monte-Carlo study draws plant parameters from
(``hystctl.spec.distributions``; a spec's ``variations.draw``).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hystctl.errors import InputError

__all__ = ["Entry", "Registry", "PYTHON_KIND", "import_target", "locate_target"]

#: the kind under which a spec names its own class (``target: "package.module:Class"``)
PYTHON_KIND = "python"


@dataclass(frozen=True)
class Entry:
    """One registered kind: where its class lives and what it is.

    Attributes
    ----------
    kind : str
        The name a spec or a model file writes (``kind: dea_twin``).
    target : str
        ``"package.module:attribute"`` of the class (or object) implementing the kind.
    summary : str
        One line for listings (``hystctl validate``, error messages, docs).
    tags : frozenset of str
        Capabilities other parts select by (e.g. ``"fit"``: ``identify`` can fit the model).
    """

    kind: str
    target: str
    summary: str = ""
    tags: frozenset[str] = field(default_factory=frozenset)


def import_target(target: str, *, what: str, search: Path | None = None) -> Any:
    """Import ``"package.module:attribute"``; ``search`` is tried as an import folder too.

    Raises
    ------
    InputError
        The target is malformed, its module cannot be imported, or it has no such attribute.
    """
    mod_name, sep, attr = str(target).partition(":")
    if not sep or not mod_name or not attr or not all(
        p.isidentifier() for p in mod_name.split(".") + attr.split(".")
    ):
        raise InputError(
            f"{what}: target {target!r} is not of the form 'package.module:Class'"
        )
    try:
        module = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        if search is None or exc.name != mod_name.split(".")[0]:
            raise InputError(f"{what}: cannot import {mod_name!r} for target {target!r}: "
                             f"{exc}") from None
        module = _import_from(mod_name, Path(search), what, target)
    except (Exception, SystemExit, KeyboardInterrupt) as exc:  # noqa: BLE001
        # the user's module failed while importing; sys.exit() or a KeyboardInterrupt it
        # raises is its failure too, never a way to end hystctl with the module's exit code
        raise InputError(f"{what}: importing {mod_name!r} for target {target!r} failed: "
                         f"{type(exc).__name__}: {exc}") from None
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InputError(f"{what}: module {mod_name!r} has no {attr!r} (target {target!r})"
                             ) from None
    return obj


def locate_target(target: str, *, what: str, search: Path | None = None) -> str:
    """Check that ``"package.module:attribute"`` names a module that exists, without
    importing it (nothing of it runs, not even its packages' ``__init__``).

    Each level is found by :meth:`importlib.machinery.PathFinder.find_spec` in the folders of
    the level above (the top level also with :func:`importlib.util.find_spec`, for modules
    already imported or built in); ``search`` is tried as an import folder too.

    Returns
    -------
    str
        Where the module's source is (its file, or ``"built-in"``).

    Raises
    ------
    InputError
        The target is malformed or its module is not found.
    """
    import importlib.machinery
    import importlib.util

    mod_name, sep, attr = str(target).partition(":")
    parts = mod_name.split(".")
    if not sep or not mod_name or not attr or not all(
        p.isidentifier() for p in parts + attr.split(".")
    ):
        raise InputError(f"{what}: target {target!r} is not of the form 'package.module:Class'")
    paths = [*sys.path, *([str(Path(search).resolve())] if search is not None else [])]
    found = sys.modules.get(parts[0]).__spec__ if parts[0] in sys.modules else None
    if found is None:
        found = importlib.machinery.PathFinder.find_spec(parts[0], paths)
    if found is None:
        try:
            found = importlib.util.find_spec(parts[0])  # built-in and frozen modules
        except (ImportError, ValueError):
            found = None
    for i in range(1, len(parts)):
        locations = found.submodule_search_locations if found is not None else None
        found = importlib.machinery.PathFinder.find_spec(".".join(parts[: i + 1]),
                                                          list(locations or []))
        if found is None:
            break
    if found is None:
        looked = f" (also looked in {Path(search).resolve()})" if search is not None else ""
        raise InputError(f"{what}: cannot find module {mod_name!r} for target {target!r}"
                         f"{looked}")
    return str(found.origin or "built-in")


def _import_from(mod_name: str, folder: Path, what: str, target: str):
    folder = str(folder.resolve())
    added = folder not in sys.path
    if added:
        sys.path.insert(0, folder)
    try:
        return importlib.import_module(mod_name)
    except (Exception, SystemExit, KeyboardInterrupt) as exc:  # noqa: BLE001 - as above
        raise InputError(f"{what}: cannot import {mod_name!r} for target {target!r} (also "
                         f"looked in {folder}): {type(exc).__name__}: {exc}") from None


class Registry(Mapping[str, Entry]):
    """Kinds of one sort of part, in the order they were registered.

    Parameters
    ----------
    part : str
        What the kinds are, for messages (``"plant"``, ``"controller"``, ...).
    base : str
        ``"module:Class"`` every class of this registry (and a ``python`` target) derives from.
    python : bool
        Whether a spec may name its own class with ``kind: python``.
    """

    def __init__(self, part: str, base: str, *, python: bool = False) -> None:
        self.part = part
        self.base = base
        self.python = python
        self._entries: dict[str, Entry] = {}

    # -- the mapping ---------------------------------------------------------------------
    def __getitem__(self, kind: str) -> Entry:
        return self._entries[kind]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __contains__(self, kind: object) -> bool:
        # a kind a file wrote as a list or a map (``kind: [mpim]``) is simply not a kind
        return isinstance(kind, str) and kind in self._entries

    def __len__(self) -> int:
        return len(self._entries)

    def add(self, kind: str, target: str, summary: str = "", *tags: str) -> None:
        """Register ``kind`` as ``target`` (``"module:Class"``); a kind is registered once."""
        if kind in self._entries or kind == PYTHON_KIND:
            raise ValueError(f"{self.part} kind {kind!r} is already registered")
        self._entries[kind] = Entry(kind, target, summary, frozenset(tags))

    def kinds(self, tag: str | None = None) -> list[str]:
        """Registered kinds, optionally only those with ``tag``."""
        return [k for k, e in self._entries.items() if tag is None or tag in e.tags]

    def valid_text(self, tag: str | None = None) -> str:
        """``"a, b, c"`` (plus ``python`` where allowed), for messages."""
        kinds = self.kinds(tag)
        if self.python:
            kinds = [*kinds, f"{PYTHON_KIND} (target: 'package.module:Class')"]
        return ", ".join(kinds)

    def unknown(self, kind: Any, *, where: str = "", tag: str | None = None) -> InputError:
        """The error for a kind that is not registered (lists the valid ones)."""
        got = "missing" if kind is None else f"unknown {self.part} kind {kind!r}"
        prefix = f"{where}: " if where else ""
        return InputError(f"{prefix}{self.part}.kind: {got}; valid kinds: {self.valid_text(tag)}")

    # -- classes -------------------------------------------------------------------------
    def get(self, kind: str, default: Any = None) -> Any:  # type: ignore[override]
        """The class registered as ``kind`` (imported now), or ``default``."""
        entry = self._entries.get(kind)
        if entry is None:
            return default
        return import_target(entry.target, what=f"{self.part} kind {kind!r}")

    def cls(self, kind: str, *, where: str = "") -> Any:
        """The class registered as ``kind``; an unknown kind raises, listing the valid ones."""
        if kind not in self._entries:
            raise self.unknown(kind, where=where)
        return self.get(kind)

    def base_class(self) -> type:
        """The base class of this registry's parts."""
        return import_target(self.base, what=f"{self.part} base")

    def resolve(self, kind: str, target: str | None = None, *, where: str = "",
                search: Path | None = None) -> type:
        """The class for a spec's ``kind`` (and ``target`` when ``kind`` is ``python``).

        Parameters
        ----------
        kind : str
            A registered kind, or ``"python"``.
        target : str, optional
            ``"package.module:Class"`` for ``kind: python``.
        where : str
            ``file:line`` for messages.
        search : Path, optional
            A folder to import ``target``'s module from when it is not importable as is (the
            spec's folder).

        Raises
        ------
        InputError
            Unknown kind (the valid ones listed), a target that cannot be imported, or a class
            that does not derive from the part's base or leaves its interface unimplemented.
        """
        if kind != PYTHON_KIND:
            return self.cls(kind, where=where)
        prefix = f"{where}: " if where else ""
        if not self.python:
            raise InputError(f"{prefix}{self.part}.kind: 'python' is not available for a "
                             f"{self.part}; valid kinds: {self.valid_text()}")
        if not target:
            raise InputError(f"{prefix}{self.part}.target: required with kind: python "
                             "('package.module:Class')")
        try:
            cls = import_target(target, what=f"{self.part}.target", search=search)
        except InputError as exc:
            raise InputError(f"{prefix}{exc.message}") from None
        base = self.base_class()
        if not (isinstance(cls, type) and issubclass(cls, base)):
            raise InputError(f"{prefix}{self.part}.target: {target!r} is not a subclass of "
                             f"{base.__module__}.{base.__qualname__} (docs/parts.md)")
        missing = sorted(getattr(cls, "__abstractmethods__", ()))
        if missing:
            raise InputError(f"{prefix}{self.part}.target: {target!r} does not implement "
                             f"{', '.join(missing)} of the {self.part} interface (docs/parts.md)")
        return cls
