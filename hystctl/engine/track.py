"""Run an experiment spec: identify (if asked), then every run, in parallel, into a run folder.

:func:`run_spec` is what ``hystctl track SPEC`` and the report call (the parts are built by
:mod:`hystctl.spec.builders`, the loop is :mod:`hystctl.loop`; progress goes to a callback, the
CLI draws the bar)::

    load_spec  ->  identify stage (once, in this process)  ->  runs (joblib, processes)
               ->  DIR/summary.csv (+ one folder per run, see :mod:`hystctl.rundir.folder`)

Each run is simulated chunk by chunk (``spec.chunk`` seconds) with the state carried from one
chunk to the next, so its ``data.csv`` grows as it runs and a failure or Ctrl-C keeps what was
computed. A run depends only on its resolved spec, its seed and the identified model, never on
which process runs it or when, so ``--jobs 1`` and ``--jobs N`` write identical files.

Columns of a run's ``data.csv``: ``t`` [s], the reference ``r`` (closed loop), every plant
input and output by name (``u`` [kV], ``y`` [mm] for the DEA twin; ``F`` where a load acts),
then the plant's derived columns (the DEA paper's normalized ``r_n``, ``u_n``, ``y_n``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.errors import HystctlError, InputError, RunError, SpecError
from hystctl.safeio import OutputError
from hystctl.spec import builders
from hystctl.stages import STAGES

__all__ = [
    "run_spec",
    "identify_spec",
    "identify_model",
    "execute_run",
    "preroll",
    "preroll_reference",
    "summary_row",
    "failed_runs",
    "raise_on_failures",
    "data_columns",
    "signal_table",
]

#: ``on_progress(samples, total, label)``: ``samples`` newly simulated of ``total`` in all
Progress = Callable[[int, int, str], None]


# -- the identification stage ----------------------------------------------------------------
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
        The caller owns the
        folder: :func:`identify_spec` checks and locks it, :func:`run_spec` writes
        ``DIR/identify`` inside the run folder it holds.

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

    The output folder is checked before the plant is excited (:func:`_own_folder`): a file
    where the folder should be, a folder of the user's or of another spec, an earlier
    identification (replaced only with ``force``), an input among the files written, a
    folder that cannot be written or another hystctl writing it: each one message, exit 2.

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
    from hystctl.rundir.guards import FolderOwner, claim_folder
    from hystctl.spec.load import load_spec

    loaded = load_spec(spec_path, check=False)
    writes = _stage_of(loaded).files
    out = Path(out) if out is not None else Path("runs") / Path(spec_path).stem / "identify"
    owner = FolderOwner.of("identify", spec_path, loaded.spec.experiment)
    note = on_note or _no_note
    with _own_folder(out, owner=owner, inputs=_spec_inputs(loaded), force=force,
                     writes=writes, expected_bytes=loaded.identify_bytes, note=note) as check:
        # its own files are replaced only when the new ones are written (a failed
        # identification leaves the earlier one as it was)
        _replace_or_refuse(out, check, force=force, what="identification", note=note,
                           keep=writes)
        claim_folder(out, owner)
        return identify_model(loaded, out=out)


# -- output folders: checked before the work, one writer, earlier results -------------------
def _no_note(line: str) -> None:
    """Drop a note (no callback given)."""


def _spec_inputs(loaded) -> dict[str, Path]:
    """The files a spec's command reads: the spec, and the model files it names."""
    inputs = {"SPEC": loaded.path}
    here = loaded.path.resolve().parent
    for run in [*loaded.runs, None]:
        m = loaded.spec.model if run is None else run.spec.model
        if m is not None and m.kind == "file":
            inputs.setdefault(f"model.path {m.path}", here / m.path)
    return inputs


def _not_track_files() -> tuple[str, ...]:
    """A user's files a track folder may hold that ``--force`` keeps: track writes none of
    them at its top level (:data:`hystctl.rundir.guards.RUN_FILES` counts them as hystctl's in an
    identify folder or a run's folder)."""
    from hystctl.rundir.guards import RUN_FILES

    return tuple(n for n in RUN_FILES if n != "summary.csv")


@contextmanager
def _own_folder(out: Path, *, owner, inputs, force: bool, writes, expected_bytes: float,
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
    from hystctl.rundir.guards import check_name, check_output_folder
    from hystctl.rundir.locks import FolderLock
    from hystctl.safeio import io_errors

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
            _end_dead_writers_runs(out)
        yield check()
    finally:
        lock.release()


def _remove_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _end_dead_writers_runs(out: Path) -> None:
    """Runs left RUNNING by a writer that died: INTERRUPTED, with the rows on disk."""
    from hystctl.rundir.folder import finish_unfinished
    from hystctl.safeio import remove_stale_temps

    remove_stale_temps(out)
    for meta in sorted(out.glob("*/meta.json")):
        finish_unfinished(meta.parent, "interrupted (the process writing it ended)")


def _describe(out: Path, stale) -> str:
    """``"summary.csv, 4 run folders: 3 COMPLETED, 1 INTERRUPTED"`` of an earlier result."""
    from collections import Counter

    from hystctl.errors import DataError
    from hystctl.rundir.folder import read_meta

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


def _replace_or_refuse(out: Path, check, *, force: bool, what: str,
                       note: Callable[[str], None], keep=(), stale=None) -> None:
    """An earlier result in ``out`` (``stale``, default the check's) is replaced with
    ``force`` (said; ``keep`` names entries left for the command to replace itself), else
    refused."""
    from hystctl.rundir.guards import MARKER, clear_run_folder

    if stale is None:
        stale = [p for p in check.stale if p.name != MARKER]
    if not stale:
        return
    desc = _describe(out, stale)
    whose = "this spec" if check.same_owner or check.owner is None else \
        check.owner.describe()
    if not force:
        raise OutputError(f"--out {out}: holds an earlier {what} of {whose} ({desc}); use "
                          "--force to replace it, or choose another folder")
    clear_run_folder(out, keep=keep)
    note(f"{out}: replacing the earlier {what} of {whose} ({desc})")


def _earlier_runs(out: Path, check, loaded, *, force: bool, resume: bool,
                  note: Callable[[str], None]) -> dict[str, dict]:
    """What ``track`` does with an earlier result in ``out``.

    Nothing there: nothing. ``force``: it is replaced (said). ``resume``: the completed runs
    of this spec as it is now are kept (their ``meta.json``, by run id); the others are run
    again; a run folder this spec no longer makes refuses the resume. Neither: refused with
    both ways out, so stale runs never sit beside a new summary.
    """
    from hystctl.rundir.guards import MARKER

    names = {r.run_id for r in loaded.runs} | {"identify"}
    clash = [p.name for p in check.foreign if p.name in names]
    if clash and not force:
        raise OutputError(f"--out {out}: {', '.join(sorted(clash))} there is not a hystctl run "
                          "folder, and a run of this spec writes it; move it away, or use "
                          "--force to write into it")
    stale = [p for p in check.stale if p.name != MARKER
             and not (p.name in _not_track_files() and p.is_file())
             and not _own_identification(p, loaded)]
    if not stale:
        return {}
    if force or not resume:
        if not force:
            whose = "this spec" if check.same_owner else (
                check.owner.describe() if check.owner else "hystctl")
            raise OutputError(
                f"--out {out}: holds an earlier result of {whose} ({_describe(out, stale)}); "
                "use --resume to keep its completed runs and run the others, or --force to "
                "replace it"
            )
        _replace_or_refuse(out, check, force=True, what="result", note=note,
                           keep=_not_track_files(), stale=stale)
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
    _end_dead_writers_runs(out)
    kept = {}
    for run in loaded.runs:
        meta = _completed_meta(out / run.run_id, run)
        if meta is not None:
            kept[run.run_id] = meta
    return kept


def _own_identification(p: Path, loaded) -> bool:
    """``DIR/identify`` written by ``hystctl identify`` of this same spec (its default
    output is where ``track`` puts its own identification): not an earlier result, since
    track identifies the same model there again."""
    from hystctl.rundir.guards import FolderOwner, read_folder_owner

    return p.name == "identify" and p.is_dir() and read_folder_owner(p) == FolderOwner.of(
        "identify", loaded.path, loaded.spec.experiment)


def _jsonable(data: Any) -> Any:
    """``data`` as meta.json stores it (so a dict can be compared with one read back)."""
    import json

    from hystctl.rundir.folder import json_text

    return json.loads(json_text(data))


def _completed_meta(folder: Path, run) -> dict | None:
    """The meta.json of a completed run of ``run`` as it is now, or None (run it again)."""
    from hystctl.errors import DataError
    from hystctl.rundir.folder import count_data_rows, read_meta

    try:
        meta = read_meta(folder)
    except DataError:
        return None
    row = meta.get("summary")
    if meta.get("status") != "COMPLETED" or not isinstance(row, dict):
        return None
    if meta.get("run") != run.run_id or meta.get("seed") != run.seed or \
            meta.get("spec") != _jsonable(run.spec.model_dump(mode="json", exclude={"sweep"})):
        return None
    rows, partial = count_data_rows(folder / "data.csv")
    if partial or rows != meta.get("samples") or rows != row.get("n_samples"):
        return None
    return meta


# -- one run ---------------------------------------------------------------------------------
def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _simulate_chunk(plant, controller, r, dt, seed, state, *, exo=None, ahead=None):
    """One chunk of the closed loop (:func:`hystctl.loop.simulate`, state carried); ``exo``:
    the chunk of the signals of the inputs the controller does not command; ``ahead``: the
    reference's next samples after the chunk (a controller's preview)."""
    from hystctl.loop import simulate

    return simulate(plant, controller, r, dt, seed=seed, state=state, exo=exo, ahead=ahead)


def _respond_chunk(plant, exo, dt, seed, state):
    """One chunk of an open-loop drive (no controller; state and noise index carried)."""
    from hystctl.loop import simulate

    return simulate(plant, None, None, dt, seed=seed, state=state, exo=exo)


def data_columns(plant, controller) -> tuple[str, ...]:
    """The columns of a run's ``data.csv`` (module docstring)."""
    refs = tuple(controller.references) if controller is not None else ()
    names = ["t"]
    names += ["r"] if len(refs) == 1 else [f"r_{n}" for n in refs]
    names += list(plant.input_names) + list(plant.output_names)
    empty = {n: np.zeros(0) for n in names[1:]}
    names += list(plant.derived_columns(empty))
    return tuple(names)


def signal_table(plant) -> dict[str, dict[str, str]]:
    """``{name: {"role", "unit", "description"}}`` of a plant's inputs and outputs (the
    ``data.csv`` columns' units, recorded in ``meta.json``)."""
    out = {}
    for role, group in (("input", plant.inputs), ("output", plant.outputs)):
        for sig in group:
            out[sig.name] = {"role": role, "unit": sig.unit,
                             "description": getattr(sig, "description", "")}
    return out


def _base_meta(run, out_dir: Path) -> dict[str, Any]:
    from hystctl.rundir.folder import versions

    return {
        "experiment": run.experiment,
        "run": run.run_id,
        "index": run.index,
        "status": "RUNNING",
        "seed": run.seed,
        "source": run.source,
        "labels": run.labels,
        "spec": run.spec.model_dump(mode="json", exclude={"sweep"}),
        "versions": versions(),
        "started": _now(),
        "ended": None,
        "duration_s": None,
        "samples": 0,
        "error": None,
    }


def _row(run, status: str, *, score=None, n=0, error: str | None = None) -> dict[str, Any]:
    s = run.spec
    sig = s.signal
    score = score or {}
    cyc = score.get("cycles")
    return {
        "experiment": run.experiment,
        "run": run.run_id,
        "index": run.index,
        "plant": s.plant.kind,
        "controller": run.controller,
        "reference": sig.kind,
        "frequency_hz": s.frequency,
        "seed": run.seed,
        "dt_s": s.dt,
        "e_rms_pct": score.get("e_rms_pct"),
        "e_m_pct": score.get("e_m_pct"),
        "max_abs": score.get("max_abs"),
        "mean_abs": score.get("mean_abs"),
        "window": None if cyc is None else ",".join(str(c) for c in cyc),
        "window_start_s": score.get("t0"),
        "window_end_s": score.get("t1"),
        "n_scored": score.get("n_samples"),
        "steady": score.get("steady"),
        "settled_cycle": score.get("settled_cycle"),
        "n_samples": n,
        "status": status,
        "error": error,
    }


#: key of a summary row (not a column) marking a run that failed for an I/O fault (disk full,
#: read-only, permission): the others would fail the same way, so track stops there
_IO_FAULT = "_io_fault"

#: a run's summary row from its spec, status and score (also the rows of imported runs,
#: :mod:`hystctl.playback.response`)
summary_row = _row


def execute_run(run, out_dir: str | Path, model=None, *, on_chunk: Callable | None = None):
    """Simulate one run into ``out_dir/<run_id>/`` and return its summary row.

    ``meta.json`` goes RUNNING -> COMPLETED, or FAILED (any exception: the row says so and the
    error is returned, not raised, so the other runs complete), or INTERRUPTED (Ctrl-C,
    SIGTERM, SIGHUP, the parent process gone: the :class:`KeyboardInterrupt` is re-raised).
    Every terminal status records the reason and the rows on disk as ``samples``
    (:func:`hystctl.rundir.folder.finish_meta`); a COMPLETED run's meta.json also keeps its summary
    row
    (``summary``), which ``track --resume`` reuses. ``data.csv`` is written in whole chunks,
    one per ``spec.chunk`` seconds (:class:`hystctl.rundir.folder.DataWriter`).

    Parameters
    ----------
    run : hystctl.spec.schema.RunSpec
    out_dir : Path
        The experiment's run folder.
    model : HysteresisModel, optional
        The controller's model (identified, from a file, or inline).
    on_chunk : callable, optional
        ``on_chunk(samples_done, samples_total)`` after each chunk (progress bars).

    Returns
    -------
    dict
        The run's summary row (:data:`hystctl.rundir.folder.SUMMARY_COLUMNS`).
    """
    from hystctl import interrupts
    from hystctl.rundir.folder import DataWriter, finish_meta, write_meta
    from hystctl.safeio import io_errors

    folder = Path(out_dir) / run.run_id
    if _on_hardware(run):
        return _execute_on_rig(run, folder, _base_meta(run, out_dir), model, on_chunk)
    meta = _base_meta(run, out_dir)
    if model is not None:
        meta["model"] = model.to_dict()
    t_start = time.perf_counter()
    s = run.spec
    writer = None
    ended = {"status": None}  # the terminal status once it is on disk

    def finish(status: str, reason: str | None = None, row: dict | None = None) -> None:
        if row is not None:
            meta["summary"] = row
        with interrupts.deferred():  # a stop request waits until the status is on disk
            finish_meta(folder, meta, status, reason=reason,
                        samples=writer.rows if writer is not None else 0,
                        duration_s=time.perf_counter() - t_start)
            ended["status"] = status

    try:
        with io_errors(folder, "create the run folder"):
            folder.mkdir(parents=True, exist_ok=True)
        write_meta(folder, meta)
        plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
        meta["plant"] = plant.to_dict()
        meta["signals"] = signal_table(plant)
        t, v = builders.build_signal(s.signal, s.run_duration, s.dt)
        n = t.size
        step = max(1, int(round(s.chunk / s.dt)))
        state = None
        controller = None
        if s.drive is not None:
            exo = builders.to_plant_units(plant, v, s.drive.units, use="drive")
        else:
            units = s.reference.units or builders.default_units(plant)
            r = builders.to_plant_units(plant, v, units)
            controller = builders.build_controller(
                s.controller, model=model, plant=plant, dt=s.dt,
                limits=builders.plant_limits(plant), search=run.folder,
            )
            meta["controller"] = controller.to_dict()
        exo_all = {name: builders.build_signal(sig, s.run_duration, s.dt)[1]
                   for name, sig in s.inputs.items()}
        if s.drive is not None:
            exo_all[plant.input_names[0]] = exo
        from hystctl.loop import PartialRun, loop_path

        meta["loop"] = loop_path(plant, controller, s.dt)[0]
        meta["dt"] = s.dt
        write_meta(folder, meta)  # the parts recorded, and room for the end on a full disk
        writer = DataWriter(folder / "data.csv", data_columns(plant, controller))
        if s.preroll is not None and controller is not None:
            state, meta["preroll"] = _preroll(plant, controller, s, r, exo_all, run.seed)
        if controller is not None and getattr(controller, "learns", False):
            # learning control (issue 12): learn the table, then record with it fixed
            from hystctl.engine.learn import learning_stage

            state, meta["learning"] = learning_stage(plant, controller, r, s, run, state, folder)
        # the output the controller tracks (scored against its reference)
        tracked = controller.references[0] if controller is not None else plant.output_names[0]
        ys = np.empty(n)
        for a in range(0, n, step):
            interrupts.check()  # a held stop request, or this worker's parent gone
            b = min(n, a + step)
            try:
                exo_ab = {name: v[a:b] for name, v in exo_all.items()}
                if controller is None:
                    res, state = _respond_chunk(plant, exo_ab, s.dt, run.seed, state)
                else:
                    kw: dict[str, Any] = {"exo": exo_ab} if exo_ab else {}
                    if controller.preview:
                        # the next chunk's first samples: the controller sees r(k + preview)
                        kw["ahead"] = r[b:b + controller.preview]
                    res, state = _simulate_chunk(plant, controller, r[a:b], s.dt, run.seed,
                                                 state, **kw)
            except PartialRun as partial:
                # the samples before the failure are recorded, then the run fails
                writer.append(partial.result.columns())
                raise
            writer.append(res.columns())
            ys[a:b] = res.outputs[tracked]
            if on_chunk:
                on_chunk(writer.rows, n)
        score = None
        if controller is not None:
            from hystctl.engine.score import tracking

            score, meta["score"] = tracking(t, r, ys, s)
        elif model is not None:  # issue 10: an open-loop run with a model: its prediction
            from hystctl.engine.score import prediction

            score, meta["score"], pred = prediction(model, plant, t, exo, ys, s)
            with DataWriter(folder / "prediction.csv", tuple(pred)) as pw:
                for a in range(0, n, step):  # by chunks: the formatting buffer stays small
                    pw.append({k: v[a:a + step] for k, v in pred.items()})
        writer.close()
        row = _row(run, "COMPLETED", score=score, n=writer.rows)
        finish("COMPLETED", row=row)
        return row
    except KeyboardInterrupt as exc:
        _close_quietly(writer)
        if ended["status"] is None:  # a stop just after COMPLETED was written keeps it
            _finish_quietly(finish, "INTERRUPTED", interrupts.reason_of(exc))
        raise
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a failed run is recorded, the
        # others go on; sys.exit() in a user's part is that part's failure, not hystctl's end
        msg = exc.message if isinstance(exc, HystctlError) else f"{type(exc).__name__}: {exc}"
        if isinstance(exc, SystemExit):
            msg = f"a part's code called sys.exit({exc.code!r})"
        closing = _close_quietly(writer)
        if closing and not msg.endswith(closing):
            msg = f"{msg}; {closing}"
        rows = writer.rows if writer is not None else 0
        row = _row(run, "FAILED", n=rows, error=msg)
        if ended["status"] is None:
            unrecorded = _finish_quietly(finish, "FAILED", msg)
            if unrecorded:  # meta.json itself cannot be written (the disk is full)
                row["error"] = f"{msg}; {unrecorded}"
        if isinstance(exc, OutputError):
            row[_IO_FAULT] = msg
        return row


def _close_quietly(writer) -> str | None:
    """Close a data writer after a failure; the closing error's message, if any."""
    if writer is None:
        return None
    try:
        writer.close()
    except HystctlError as exc:
        return exc.message
    return None


def _finish_quietly(finish: Callable, status: str, reason: str) -> str | None:
    """Record a terminal status after a failure; the error's message when it cannot be."""
    try:
        finish(status, reason)
    except HystctlError as exc:
        return f"its status could not be recorded: {exc.message}"
    return None


# -- real rigs (issue 11): paced in real time by hystctl.rig.session, one at a time --------------
def _on_hardware(run) -> bool:
    from hystctl.rig.session import is_hardware

    return is_hardware(run)


def _execute_on_rig(run, folder: Path, meta: dict, model, on_chunk) -> dict[str, Any]:
    """:func:`execute_run` for a real rig; a stop request re-raises KeyboardInterrupt after
    the run is marked INTERRUPTED (as a simulated run)."""
    from hystctl.rig.session import run_on_rig

    if model is not None:
        meta["model"] = model.to_dict()
    out = run_on_rig(run, folder, meta, model, on_chunk=on_chunk)
    return _row(run, out.status, score=out.score, n=out.samples, error=out.error)


def _preroll(plant, controller, s, r, exo_all, seed):
    """:func:`preroll` with a run's spec."""
    return preroll(plant, controller, r, s.dt, ramp=s.preroll.ramp, hold=s.preroll.hold,
                   exo=exo_all, seed=seed)


def preroll(plant, controller, r, dt: float, *, ramp: float, hold: float, exo=None, seed=0):
    """Bring the plant to ``r[0]`` before a run (:class:`hystctl.spec.schema.PrerollSpec`).

    Returns the :class:`hystctl.loop.LoopState` at the end of the pre-roll, restarted at
    sample 0 with the run's own seed (the recorded run sees exactly the noise it would see
    without a pre-roll), and a description for ``meta.json``.
    """
    from hystctl.loop import LoopState, simulate
    from hystctl.spec.expand import derive_seed

    exo_all = dict(exo or {})
    pre = preroll_reference(plant, r, dt, ramp=ramp, hold=hold)
    if pre.size == 0:
        return None, {"ramp_s": 0.0, "hold_s": 0.0, "samples": 0}
    r0 = float(r[0])
    exo = {name: np.full(pre.size, float(v[0])) for name, v in exo_all.items()}
    pre_seed = derive_seed(seed, 2)
    # a controller with preview sees the run's first reference after the pre-roll's last
    res, st = simulate(plant, controller, pre, dt, seed=pre_seed, state=None, exo=exo or None,
                       ahead=np.asarray(r[:max(int(controller.preview), 1)], dtype=float))
    y_end = float(res.outputs[controller.references[0]][-1])
    info = {"ramp_s": float(ramp), "hold_s": float(hold),
            "samples": int(pre.size), "seed": int(pre_seed), "reference_start": r0,
            "output_at_end": y_end, "error_at_end": r0 - y_end}
    n_hold = int(round(hold / dt))  # as preroll_reference counts them
    if n_hold:
        # the mean over the hold tells a steady offset from a transient
        y_hold = np.asarray(res.outputs[controller.references[0]][-n_hold:], dtype=float)
        info["error_hold_mean"] = float(np.mean(r0 - y_hold))
    return LoopState(st.plant, st.controller, 0, int(seed), st.u_last), info


def preroll_reference(plant, r, dt: float, *, ramp: float, hold: float) -> np.ndarray:
    """The pre-roll's reference: a half-cosine from the plant's rest output to ``r[0]`` in
    ``ramp`` s, then ``r[0]`` for ``hold`` s (shape (n_ramp + n_hold,), output units)."""
    n_ramp = int(round(ramp / dt))
    n_hold = int(round(hold / dt))
    if n_ramp + n_hold == 0:
        return np.zeros(0)
    rest = float(np.asarray(plant.output(plant.initial_state(),
                                         np.zeros(max(plant.n_noise, 1))))[0])
    r0 = float(r[0])
    k = np.arange(n_ramp)
    rise = rest + (r0 - rest) * 0.5 * (1.0 - np.cos(np.pi * k / max(n_ramp, 1)))
    return np.concatenate([rise, np.full(n_hold, r0)])


def _execute_in_worker(run, out_dir, model, parent: int):
    """:func:`execute_run` in a worker process of the parent ``parent`` (its pid).

    Ctrl-C belongs to the parent (a terminal sends SIGINT to the worker too): it stops the
    pool and marks the unfinished runs. SIGTERM and SIGHUP stop the run in progress as
    INTERRUPTED; when the parent is gone (killed), the worker does that itself, takes no new
    run, and is killed shortly after (:func:`hystctl.interrupts.watch_parent`).
    """
    import signal

    from hystctl import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    interrupts.watch_parent(parent)
    with interrupts.stop_signals(tuple(s for s in interrupts.STOP_SIGNALS
                                       if s != signal.SIGINT)):
        interrupts.check()  # a worker whose parent died takes no new run
        return execute_run(run, out_dir, model)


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
    import pandas as pd

    from hystctl.rundir.folder import SUMMARY_COLUMNS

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
):
    """Run every run of a spec and write the run folder.

    Before anything runs, the spec is validated and sized (:func:`hystctl.spec.load.load_spec`) and
    the run folder checked (:func:`_own_folder`: a file in its place, another spec's or a
    user's folder, an input among its results, no room, another hystctl writing it: one
    message, exit 2). The folder's lock is then held until the summary is written. An earlier
    result there is refused unless ``force`` (replaced) or ``resume`` (its completed runs
    kept, the others run again); stale runs never sit beside a new summary.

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
    from hystctl.rundir.guards import FolderOwner, claim_folder
    from hystctl.spec.load import load_spec

    if force and resume:
        raise InputError("--force and --resume: give one of them (--force replaces the earlier "
                         "result, --resume keeps its completed runs)")
    loaded = loaded if loaded is not None else load_spec(spec_path)
    if loaded.spec.variations is not None:  # issue 12: its own engine, hystctl.engine.study
        raise SpecError(f"{loaded.where('variations')}: variations: a Monte-Carlo study runs "
                        "with hystctl.engine.study.run_study (hystctl track does)")
    out_dir = Path(out_dir)
    hardware = _rigs_checked(loaded)  # real rigs: checked now, before anything runs
    n_jobs = 1 if hardware else _n_jobs(jobs, len(loaded.runs))  # a rig: never parallel
    note = on_note or _no_note
    owner = FolderOwner.of("track", spec_path, loaded.spec.experiment)
    with _own_folder(out_dir, owner=owner, inputs=_spec_inputs(loaded), force=force,
                     writes=("summary.csv",), expected_bytes=loaded.size.bytes_to_write,
                     note=note) as check:
        kept = _earlier_runs(out_dir, check, loaded, force=force, resume=resume, note=note)
        claim_folder(out_dir, owner)
        return _run_runs(loaded, out_dir, n_jobs, on_progress, kept, note,
                         resume=resume and bool(check.stale))


def _run_runs(loaded, out_dir: Path, n_jobs: int, on_progress, kept: dict[str, dict],
              note: Callable[[str], None], *, resume: bool = False):
    """The model, then the runs (all but ``kept``), then the summary; the folder is ours."""
    from hystctl import interrupts
    from hystctl.rundir.folder import write_summary

    runs = loaded.runs
    rows: dict[int, dict] = {}
    fault: dict | None = None
    try:
        model = _resolve_model(loaded, out_dir)
        check_result(loaded, model)
        want = _jsonable(model.to_dict()) if model is not None else None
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

                row = execute_run(run, out_dir, model, on_chunk=tick if bar else None)
                rows[run.index] = row
                if bar:
                    bar.advance(sizes[run.index] - done["n"], run.run_id)
                if row.get(_IO_FAULT):
                    fault = row
                    break
        else:
            fault = _run_parallel_again(todo, out_dir, model, min(n_jobs, len(todo)), rows,
                                        bar, sizes, note)
    except KeyboardInterrupt as exc:
        with interrupts.deferred():  # a second Ctrl-C waits for the summary
            _end_unfinished(out_dir, runs, rows, interrupts.reason_of(exc))
            write_summary(out_dir / "summary.csv", list(rows.values()))
        raise
    except _worker_crash() as exc:
        died = f"a worker process died unexpectedly, twice ({_crash_text(exc)})"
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


def _run_parallel(todo, out_dir: Path, model, n_jobs: int, rows: dict, bar, sizes
                  ) -> dict | None:
    """The runs in ``n_jobs`` loky worker processes; the row of a run that met an I/O fault
    (the pool is then stopped), or None.

    Leaving early (an I/O fault, Ctrl-C, SIGTERM) closes joblib's generator, which kills the
    workers and waits for them; the caller then ends their runs from what is on disk.
    """
    import warnings

    from joblib import Parallel, delayed

    _quiet_tracker_relaunch()
    par = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator")
    gen = par(delayed(_execute_in_worker)(r, out_dir, model, os.getpid()) for r in todo)
    try:
        for row in gen:
            rows[row["index"]] = row
            if bar:
                bar.advance(sizes[row["index"]], row["run"])
            if row.get(_IO_FAULT):
                return row
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # joblib's note that the generator was not drained
            gen.close()
    return None


def _quiet_tracker_relaunch() -> None:
    """When joblib's resource tracker process is killed, loky starts a new one, which is then
    told to forget the pool's semaphores and folders it never saw and prints a ``KeyError``
    traceback for each on hystctl's stderr (its runs are not affected). The new tracker is
    started with /dev/null as its stderr, and loky's warning about the relaunch is not shown:
    the pool releases its resources as it ends. Installed once, in the main process."""
    import warnings

    try:
        from joblib.externals.loky.backend import resource_tracker as rt
    except ImportError:  # pragma: no cover - another joblib layout: its own behaviour
        return
    tracker = getattr(rt, "_resource_tracker", None)
    if tracker is None or getattr(tracker, "_hystctl_quiet", False):
        return
    teardown, launch = tracker._teardown_dead_process, tracker._launch
    died = {"yes": False}

    def quiet_teardown():
        died["yes"] = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            teardown()

    def quiet_launch():
        if not died["yes"]:
            return launch()
        # the child inherits file descriptor 2 whatever it is passed: for the moment of the
        # spawn, 2 is /dev/null
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            return launch()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)

    tracker._teardown_dead_process, tracker._launch = quiet_teardown, quiet_launch
    tracker._hystctl_quiet = True


def _run_parallel_again(todo, out_dir: Path, model, n_jobs: int, rows: dict, bar, sizes,
                        note: Callable[[str], None]) -> dict | None:
    """:func:`_run_parallel`; when a worker process dies (SIGKILL, out of memory), the pool
    is gone with every run in it, so the runs without a row are ended from what is on disk
    (one that had completed keeps its result) and run again, once, on fresh workers. A second
    death is raised (the caller marks what is left FAILED with the cause)."""
    try:
        return _run_parallel(todo, out_dir, model, n_jobs, rows, bar, sizes)
    except _worker_crash() as exc:
        died = f"a worker process died unexpectedly ({_crash_text(exc)})"
    lost = []
    for run in todo:
        if run.index in rows:
            continue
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
    return _run_parallel(lost, out_dir, model, min(n_jobs, len(lost)), rows, bar, sizes)


def _finish_lost(folder: Path, reason: str) -> dict | None:
    """A run folder's meta.json after its writer died (its rows repaired, its flock waited
    for), or None when there is no such folder."""
    from hystctl.rundir.folder import finish_unfinished

    return finish_unfinished(folder, reason, status="FAILED") if folder.is_dir() else None


def _worker_crash() -> tuple[type[BaseException], ...]:
    """The exceptions of a pool whose worker process died (SIGKILL, out of memory, a crash)."""
    from concurrent.futures.process import BrokenProcessPool

    return (BrokenProcessPool,)


def _crash_text(exc: BaseException) -> str:
    """``"exit code SIGKILL(-9)"`` from loky's TerminatedWorkerError, else its first line."""
    import re

    text = str(exc)
    m = re.search(r"exit codes? of the workers? (?:is|are) \{?([^}\n]+)\}?", text)
    if m:
        return f"exit code {m.group(1).strip()}"
    return text.strip().splitlines()[0] if text.strip() else type(exc).__name__


def _end_unfinished(out_dir: Path, runs, rows: dict, reason: str, *,
                    status: str = "INTERRUPTED", pending: str | None = None,
                    pending_status: str = "PENDING") -> None:
    """Rows for the runs without one: a started run is ended from what is on disk (its
    writer, a killed worker, is waited for; a partial last row is cut off; ``status`` with
    ``reason`` and the rows as samples, unless it had finished); a run never started is
    ``pending_status`` (PENDING; ``pending`` or ``reason`` says why)."""
    from hystctl.rundir.folder import finish_unfinished
    from hystctl.safeio import remove_stale_temps

    remove_stale_temps(out_dir)
    for run in runs:
        if run.index in rows:
            continue
        folder = out_dir / run.run_id
        meta = finish_unfinished(folder, reason, status=status) if folder.is_dir() else None
        if meta is None:
            rows[run.index] = _row(run, pending_status, error=pending or reason)
        elif meta.get("status") == "COMPLETED" and isinstance(meta.get("summary"), dict):
            rows[run.index] = meta["summary"]
        else:
            rows[run.index] = _row(run, str(meta.get("status")), n=int(meta.get("samples", 0)),
                                   error=meta.get("error"))


def _rigs_checked(loaded) -> bool:
    """Whether the spec drives a real rig; if so every rig is opened and greeted once first
    (:func:`hystctl.rig.session.preflight`: a missing port, a silent device or a port in use
    is one message, exit code 2, before any run folder exists)."""
    from hystctl.rig.session import hardware_runs, preflight

    if not hardware_runs(loaded.runs):
        return False
    preflight(loaded)
    return True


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


# -- the same rules for another run engine (hystctl.engine.study, issue 12) -------------------
#: a run folder checked before any work, then locked while written (:func:`_own_folder`)
own_folder = _own_folder
#: an earlier result replaced with ``force``, else refused (:func:`_replace_or_refuse`)
replace_or_refuse = _replace_or_refuse
#: the model shared by a spec's runs, identified into ``out/identify`` (:func:`_resolve_model`)
resolve_model = _resolve_model
#: the files a spec's command reads (:func:`_spec_inputs`)
spec_inputs = _spec_inputs
