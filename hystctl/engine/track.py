"""Run an experiment spec: identify (if asked), then every run, in parallel, into a run folder.

:func:`run_spec` is what ``hystctl track SPEC`` and the report call; it schedules, the run
engine runs (:func:`hystctl.engine.run.run_one`, each run into its folder,
:class:`hystctl.rundir.sink.RunFolder`)::

    load_spec  ->  the folder checked and locked (hystctl.rundir.claim)
               ->  model stage (once, in this process)  ->  runs (one pool of processes)
               ->  DIR/summary.csv (+ one folder per run, see :mod:`hystctl.rundir.folder`)

A run depends only on its resolved spec, its seed and the identified model, never on which
process runs it or when, so ``--jobs 1`` and ``--jobs N`` write identical files. A real rig is
paced, not simulated: :func:`hystctl.rig.session.run_rig_spec` schedules its runs here with
its own ``execute``.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hystctl import interrupts
from hystctl.engine.backends import Joblib, TaskFailed
from hystctl.engine.preroll import preroll, preroll_reference
from hystctl.engine.run import Outcome, data_columns, run_one, signal_table, summary_row
from hystctl.errors import HystctlError, InputError, RunError, SpecError
from hystctl.rundir import claim
from hystctl.rundir.folder import SUMMARY_COLUMNS, finish_unfinished, write_summary
from hystctl.rundir.guards import FolderOwner, claim_folder
from hystctl.rundir.sink import RunFolder
from hystctl.safeio import OutputError, remove_stale_temps
from hystctl.spec import builders
from hystctl.spec.load import load_spec
from hystctl.stages import STAGES

__all__ = [
    "run_spec",
    "identify_spec",
    "identify_model",
    "resolve_model",
    "check_result",
    "execute_run",
    "row_of",
    "failed_runs",
    "raise_on_failures",
    "IO_FAULT",
    # one run's pieces, where callers of the scheduler find them too
    "preroll",
    "preroll_reference",
    "summary_row",
    "data_columns",
    "signal_table",
]

#: ``on_progress(samples, total, label)``: ``samples`` newly simulated of ``total`` in all
Progress = Callable[[int, int, str], None]
#: ``sink(run, folder)``: where a run's records go (:class:`hystctl.engine.run.Sink`)
SinkFactory = Callable[[Any, Path], Any]
#: ``execute(run, out_dir, model, on_chunk=)``: one run into its folder, its summary row
Execute = Callable[..., dict]

#: key of a summary row (not a column) marking a run that failed for an I/O fault (disk full,
#: read-only, permission): the others would fail the same way, so track stops there
IO_FAULT = _IO_FAULT = "_io_fault"


# -- the model stage -------------------------------------------------------------------------
def _stage(loaded):
    """The spec's model stage (exit 2 when it has none)."""
    stage = loaded.spec.model
    if stage is None or stage.kind not in STAGES:
        raise SpecError(
            f"{loaded.where('model')}: model: this spec has no identification stage "
            f"(model: {{kind: identify, excitation: ..., fit: ...}}; stages: "
            f"{', '.join(STAGES.kinds())})"
        )
    return stage


def _stage_of(loaded):
    """The :class:`hystctl.stages.base.ModelStage` of the spec's stage (:data:`STAGES`)."""
    return STAGES.get(_stage(loaded).kind)


def identify_model(loaded, *, plant=None, out: Path | None = None):
    """Run a spec's ``identify`` stage: excite the plant, fit, optionally write files.

    Parameters
    ----------
    loaded : hystctl.spec.schema.LoadedSpec
    plant : Plant, optional
        Default: the spec's plant.
    out : Path, optional
        Folder for ``model.yaml``, ``fit.json`` and ``data.csv`` (the excitation and the
        response), written all or none (:func:`hystctl.stages.identify.identify_excitation`).
        The caller owns the folder: :func:`identify_spec` checks and locks it,
        :func:`run_spec` writes ``DIR/identify`` inside the run folder it holds.

    Returns
    -------
    FitResult
        ``.model_`` is the identified model (inverse direction for the DEA's DIHC: normalized
        displacement -> normalized voltage, as Table I).
    """
    return _stage_of(loaded).run(loaded, plant=plant, out=out)


def identify_spec(spec_path: str | Path, out: str | Path | None = None, *, force: bool = False,
                  on_note: Callable[[str], None] | None = None):
    """``hystctl identify SPEC``: excite the plant as the spec says and identify the model.

    The output folder is checked before the plant is excited
    (:func:`hystctl.rundir.claim.own_folder`): a file where the folder should be, a folder of
    the user's or of another spec, an earlier identification (replaced only with ``force``),
    an input among the files written, a folder that cannot be written or another hystctl
    writing it: each one message, exit 2.

    Parameters
    ----------
    spec_path : str or Path
        A spec with ``model: {kind: identify, ...}``.
    out : str or Path, optional
        Output folder (default ``runs/<spec stem>/identify``): ``model.yaml`` (with the fit's
        errors in its ``fit:`` block and, under ``region.scored``, the samples fitted and
        scored), ``fit.json`` (the same block) and ``data.csv`` (t [s], u [kV], y [mm], u_n,
        y_n normalized, used: 1 where the fit used the sample; a plant without normalized
        units, such as a replay, is identified in its own units and has no u_n, y_n).
    force : bool
        Replace an earlier result, or write into a folder that is not hystctl's
        (``--force``; an input is never replaced).
    on_note : callable, optional
        Called with a line for the user (a stale lock taken over, a result replaced).

    Returns
    -------
    FitResult
    """
    loaded = load_spec(spec_path, check=False)
    writes = _stage_of(loaded).files
    out = Path(out) if out is not None else Path("runs") / Path(spec_path).stem / "identify"
    owner = FolderOwner.of("identify", spec_path, loaded.spec.experiment)
    note = on_note or claim.no_note
    with claim.own_folder(out, owner=owner, inputs=claim.spec_inputs(loaded), force=force,
                          writes=writes, expected_bytes=loaded.identify_bytes,
                          note=note) as check:
        # its own files are replaced only when the new ones are written (a failed
        # identification leaves the earlier one as it was)
        claim.replace_or_refuse(out, check, force=force, what="identification", note=note,
                                keep=writes)
        claim_folder(out, owner)
        return identify_model(loaded, out=out)


# -- one run into its folder -----------------------------------------------------------------
def row_of(run, out: Outcome) -> dict[str, Any]:
    """A run's summary row from its :class:`~hystctl.engine.run.Outcome` (an I/O fault
    marked with :data:`IO_FAULT`)."""
    row = summary_row(run, out.status, score=out.score, n=out.samples, error=out.error)
    if out.io_fault:
        row[_IO_FAULT] = out.error
    return row


def execute_run(run, out_dir: str | Path, model=None, *, on_chunk: Callable | None = None,
                sink: SinkFactory | None = None):
    """Simulate one run into ``out_dir/<run_id>/`` and return its summary row.

    ``meta.json`` goes RUNNING -> COMPLETED, or FAILED (any exception: the row says so and the
    error is returned, not raised, so the other runs complete), or INTERRUPTED (Ctrl-C,
    SIGTERM, SIGHUP, the parent process gone: the :class:`KeyboardInterrupt` is re-raised).
    Every terminal status records the reason and the rows on disk as ``samples``
    (:func:`hystctl.rundir.folder.finish_meta`); a COMPLETED run's meta.json also keeps its
    summary row (``summary``), which ``track --resume`` reuses. ``data.csv`` is written in
    whole chunks, one per ``spec.chunk`` seconds (:func:`hystctl.engine.run.run_one`).

    Parameters
    ----------
    run : hystctl.spec.schema.RunSpec
    out_dir : Path
        The experiment's run folder.
    model : HysteresisModel, optional
        The controller's model (identified, from a file, or inline).
    on_chunk : callable, optional
        ``on_chunk(samples_done, samples_total)`` after each chunk (progress bars).
    sink : callable, optional
        ``sink(run, folder)``: the run's sink (default :class:`RunFolder` of ``folder``).

    Returns
    -------
    dict
        The run's summary row (:data:`hystctl.rundir.folder.SUMMARY_COLUMNS`).
    """
    folder = Path(out_dir) / run.run_id
    target = sink(run, folder) if sink is not None else RunFolder(folder)

    def summary(status, *, score=None, n=0):
        return summary_row(run, status, score=score, n=n)

    return row_of(run, run_one(run, target, model=model, on_chunk=on_chunk, summary=summary))


# -- a whole spec ----------------------------------------------------------------------------
def _resolve_model(loaded, out_dir: Path):
    """The model shared by the runs: identified now (files under out/identify), or loaded."""
    spec = loaded.spec
    if spec.model is None:
        return None
    if spec.model.kind in STAGES:
        return identify_model(loaded, out=out_dir / "identify").model_
    return builders.build_model(spec.model, loaded.path, loaded.doc)


def check_result(loaded, model) -> None:
    """A model stage's checks of its fitted model (:meth:`ModelStage.check_result
    <hystctl.stages.base.ModelStage.check_result>`); nothing for a model file or an inline model."""
    kind = loaded.spec.model.kind if loaded.spec.model is not None else None
    if model is not None and kind in STAGES:
        STAGES.get(kind).check_result(loaded, model)


def failed_runs(summary) -> list[str]:
    """Run ids whose status is not COMPLETED in a summary DataFrame."""
    return [str(r) for r, s in zip(summary["run"], summary["status"], strict=True)
            if s != "COMPLETED"]


def _summary_frame(rows):
    rows = sorted(rows, key=lambda r: r["index"])
    df = pd.DataFrame([{c: r.get(c) for c in SUMMARY_COLUMNS} for r in rows],
                      columns=list(SUMMARY_COLUMNS))
    for col in ("frequency_hz", "dt_s", "e_rms_pct", "e_m_pct", "max_abs", "mean_abs",
                "window_start_s", "window_end_s"):
        df[col] = df[col].astype(float)  # missing values (a drive's metrics) become NaN
    return df


def run_spec(
    spec_path: str | Path,
    out_dir: str | Path,
    *,
    jobs: int | None = None,
    on_progress: Progress | None = None,
    force: bool = False,
    resume: bool = False,
    on_note: Callable[[str], None] | None = None,
    loaded=None,
    sink: SinkFactory | None = None,
    execute: Execute | None = None,
):
    """Run every run of a spec and write the run folder.

    Before anything runs, the spec is validated and sized (:func:`hystctl.spec.load.load_spec`)
    and the run folder checked (:func:`hystctl.rundir.claim.own_folder`: a file in its place,
    another spec's or a user's folder, an input among its results, no room, another hystctl
    writing it: one message, exit 2). The folder's lock is then held until the summary is
    written. An earlier result there is refused unless ``force`` (replaced) or ``resume``
    (its completed runs kept, the others run again); stale runs never sit beside a new
    summary.

    Parameters
    ----------
    spec_path : str or Path
        The YAML spec (validated first: a bad spec raises before anything runs).
    out_dir : str or Path
        The run folder (created); ``summary.csv`` and one folder per run.
    jobs : int, optional
        Worker processes (default: all cores; 1 runs in this process).
    on_progress : callable, optional
        ``on_progress(samples, total, label)`` as runs advance: per chunk when serial, per
        run when parallel (the CLI draws a bar with it).
    force : bool
        Replace an earlier result, or write into a folder that is not hystctl's (``--force``:
        only hystctl's own entries are removed; an input is never replaced).
    resume : bool
        Keep the completed runs of an earlier result of this spec as it is now, run the
        others (``--resume``).
    on_note : callable, optional
        Called with a line for the user: a stale lock taken over, a result replaced or resumed.
    loaded : hystctl.spec.schema.LoadedSpec, optional
        ``spec_path`` already loaded (the CLI loads it to see whether it is a study).
    sink : callable, optional
        ``sink(run, folder)``: the :class:`hystctl.engine.run.Sink` a run writes to
        (default :class:`hystctl.rundir.sink.RunFolder`; picklable when ``jobs > 1``).
    execute : callable, optional
        ``execute(run, out_dir, model, on_chunk=)``: runs one run into its folder and returns
        its summary row, instead of :func:`execute_run` (a real rig's paced run,
        :func:`hystctl.rig.session.run_rig_spec`); the runs are then serial, in this process.

    Returns
    -------
    pandas.DataFrame
        The summary, one row per run in :func:`hystctl.spec.expand.expand`'s order. Runs that failed
        have status FAILED (see :func:`failed_runs`), among them the runs a crashed worker
        process was running; the others completed.

    Raises
    ------
    SpecError
        Bad spec, or an identified model that cannot serve the references (exit code 2).
    OutputError
        The run folder cannot be used (above), or a run could not write (disk full,
        read-only, permission): that run is FAILED with the reason, the runs in progress are
        INTERRUPTED, the summary is written, and the message names the path and the cause.
    KeyboardInterrupt
        Ctrl-C, SIGTERM or SIGHUP (:class:`hystctl.interrupts.Interrupted`), after marking
        the unfinished runs INTERRUPTED with the reason and their rows, and writing the
        summary.
    """
    if force and resume:
        raise InputError("--force and --resume: give one of them (--force replaces the earlier "
                         "result, --resume keeps its completed runs)")
    loaded = loaded if loaded is not None else load_spec(spec_path)
    if loaded.spec.variations is not None:  # a study has its own engine, hystctl.engine.study
        raise SpecError(f"{loaded.where('variations')}: variations: a Monte-Carlo study runs "
                        "with hystctl.engine.study.run_study (hystctl track does)")
    out_dir = Path(out_dir)
    if execute is None and _hardware(loaded):
        raise SpecError(f"{loaded.where('plant')}: plant: a real device is paced by "
                        "hystctl.rig.session.run_rig_spec (hystctl track does), not simulated")
    n_jobs = 1 if execute is not None else _n_jobs(jobs, len(loaded.runs))
    note = on_note or claim.no_note
    owner = FolderOwner.of("track", spec_path, loaded.spec.experiment)
    with claim.own_folder(out_dir, owner=owner, inputs=claim.spec_inputs(loaded), force=force,
                          writes=("summary.csv",), expected_bytes=loaded.size.bytes_to_write,
                          note=note) as check:
        kept = claim.earlier_runs(out_dir, check, loaded, force=force, resume=resume, note=note)
        claim_folder(out_dir, owner)
        return _run_runs(loaded, out_dir, n_jobs, on_progress, kept, note,
                         resume=resume and bool(check.stale), sink=sink, execute=execute)


def _run_runs(loaded, out_dir: Path, n_jobs: int, on_progress, kept: dict[str, dict],
              note: Callable[[str], None], *, resume: bool = False, sink=None, execute=None):
    """The model, then the runs (all but ``kept``), then the summary; the folder is ours."""
    runs = loaded.runs
    rows: dict[int, dict] = {}
    fault: dict | None = None
    try:
        model = _resolve_model(loaded, out_dir)
        check_result(loaded, model)
        want = claim.jsonable(model.to_dict()) if model is not None else None
        for run in runs:
            meta = kept.get(run.run_id)
            if meta is not None and meta.get("model") == want:
                rows[run.index] = meta["summary"]
        if resume:
            note(f"{out_dir}: resuming: kept {len(rows)} completed run(s), running "
                 f"{len(runs) - len(rows)}")
        todo = [r for r in runs if r.index not in rows]
        sizes = {r.index: _n_samples(r) for r in todo}
        bar = _Tally(on_progress, sum(sizes.values())) if on_progress is not None else None
        if min(n_jobs, len(todo)) <= 1:
            for run in todo:
                interrupts.check()
                done = {"n": 0}

                def tick(n: int, total: int, _done=done, _run=run) -> None:
                    # samples of this run since the last chunk
                    bar.advance(n - _done["n"], _run.run_id)
                    _done["n"] = n

                if execute is not None:
                    row = execute(run, out_dir, model, on_chunk=tick if bar else None)
                else:
                    row = execute_run(run, out_dir, model, on_chunk=tick if bar else None,
                                      sink=sink)
                rows[run.index] = row
                if bar:
                    bar.advance(sizes[run.index] - done["n"], run.run_id)
                if row.get(_IO_FAULT):
                    fault = row
                    break
        else:
            fault = _run_parallel(todo, out_dir, model, min(n_jobs, len(todo)), rows, bar,
                                  sizes, note, sink)
    except KeyboardInterrupt as exc:
        with interrupts.deferred():  # a second Ctrl-C waits for the summary
            _end_unfinished(out_dir, runs, rows, interrupts.reason_of(exc))
            write_summary(out_dir / "summary.csv", list(rows.values()))
        raise
    except _WorkersDied as exc:
        died = str(exc)
        with interrupts.deferred():
            _end_unfinished(out_dir, runs, rows, f"stopped: {died}", status="FAILED",
                            pending=f"not run: {died}", pending_status="FAILED")
            write_summary(out_dir / "summary.csv", list(rows.values()))
        return _summary_frame(rows.values())
    if fault is not None:
        stop = f"stopped: another run could not write ({fault[_IO_FAULT]})"
        summary = out_dir / "summary.csv"
        with interrupts.deferred():
            _end_unfinished(out_dir, runs, rows, stop)
            try:
                write_summary(summary, list(rows.values()))
                where = f"see {summary}"
            except OutputError:
                where = "the summary could not be written either; see each run's meta.json"
        n_bad = sum(1 for r in rows.values() if r.get("status") != "COMPLETED")
        raise OutputError(f"{fault[_IO_FAULT]} (run {fault['run']} FAILED; {n_bad} run(s) not "
                          f"completed; {where})")
    write_summary(out_dir / "summary.csv", list(rows.values()))
    return _summary_frame(rows.values())


def _execute_task(_shared, task):
    """:func:`execute_run` as a task of the pool (:class:`hystctl.engine.backends.Joblib`:
    the worker ignores Ctrl-C, which belongs to the parent, and ends when the parent is gone).

    SIGTERM and SIGHUP stop the run in progress as INTERRUPTED; a worker whose parent is gone
    takes no new run (:func:`hystctl.interrupts.watch_parent`).
    """
    run, out_dir, model, sink = task
    with interrupts.stop_signals(tuple(s for s in interrupts.STOP_SIGNALS
                                       if s != signal.SIGINT)):
        interrupts.check()  # a worker whose parent died takes no new run
        return execute_run(run, out_dir, model, sink=sink)


class _WorkersDied(Exception):
    """A worker process died in the second pool too (the message says how)."""


def _pool(todo, out_dir: Path, model, n_jobs: int, rows: dict, bar, sizes, sink
          ) -> tuple[dict | None, list, str]:
    """The runs on ``n_jobs`` worker processes: ``(the row of a run that met an I/O fault,
    the runs a dead worker took with it, how it died)``; the pool is stopped at an I/O fault.

    Leaving early (an I/O fault, Ctrl-C, SIGTERM) kills the workers and waits for them; the
    caller then ends their runs from what is on disk.
    """
    lost, died = [], ""
    backend = Joblib(n_jobs, reuse=True)
    with backend:
        tasks = [(r, out_dir, model, sink) for r in todo]
        for k, row in backend.run(_execute_task, None, tasks):
            if isinstance(row, TaskFailed):
                lost.append(todo[k])
                died = died or row.reason.removeprefix("stopped: ")
                continue
            rows[row["index"]] = row
            if bar:
                bar.advance(sizes[row["index"]], row["run"])
            if row.get(_IO_FAULT):
                backend.close(kill=True)
                return row, lost, died
    return None, lost, died


def _run_parallel(todo, out_dir: Path, model, n_jobs: int, rows: dict, bar, sizes,
                  note: Callable[[str], None], sink) -> dict | None:
    """The runs in the pool (:func:`_pool`); the row of a run that met an I/O fault, or None.

    When a worker process dies (SIGKILL, out of memory), the runs it took are ended from what
    is on disk (one that had completed keeps its result) and run again, once, on fresh
    workers; a second death raises :class:`_WorkersDied` (the caller marks what is left
    FAILED with the cause).
    """
    fault, crashed, died = _pool(todo, out_dir, model, n_jobs, rows, bar, sizes, sink)
    if fault is not None or not crashed:
        return fault
    lost = []
    for run in crashed:
        folder = out_dir / run.run_id
        meta = _finish_lost(folder, f"stopped: {died}; run again")
        if meta is not None and meta.get("status") == "COMPLETED" and isinstance(
                meta.get("summary"), dict):
            rows[run.index] = meta["summary"]
        else:
            lost.append(run)
    if not lost:
        return None
    note(f"{died}; running its {len(lost)} unfinished run(s) again on fresh workers")
    fault, crashed, again = _pool(lost, out_dir, model, min(n_jobs, len(lost)), rows, bar,
                                  sizes, sink)
    if crashed and fault is None:
        raise _WorkersDied(again.replace("died unexpectedly", "died unexpectedly, twice", 1))
    return fault


def _finish_lost(folder: Path, reason: str) -> dict | None:
    """A run folder's meta.json after its writer died (its rows repaired, its flock waited
    for), or None when there is no such folder."""
    return finish_unfinished(folder, reason, status="FAILED") if folder.is_dir() else None


def _end_unfinished(out_dir: Path, runs, rows: dict, reason: str, *,
                    status: str = "INTERRUPTED", pending: str | None = None,
                    pending_status: str = "PENDING") -> None:
    """Rows for the runs without one: a started run is ended from what is on disk (its
    writer, a killed worker, is waited for; a partial last row is cut off; ``status`` with
    ``reason`` and the rows as samples, unless it had finished); a run never started is
    ``pending_status`` (PENDING; ``pending`` or ``reason`` says why)."""
    remove_stale_temps(out_dir)
    for run in runs:
        if run.index in rows:
            continue
        folder = out_dir / run.run_id
        meta = finish_unfinished(folder, reason, status=status) if folder.is_dir() else None
        if meta is None:
            rows[run.index] = summary_row(run, pending_status, error=pending or reason)
        elif meta.get("status") == "COMPLETED" and isinstance(meta.get("summary"), dict):
            rows[run.index] = meta["summary"]
        else:
            rows[run.index] = summary_row(run, str(meta.get("status")),
                                          n=int(meta.get("samples", 0)),
                                          error=meta.get("error"))


def _hardware(loaded) -> bool:
    """Whether a run's plant is a real device (its class says ``hardware = True``)."""
    for run in loaded.runs:
        try:
            cls = builders.plant_class(run.spec.plant, search=run.folder)
        except HystctlError:
            continue  # the spec's own checks report it
        if getattr(cls, "hardware", False):
            return True
    return False


def _n_jobs(jobs: int | None, n_runs: int) -> int:
    if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
        raise InputError(f"--jobs: expected an integer >= 1, got {jobs!r}")
    cores = os.cpu_count() or 1
    n = cores if jobs is None else jobs
    return max(1, min(n, n_runs))


def _n_samples(run) -> int:
    s = run.spec
    return int(np.floor(s.run_duration / s.dt + 1e-9))


class _Tally:
    """Forwards progress to a callback as ``(new samples, total, label)``."""

    def __init__(self, callback: Progress, total: int) -> None:
        self._cb = callback
        self._total = total

    def advance(self, samples: int, label: str) -> None:
        if samples > 0:
            self._cb(int(samples), self._total, label)


def raise_on_failures(summary) -> None:
    """Raise :class:`RunError` (exit code 1) naming the runs that did not complete."""
    bad = failed_runs(summary)
    if bad:
        errs = {str(r): e for r, e in zip(summary["run"], summary["error"], strict=True)}
        lines = [f"  {r}: {errs.get(r) or 'failed'}" for r in bad]
        raise RunError(f"{len(bad)} run(s) failed:\n" + "\n".join(lines))


#: the model shared by a spec's runs, identified into ``out/identify``
resolve_model = _resolve_model
