"""Output guards: check every path a command will write *before* the command does any work.

The rule is that no output ever replaces an input or a user's file unless the user says so
(``--force``). A command calls, for each output, before it reads a sample or fits a weight:

- :func:`check_output_file` for a file (``identify --out MODEL.yaml``, ``predict --out``):
  refused when it is any input (the same file after resolving links and hard links: a
  recording is never overwritten by a model), when it exists (unless ``force``), when it is
  a folder, device, FIFO or socket (never, even with ``force``), when its folder is missing,
  not writable or short of space. A symlink is written through to its target.
- :func:`check_output_folder` for a run folder (``track --out DIR``, ``identify SPEC --out
  DIR``): refused when it is a file, when it holds things that are not a hystctl run folder
  or are the results of another spec (unless ``force``; a user's files beside the results of
  the same spec are kept and allowed), when a file it will write is an
  input (never), when it cannot be created or written, or when the estimated bytes do not
  fit on its file system.

A run folder says whose it is in :data:`MARKER` (``.hystctl-folder.json``: command, spec file,
experiment, when), written by :func:`claim_folder` once the checks pass; folders written
before the marker existed are recognized by their ``summary.csv`` and ``*/meta.json``.
:func:`clear_run_folder` removes hystctl's own entries (and only those) when a re-run
replaces an old result, so stale runs never sit beside a new summary.

Messages read ``--out PATH: what is wrong; what would be right``. Nothing here prints.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hystctl.rundir.locks import LOCK_NAME
from hystctl.safeio import (
    OutputError,
    atomic_write,
    describe_os_error,
    kind_of,
    temp_path,
)

__all__ = [
    "OutputError",
    "MARKER",
    "RUN_FILES",
    "Inputs",
    "same_file",
    "check_not_input",
    "check_free_space",
    "probe_writable",
    "check_output_file",
    "check_name",
    "FolderOwner",
    "FolderCheck",
    "read_folder_owner",
    "hystctl_entries",
    "check_output_folder",
    "claim_folder",
    "clear_run_folder",
]

#: the file that says a folder is a hystctl run folder, and whose
MARKER = ".hystctl-folder.json"
#: files hystctl writes in a run folder or in one run's folder (an identification folder of
#: the piezo paper's CRPI stage holds its parts' models and data too)
RUN_FILES = ("summary.csv", "meta.json", "data.csv", "model.yaml", "fit.json", "pi.yaml",
             "rdpi.yaml", "h2.yaml", "coupling.yaml", "data_load.csv", "data_coupling.csv")
#: ... and a Monte-Carlo study at its top (hystctl.engine.study)
RUN_FILES += ("study.csv", "study.json", "bands.png", "bands.pdf")

#: inputs of a command: ``{"--data": "a.csv", "SPEC": "spec.yaml"}`` or just paths
Inputs = Mapping[str, "str | os.PathLike | None"] | Iterable["str | os.PathLike | None"]


def _label(option: str, path: str | os.PathLike) -> str:
    return f"{option} {os.fspath(path)}" if option else os.fspath(path)


def _inputs(inputs: Inputs | None) -> list[tuple[str, Path]]:
    if not inputs:
        return []
    items = inputs.items() if isinstance(inputs, Mapping) else (("", p) for p in inputs)
    return [(name, Path(p)) for name, p in items if p is not None]


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` are one file: same inode when both exist (links, hard links,
    ``./x`` and ``x``), else the same path after resolving links."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_not_input(
    path: str | os.PathLike, inputs: Inputs | None, *, option: str = "--out", error=None
) -> None:
    """Refuse ``path`` when it is one of ``inputs`` (whatever ``--force`` says).

    Raises
    ------
    OutputError
        ``--out a.csv: is the input file (--data a.csv); write the result to another file``.
    """
    cls = error or OutputError
    for name, inp in _inputs(inputs):
        if same_file(path, inp):
            what = f"{name} {inp}" if name else str(inp)
            raise cls(f"{_label(option, path)}: is the input file ({what}); write the result "
                      "to another file (an input is never overwritten, even with --force)")


def _existing_ancestor(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def probe_writable(folder: str | os.PathLike, *, path: str | os.PathLike | None = None,
                   option: str = "--out", error=None) -> None:
    """Create and remove a file in ``folder`` to learn that it is writable (the only test that
    also sees a read-only mount, an ACL or a full inode table; ``os.access`` sees none).

    ``path`` is the output the user named (for the message; default ``folder``).

    Raises
    ------
    OutputError
        ``--out out/m.yaml: cannot write in out: read-only file system; ...``.
    """
    cls = error or OutputError
    probe = temp_path(Path(folder) / "probe")
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise cls(f"{_label(option, path or folder)}: cannot write in {folder}: "
                  f"{describe_os_error(exc)}") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:  # pragma: no cover - created a moment ago
        pass


def check_free_space(
    folder: str | os.PathLike, nbytes: float, *, path: str | os.PathLike | None = None,
    option: str = "--out", error=None
) -> None:
    """Refuse when the file system of ``folder`` has less than ``nbytes`` [bytes] free.

    ``path`` is the output the user named (for the message; default ``folder``).

    Where the free space cannot be known (a file system that does not say), nothing is
    refused: the write itself then fails with a clear message (:mod:`hystctl.safeio`).
    """
    if nbytes <= 0:
        return
    cls = error or OutputError
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return
    if free < nbytes:
        raise cls(
            f"{_label(option, path or folder)}: needs about {_mb(nbytes)}, only {_mb(free)} "
            "free on its "
            "file system; free some space or choose another folder"
        )


def _mb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e9 else f"{n / 1e6:.3g} MB"


def _check_parent(path: Path, option: str, create: bool, cls) -> Path:
    """The folder a new file or folder ``path`` goes in: it must be a folder (or, with
    ``create``, creatable: its nearest existing ancestor a folder)."""
    parent = Path(os.path.abspath(path)).parent
    if parent.is_dir():
        return parent
    if parent.exists() or not create:
        if parent.exists():
            raise cls(f"{_label(option, path)}: {parent} is a {_kind(parent)}, not a folder; "
                      "fix the path")
        raise cls(f"{_label(option, path)}: the folder {parent} does not exist; create it or "
                  "choose another path")
    anc = _existing_ancestor(parent)
    if not anc.is_dir():
        raise cls(f"{_label(option, path)}: {anc} is a {_kind(anc)}, not a folder; fix the path")
    return anc


def check_name(path: str | os.PathLike, *, option: str = "--out", error=None) -> None:
    """Refuse a path the file system cannot hold: a name longer than 255 bytes, or a path
    longer than 4096 (``ENAMETOOLONG``), before anything tests or creates it.

    Raises
    ------
    OutputError
        Naming the part that is too long and its length.
    """
    cls = error or OutputError
    raw = os.fsencode(path)
    for part in raw.split(b"/"):
        if len(part) > _NAME_MAX:
            shown = os.fsdecode(part)
            raise cls(f"{option}: the name {shown[:40]}... is {len(part)} bytes long; a file "
                      f"or folder name may have at most {_NAME_MAX} bytes: give a shorter name")
    if len(raw) > _PATH_MAX:
        raise cls(f"{option}: the path is {len(raw)} bytes long; at most {_PATH_MAX}: give a "
                  "shorter path")


#: the longest file name and path (Linux and macOS: NAME_MAX, PATH_MAX) [bytes]
_NAME_MAX, _PATH_MAX = 255, 4096


def _kind(p: Path) -> str:
    try:
        return kind_of(os.stat(p).st_mode)
    except OSError:
        return "missing path"


def check_output_file(
    path: str | os.PathLike,
    *,
    inputs: Inputs | None = None,
    force: bool = False,
    option: str = "--out",
    expected_bytes: float = 0,
    error=None,
) -> Path:
    """Check a file a command will write, before the command does any work.

    Parameters
    ----------
    path : str or PathLike
        The output file.
    inputs : mapping or iterable, optional
        Every file the command reads, ideally as ``{"--data": path, ...}`` so the message can
        name the option; ``path`` may be none of them.
    force : bool
        Allow replacing an existing regular file (``--force``).
    option : str
        The option that gave ``path``, for messages.
    expected_bytes : float
        Estimated size of the output [bytes], checked against the free space.
    error : type of HystctlError, optional
        Raised instead of :class:`OutputError`.

    Returns
    -------
    Path
        The file to write: ``path``, or its target when ``path`` is a symlink (written
        through, the link kept; :func:`hystctl.safeio.atomic_write` does the same).

    Raises
    ------
    OutputError
        ``path`` is an input (even with ``force``); exists and ``force`` is false; exists
        read-only (even with ``force``); is a folder, device, FIFO or socket (always); its
        folder is missing, not a folder, not writable, or short of ``expected_bytes``.
    """
    cls = error or OutputError
    p = Path(path)
    check_name(p, option=option, error=cls)
    check_not_input(p, inputs, option=option, error=cls)
    target = Path(os.path.realpath(p)) if p.is_symlink() else p
    via = f" (the target of the link {p})" if target != p else ""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise cls(f"{_label(option, p)}: {describe_os_error(exc)}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise cls(f"{_label(option, p)}: {target}{via} is a folder; give a file name")
        if not stat.S_ISREG(st.st_mode):
            raise cls(f"{_label(option, p)}: {target}{via} is a {kind_of(st.st_mode)}, not a "
                      "regular file; hystctl never writes into or replaces one: give a file "
                      "name")
        if not force:
            raise cls(f"{_label(option, p)}: {target}{via} exists; use --force to replace it, "
                      "or choose another file")
        if not os.access(target, os.W_OK):
            raise cls(f"{_label(option, p)}: {target}{via} is read-only; make it writable "
                      "(chmod u+w) to replace it, or choose another file")
    folder = _check_parent(target, option, False, cls)
    probe_writable(folder, path=p, option=option, error=cls)
    check_free_space(folder, expected_bytes, path=p, option=option, error=cls)
    return target


@dataclass(frozen=True)
class FolderOwner:
    """Who a run folder belongs to.

    Attributes
    ----------
    command : str
        ``"track"`` or ``"identify"``.
    spec : str
        The spec file, as an absolute resolved path (``""`` when there is none).
    experiment : str
        The spec's ``experiment:`` name.
    """

    command: str
    spec: str = ""
    experiment: str = ""

    @classmethod
    def of(cls, command: str, spec: str | os.PathLike | None = None,
           experiment: str = "") -> FolderOwner:
        """An owner with ``spec`` resolved (``./a.yaml`` and ``a.yaml`` are one spec)."""
        return cls(command, os.path.realpath(spec) if spec else "", experiment)

    def describe(self) -> str:
        what = f"experiment {self.experiment!r}" if self.experiment else "results"
        src = f" of {self.spec}" if self.spec else ""
        return f"{what}{src}, written by hystctl {self.command}"


@dataclass
class FolderCheck:
    """What :func:`check_output_folder` found.

    Attributes
    ----------
    path : Path
        The folder (a symlink's target when the option named a link).
    exists : bool
        Whether it existed.
    owner : FolderOwner or None
        Whose results it held (``None``: empty, new, or not a hystctl folder).
    same_owner : bool
        Whether those results are the caller's own (a re-run of the same spec).
    stale : list of Path
        hystctl entries already there (run folders, summary, identify files): a re-run
        replaces them (:func:`clear_run_folder`) or resumes them, never leaves them beside
        its own.
    foreign : list of Path
        Entries that are not hystctl's (kept in every case; only with ``force``).
    """

    path: Path
    exists: bool
    owner: FolderOwner | None = None
    same_owner: bool = False
    stale: list[Path] = field(default_factory=list)
    foreign: list[Path] = field(default_factory=list)


def read_folder_owner(folder: str | os.PathLike) -> FolderOwner | None:
    """The owner recorded in ``folder`` (its :data:`MARKER`, or for a folder written before
    markers existed the ``experiment`` and ``source`` of a run's ``meta.json``); ``None``
    when ``folder`` is not recognizably a hystctl run folder."""
    folder = Path(folder)
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        return FolderOwner(str(data.get("command", "")), str(data.get("spec", "")),
                           str(data.get("experiment", "")))
    except FileNotFoundError:
        pass
    except (OSError, ValueError, AttributeError):
        return FolderOwner("unknown")  # a damaged marker is still hystctl's
    metas = sorted(folder.glob("*/meta.json"))
    for meta in metas:
        try:
            data = json.loads(meta.read_text(encoding="utf-8"))
            src = data.get("source") or ""
            return FolderOwner("track", os.path.realpath(src) if src else "",
                               str(data.get("experiment", "")))
        except (OSError, ValueError, AttributeError):
            continue
    if (folder / "summary.csv").is_file() or metas:
        return FolderOwner("track")
    if (folder / "model.yaml").is_file() and (folder / "fit.json").is_file():
        return FolderOwner("identify")
    return None


def _json_object(path: Path) -> dict | None:
    try:
        if path.stat().st_size > 64 << 20:  # far beyond any meta.json or fit.json written
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _proves_ours(p: Path, names: set[str]) -> bool:
    """Whether our own record says ``p`` was written by hystctl: its marker, a ``meta.json``
    naming this folder as its run (with hystctl's version), or an identify stage's
    ``fit.json`` (a fit's record: its method, samples and error). File names alone prove
    nothing: a user's ``session1/`` holding a ``data.csv`` and a ``model.yaml`` is the user's,
    and ``--force`` never removes it."""
    if MARKER in names:
        return True
    if "meta.json" in names:
        meta = _json_object(p / "meta.json")
        versions = meta.get("versions") if meta else None
        if meta and meta.get("run") == p.name and isinstance(versions, dict) \
                and "hystctl" in versions:
            return True
    if "fit.json" in names and "model.yaml" in names:
        fit = _json_object(p / "fit.json")
        if fit and {"method", "n_samples", "rms_pct"} <= fit.keys():
            return True
    return False


def _is_run_subfolder(p: Path) -> bool:
    """A folder of one run (``meta.json``) or an identify stage (``model.yaml``), holding
    nothing but hystctl's files, and proved ours by its own record (:func:`_proves_ours`)."""
    try:
        names = {e.name for e in os.scandir(p)}
    except OSError:
        return False
    if not ({"meta.json", "model.yaml"} & names):
        return False
    if not all(n in RUN_FILES or n in (MARKER, LOCK_NAME) or n.endswith(".tmp") for n in names):
        return False
    return _proves_ours(p, names)


def hystctl_entries(folder: str | os.PathLike) -> tuple[list[Path], list[Path]]:
    """Split ``folder``'s entries into hystctl's own (files of :data:`RUN_FILES`, the marker,
    run folders holding only those) and the rest; the lock is in neither."""
    own, other = [], []
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except OSError:
        return own, other
    for e in entries:
        p = Path(e.path)
        if e.name == LOCK_NAME:
            continue
        if e.name == MARKER or (e.name in RUN_FILES and e.is_file(follow_symlinks=False)):
            own.append(p)
        elif e.is_dir(follow_symlinks=False) and _is_run_subfolder(p):
            own.append(p)
        else:
            other.append(p)
    return own, other


def _names(paths: Sequence[Path], n: int = 4) -> str:
    shown = ", ".join(p.name for p in paths[:n])
    return shown + (f" and {len(paths) - n} more" if len(paths) > n else "")


def check_output_folder(
    path: str | os.PathLike,
    *,
    owner: FolderOwner,
    inputs: Inputs | None = None,
    force: bool = False,
    writes: Sequence[str] = (),
    expected_bytes: float = 0,
    option: str = "--out",
    error=None,
) -> FolderCheck:
    """Check a run folder a command will write, before the command does any work.

    Parameters
    ----------
    path : str or PathLike
        The folder (created later by the command, if missing).
    owner : FolderOwner
        Who is about to write (:meth:`FolderOwner.of`): the same spec may re-use its folder.
    inputs : mapping or iterable, optional
        Every file the command reads; none may be among the files it writes there.
    force : bool
        Write into a folder that is not a hystctl run folder, or holds another spec's
        results (``--force``). Hystctl's own entries are then replaced; others are kept.
    writes : sequence of str
        Names (relative to ``path``) the command writes, e.g. ``("model.yaml", "fit.json",
        "data.csv")``; each is checked against the inputs and must not be a folder or device.
    expected_bytes : float
        Estimated bytes the command writes [bytes] (:func:`hystctl.resources.size_runs`).
    option : str
        The option that gave ``path``, for messages.

    Returns
    -------
    FolderCheck
        What is there; the caller takes the lock (:mod:`hystctl.rundir.locks`), then
        :func:`claim_folder`, then replaces ``stale`` (:func:`clear_run_folder`) or resumes.

    Raises
    ------
    OutputError
        See above; the message names the folder, what is in the way, and ``--force`` where
        it would help.
    """
    cls = error or OutputError
    p = Path(path)
    check_name(p, option=option, error=cls)
    folder = Path(os.path.realpath(p)) if p.is_symlink() else p
    label = _label(option, p)
    for name in writes:
        check_not_input(folder / name, inputs, option=option, error=cls)
    if not folder.exists():
        if p.is_symlink():
            raise cls(f"{label}: is a link to {folder}, which does not exist; create the "
                      "folder or give another path")
        anc = _check_parent(folder, option, True, cls)
        probe_writable(anc, path=p, option=option, error=cls)
        check_free_space(anc, expected_bytes, path=p, option=option, error=cls)
        return FolderCheck(folder, exists=False)
    if not folder.is_dir():
        raise cls(f"{label}: is a {_kind(folder)}, expected a folder; give a folder path "
                  "(an existing file is never replaced by a folder)")
    for name in writes:
        q = folder / name
        if q.exists() and not q.is_file():
            raise cls(f"{label}: {q} is a {_kind(q)}, expected a file (or nothing); move it "
                      "away or choose another folder")
    own, other = hystctl_entries(folder)
    for name, inp in _inputs(inputs):
        real = Path(os.path.realpath(inp))
        for entry in own:
            if real == Path(os.path.realpath(entry)) or Path(os.path.realpath(entry)) in \
                    real.parents:
                what = f"{name} {inp}" if name else str(inp)
                raise cls(f"{label}: holds the input {what} among the results a re-run "
                          "replaces; move the input out of the run folder first")
    found = read_folder_owner(folder)
    same = found is not None and found == owner
    # a user's own files in a folder this spec already owns (notes beside the runs) are fine:
    # hystctl never removes or writes them
    if other and not force and not same:
        kind = "is not a hystctl run folder" if found is None else \
            "holds files that are not hystctl's"
        raise cls(f"{label}: exists and {kind} ({_names(other)}); choose a new or empty "
                  "folder, or use --force to write into it (hystctl replaces only its own "
                  "files there)")
    if found is not None and not same and not force:
        raise cls(f"{label}: holds the results of another spec ({found.describe()}); choose "
                  "another folder, or use --force to replace them")
    if found is None and not force:
        clash = [folder / n for n in writes if (folder / n).exists()]
        if clash:
            raise cls(f"{label}: {_names(clash)} already exist(s) there and are not "
                      "hystctl's results; use --force to replace them, or choose another "
                      "folder")
    probe_writable(folder, path=p, option=option, error=cls)
    check_free_space(folder, expected_bytes, path=p, option=option, error=cls)
    return FolderCheck(folder, exists=True, owner=found, same_owner=same, stale=own,
                       foreign=other)


def claim_folder(folder: str | os.PathLike, owner: FolderOwner, *, error=None) -> Path:
    """Create ``folder`` if needed and record ``owner`` in its :data:`MARKER` (atomically).

    Call it after :func:`check_output_folder` and after taking the folder's lock.
    """
    cls = error or OutputError
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cls(f"{folder}: cannot create the folder: {describe_os_error(exc)}") from None
    data: dict[str, Any] = {
        "command": owner.command,
        "spec": owner.spec,
        "experiment": owner.experiment,
        "claimed": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    return atomic_write(folder / MARKER, json.dumps(data, indent=2) + "\n", error=cls)


def clear_run_folder(folder: str | os.PathLike, *, keep: Iterable[str] = (),
                     error=None) -> list[Path]:
    """Remove hystctl's own entries of ``folder`` (run folders, summary, model files), so a
    re-run that replaces an old result leaves no stale runs; anything else is kept.

    Parameters
    ----------
    keep : iterable of str
        Names to keep (e.g. ``("identify",)`` when the identified model is re-used).

    Returns
    -------
    list of Path
        What was removed (the marker is kept: the folder is still claimed).
    """
    cls = error or OutputError
    keep = set(keep) | {MARKER}
    own, _ = hystctl_entries(folder)
    removed = []
    for p in own:
        if p.name in keep:
            continue
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        except OSError as exc:
            raise cls(f"{p}: cannot remove the old result: {describe_os_error(exc)}") from None
        removed.append(p)
    return removed
