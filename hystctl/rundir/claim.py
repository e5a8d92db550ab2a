"""A run folder's ownership: checked before the work, one writer, an earlier result.

``track``, a Monte-Carlo study and ``identify SPEC`` hold their output folder the same way
(:func:`own_folder`): a live writer's lock is refused and the folder checked
(:func:`hystctl.rundir.guards.check_output_folder`) before anything is written; then the lock
is taken (a dead writer's runs are ended from what is on disk) and held while the command
writes. An earlier result is refused, replaced with ``--force`` (:func:`replace_or_refuse`)
or, for ``track``, resumed with ``--resume`` (:func:`earlier_runs`: the COMPLETED runs of
the spec as it is now are kept, by their ``meta.json``).

Nothing here knows a spec's schema: a loaded spec is read through ``path``, ``spec``
(``experiment``, ``model``) and ``runs`` (``run_id``, ``seed``, ``spec``) only.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hystctl.errors import DataError
from hystctl.rundir.folder import count_data_rows, finish_unfinished, json_text, read_meta
from hystctl.rundir.guards import (
    MARKER,
    RUN_FILES,
    FolderOwner,
    check_name,
    check_output_folder,
    clear_run_folder,
    read_folder_owner,
)
from hystctl.rundir.locks import FolderLock
from hystctl.safeio import OutputError, io_errors, remove_stale_temps

__all__ = ["own_folder", "replace_or_refuse", "earlier_runs", "describe", "spec_inputs",
           "end_dead_writers_runs", "completed_meta", "jsonable", "not_track_files", "no_note"]


def no_note(line: str) -> None:
    """Drop a note (no callback given)."""


def spec_inputs(loaded) -> dict[str, Path]:
    """The files a spec's command reads: the spec, and the model files it names."""
    inputs = {"SPEC": loaded.path}
    here = loaded.path.resolve().parent
    for run in [*loaded.runs, None]:
        m = loaded.spec.model if run is None else run.spec.model
        if m is not None and m.kind == "file":
            inputs.setdefault(f"model.path {m.path}", here / m.path)
    return inputs


def not_track_files() -> tuple[str, ...]:
    """A user's files a track folder may hold that ``--force`` keeps: track writes none of
    them at its top level (:data:`hystctl.rundir.guards.RUN_FILES` counts them as hystctl's in an
    identify folder or a run's folder)."""
    return tuple(n for n in RUN_FILES if n != "summary.csv")


@contextmanager
def own_folder(out: Path, *, owner, inputs, force: bool, writes, expected_bytes: float,
               note: Callable[[str], None]):
    """Check ``out`` before any work, then hold its lock while the block writes it.

    In order: a live writer's lock is refused (naming it) and the folder checked
    (:func:`hystctl.rundir.guards.check_output_folder`), both without writing anything; then the
    folder is created, its lock taken (a dead writer's is taken over, said in a note, and the
    runs it left RUNNING are marked INTERRUPTED with their rows), checked again now that no
    one else writes it. The caller decides about an earlier result, then claims the folder
    (:func:`hystctl.rundir.guards.claim_folder`).

    Yields
    ------
    FolderCheck
        What the folder holds (its ``stale`` entries: an earlier result).
    """

    check_name(out)  # before the lock's path is even tested

    def check():
        return check_output_folder(out, owner=owner, inputs=inputs, force=force, writes=writes,
                                   expected_bytes=expected_bytes)

    lock = FolderLock(out)
    if out.is_dir():
        lock.check()
    check()
    created = not out.exists()
    with io_errors(out, "create the folder"):
        out.mkdir(parents=True, exist_ok=True)
    try:
        took_over = lock.acquire()
    except BaseException:
        if created:
            _remove_empty(out)
        raise
    try:
        if took_over:
            note(f"{took_over}; its unfinished runs are marked INTERRUPTED")
            end_dead_writers_runs(out)
        yield check()
    finally:
        lock.release()


def _remove_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def end_dead_writers_runs(out: Path) -> None:
    """Runs left RUNNING by a writer that died: INTERRUPTED, with the rows on disk."""

    remove_stale_temps(out)
    for meta in sorted(out.glob("*/meta.json")):
        finish_unfinished(meta.parent, "interrupted (the process writing it ended)")


def describe(out: Path, stale) -> str:
    """``"summary.csv, 4 run folders: 3 COMPLETED, 1 INTERRUPTED"`` of an earlier result."""


    statuses: Counter = Counter()
    files = []
    for p in stale:
        if p.is_dir() and (p / "meta.json").exists():
            try:
                statuses[str(read_meta(p).get("status"))] += 1
            except DataError:
                statuses["unreadable"] += 1
        else:
            files.append(p.name)
    parts = files
    if statuses:
        n = sum(statuses.values())
        parts = [*files, f"{n} run folder{'s' if n != 1 else ''}: "
                 + ", ".join(f"{v} {k}" for v, k in sorted(
                     ((v, k) for k, v in statuses.items()), reverse=True))]
    return ", ".join(parts) or "an empty result"


def replace_or_refuse(out: Path, check, *, force: bool, what: str,
                      note: Callable[[str], None], keep=(), stale=None) -> None:
    """An earlier result in ``out`` (``stale``, default the check's) is replaced with
    ``force`` (said; ``keep`` names entries left for the command to replace itself), else
    refused."""

    if stale is None:
        stale = [p for p in check.stale if p.name != MARKER]
    if not stale:
        return
    desc = describe(out, stale)
    whose = "this spec" if check.same_owner or check.owner is None else \
        check.owner.describe()
    if not force:
        raise OutputError(f"--out {out}: holds an earlier {what} of {whose} ({desc}); use "
                          "--force to replace it, or choose another folder")
    clear_run_folder(out, keep=keep)
    note(f"{out}: replacing the earlier {what} of {whose} ({desc})")


def earlier_runs(out: Path, check, loaded, *, force: bool, resume: bool,
                 note: Callable[[str], None]) -> dict[str, dict]:
    """What ``track`` does with an earlier result in ``out``.

    Nothing there: nothing. ``force``: it is replaced (said). ``resume``: the completed runs
    of this spec as it is now are kept (their ``meta.json``, by run id); the others are run
    again; a run folder this spec no longer makes refuses the resume. Neither: refused with
    both ways out, so stale runs never sit beside a new summary.
    """

    names = {r.run_id for r in loaded.runs} | {"identify"}
    clash = [p.name for p in check.foreign if p.name in names]
    if clash and not force:
        raise OutputError(f"--out {out}: {', '.join(sorted(clash))} there is not a hystctl run "
                          "folder, and a run of this spec writes it; move it away, or use "
                          "--force to write into it")
    stale = [p for p in check.stale if p.name != MARKER
             and not (p.name in not_track_files() and p.is_file())
             and not _own_identification(p, loaded)]
    if not stale:
        return {}
    if force or not resume:
        if not force:
            whose = "this spec" if check.same_owner else (
                check.owner.describe() if check.owner else "hystctl")
            raise OutputError(
                f"--out {out}: holds an earlier result of {whose} ({describe(out, stale)}); "
                "use --resume to keep its completed runs and run the others, or --force to "
                "replace it"
            )
        replace_or_refuse(out, check, force=True, what="result", note=note,
                           keep=not_track_files(), stale=stale)
        return {}
    if not check.same_owner:
        raise OutputError(f"--resume: {out} holds the results of "
                          f"{check.owner.describe() if check.owner else 'another command'}, "
                          "not of this spec; use --force to replace them")
    ids = {r.run_id for r in loaded.runs}
    alien = [p.name for p in stale if p.is_dir() and p.name not in ids and p.name != "identify"]
    if alien:
        raise OutputError(f"--resume: {out} holds run folders this spec no longer makes "
                          f"({', '.join(sorted(alien)[:4])}{' ...' if len(alien) > 4 else ''}"
                          "): the spec changed since; use --force to replace the earlier "
                          "result")
    end_dead_writers_runs(out)
    kept = {}
    for run in loaded.runs:
        meta = completed_meta(out / run.run_id, run)
        if meta is not None:
            kept[run.run_id] = meta
    return kept


def _own_identification(p: Path, loaded) -> bool:
    """``DIR/identify`` written by ``hystctl identify`` of this same spec (its default
    output is where ``track`` puts its own identification): not an earlier result, since
    track identifies the same model there again."""

    return p.name == "identify" and p.is_dir() and read_folder_owner(p) == FolderOwner.of(
        "identify", loaded.path, loaded.spec.experiment)


def jsonable(data: Any) -> Any:
    """``data`` as meta.json stores it (so a dict can be compared with one read back)."""


    return json.loads(json_text(data))


def completed_meta(folder: Path, run) -> dict | None:
    """The meta.json of a completed run of ``run`` as it is now, or None (run it again)."""

    try:
        meta = read_meta(folder)
    except DataError:
        return None
    row = meta.get("summary")
    if meta.get("status") != "COMPLETED" or not isinstance(row, dict):
        return None
    if meta.get("run") != run.run_id or meta.get("seed") != run.seed or \
            meta.get("spec") != jsonable(run.spec.model_dump(mode="json", exclude={"sweep"})):
        return None
    rows, partial = count_data_rows(folder / "data.csv")
    if partial or rows != meta.get("samples") or rows != row.get("n_samples"):
        return None
    return meta
