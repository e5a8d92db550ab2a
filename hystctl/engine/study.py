"""Monte-Carlo robustness studies: a spec's controller on ``n`` drawn variations of its plant.

``hystctl track SPEC`` runs a spec with a ``variations:`` section (:mod:`hystctl.spec.variations`)
as a study::

    load_spec (sized, drawn, every drawn plant built)  ->  the run folder checked, the backend
    started (a scheduler that does not answer: exit 2, nothing written)  ->  the folder locked
    ->  the model (identified once, on the nominal plant)  ->  the variations, in batches, on
    the backend (hystctl.engine.backends: serial, joblib, Dask)  ->  the worst re-simulated with
    their data  ->  summary.csv, study.csv, study.json, bands.png / bands.pdf

Every run of the spec (one, or each run of its ``sweep``) is simulated on every variation
``i``: the run's plant with the drawn parameters of ``i``, its sensor noise seeded by ``i``
(the same plant and noise for every controller of a sweep), the controller and the reference
as the run has them. The controller is built against the *nominal* plant (its model, its
normalization and limits are what a designer had); only the simulated plant varies. A
variation is a pure function of the spec and ``i``, so serial, joblib and Dask give
byte-identical summaries, whatever the batch size or the order in which batches finish.

Workers never write: a batch returns its rows (and the data of the variations whose
``data.csv`` is kept) and this process writes everything, in the run folder it holds locked
(:mod:`hystctl.rundir.folder`: whole rows, atomic ``meta.json`` with a terminal status). So
a cluster needs no shared file system, and the rules of a plain ``track`` hold: an earlier
result needs ``--force`` or ``--resume``; Ctrl-C or SIGTERM ends with the finished rows written, the
variations in flight INTERRUPTED and the others PENDING; a worker that dies fails its
batch's variations (FAILED, with the reason) and the study goes on. ``summary.csv`` is also
written every :data:`CHECKPOINT_S` seconds while the study runs, so that even a study whose
process is killed can be resumed (``--resume`` keeps every COMPLETED row whose seed and drawn
values are the ones the spec draws now).

Files of a study folder
-----------------------
``summary.csv``
    One row per (run, variation): the columns of a plain track's summary, ``variation``, and
    the drawn values (``plant.params.mode_hz``, ``plant.params.model.weights[0]``, ...; full
    precision).
``study.csv``
    One row per run: variations, completed, failed, and the percentiles p5, p50, p95, the
    worst and the mean of e_rms and e_m in % (numpy's linear interpolation over the COMPLETED
    variations, from the values as summary.csv has them, so it can be recomputed from that
    file), and the variation ids of the worst e_rms and the worst e_m.
``study.json``
    The draws and their distributions, the seeds, the backend, the timing, the kept data.
``bands.png``, ``bands.pdf``
    drawn by the caller (``draw``: the CLI passes :func:`hystctl.report.montecarlo.save_bands`),
    inside the folder's lock; the engine does not know the report.
``<run>-v<i>/``
    ``data.csv`` and ``meta.json`` of the variations whose data is kept (``keep_data``: the
    first N, and the worst M by e_rms, simulated again after the study).
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hystctl import interrupts
from hystctl.engine.backends import TaskFailed, environment
from hystctl.engine.run import MemorySink, build_controller, build_signals, now, run_one
from hystctl.engine.track import check_result, resolve_model
from hystctl.errors import HystctlError, InputError, SpecError
from hystctl.loop import simulate
from hystctl.rundir import claim
from hystctl.rundir.folder import (
    SUMMARY_COLUMNS,
    SUMMARY_FORMATS,
    DataWriter,
    count_data_rows,
    finish_meta,
    json_text,
    read_meta,
    versions,
    write_meta,
)
from hystctl.rundir.guards import FolderOwner, check_output_folder, claim_folder, hystctl_entries
from hystctl.safeio import OutputError, atomic_write, io_errors
from hystctl.spec import builders

__all__ = [
    "STUDY_FILES",
    "CHECKPOINT_S",
    "Plan",
    "Study",
    "make_plan",
    "simulate_variation",
    "run_batch",
    "warm",
    "run_study",
    "study_table",
    "format_rows",
]

#: files a study writes at the top of its folder
STUDY_FILES = ("summary.csv", "study.csv", "study.json", "bands.png", "bands.pdf")
#: seconds between two checkpoints of summary.csv while a study runs
CHECKPOINT_S = 10.0
#: variations per task at most when the spec gives no ``batch``, and samples per task at most
#: (about 0.1-0.3 s of the compiled loop: a stop or a dead worker loses little)
_MAX_BATCH = 250
_MAX_BATCH_SAMPLES = 2_000_000
#: samples per task at least when the spec gives no ``batch`` (the last, smallest tasks)
_MIN_BATCH_SAMPLES = 20_000
#: statistics of study.csv, per metric
_STATS = ("p5", "p50", "p95", "worst", "mean")


# -- the plan: what every worker needs --------------------------------------------------------
@dataclass
class Plan:
    """Everything a variation needs, sent to each worker once.

    Attributes
    ----------
    runs : list of hystctl.spec.schema.RunSpec
        The spec's runs (its sweep), each simulated on every variation.
    model : HysteresisModel or None
        The controller's model (identified once, or given).
    variations : hystctl.spec.variations.Variations
    source : str
        The spec file.
    """

    runs: list
    model: Any
    variations: Any
    source: str = ""
    _parts: dict = field(default_factory=dict, repr=False, compare=False)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_parts"] = {}  # built again where it lands
        return state

    @property
    def n(self) -> int:
        """Variations per run."""
        return self.variations.n

    @property
    def total(self) -> int:
        """Rows of the study: runs x variations."""
        return len(self.runs) * self.n

    def index(self, p: int, i: int) -> int:
        """The row index of run ``p`` (position in :attr:`runs`), variation ``i``."""
        return self.runs[p].index * self.n + i

    def row_id(self, p: int, i: int) -> str:
        """``v017``, or ``<run id>-v017`` when the spec has a sweep (a run folder's name)."""
        width = max(3, len(str(self.n - 1)))
        tag = f"v{i:0{width}d}"
        return f"{self.runs[p].run_id}-{tag}" if self.runs[p].labels else tag

    def nominal(self, p: int):
        """``(plant, signals)`` of run ``p``: its nominal plant and its signals in that
        plant's units (:func:`hystctl.engine.run.build_signals`), built once here."""
        got = self._parts.get(p)
        if got is None:
            run = self.runs[p]
            s = run.spec
            plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
            got = self._parts[p] = (plant, build_signals(run, plant))
        return got


def make_plan(loaded, model) -> Plan:
    """The plan of a loaded study spec and its controller's model."""
    return Plan(list(loaded.runs), model, loaded.variations, str(loaded.path))


# -- one variation ----------------------------------------------------------------------------
def simulate_variation(plan: Plan, p: int, i: int, *, keep: bool = False) -> dict[str, Any]:
    """Run ``p`` of the plan on variation ``i``: its summary row, and its data when kept.

    The run is the run engine's (:func:`hystctl.engine.run.run_one`, as ``track`` runs it:
    pre-roll, the learning of a learning controller on this variation, the loop, the score
    over the spec's cycles), on the drawn plant with the variation's noise seed; the
    controller and the signals are built against the nominal plant. Its rows go to memory
    (:class:`hystctl.engine.run.MemorySink`), never to a file. A failure of the run is its row
    (FAILED, with the message and the samples computed before it), never an exception.

    Returns
    -------
    dict
        ``row`` (the summary row), ``data`` (``{column: array}`` when ``keep``, else None),
        ``meta`` (what the kept run's meta.json records beside the spec).
    """
    run = plan.runs[p]
    s = run.spec
    var = plan.variations
    nominal, signals = plan.nominal(p)
    values = var.values(s.plant, nominal, i)
    seed = var.noise_seed(i)
    row = _row(plan, p, i, values, seed)
    t0 = time.perf_counter()
    sink = MemorySink(keep=keep)
    meta: dict[str, Any] = {"started": now()}
    try:
        plant_spec = var.plant_spec(s.plant, nominal, i)
    except Exception as exc:  # noqa: BLE001 - a failed variation is its row; the others go on
        row.update(status="FAILED",
                   error=exc.message if isinstance(exc, HystctlError)
                   else f"{type(exc).__name__}: {exc}")
        return {"row": row, "data": None, "meta": meta if keep else None}
    out = run_one(run, sink, model=plan.model, meta=meta, plant_spec=plant_spec,
                  nominal=nominal, signals=signals, seed=seed)
    row.update(n_samples=out.samples, status=out.status, error=out.error)
    if out.score is not None:
        row.update(_scored(out.score))
    meta.pop("model", None)  # the kept run's meta.json has the study's model
    meta["duration_s"] = round(time.perf_counter() - t0, 6)
    return {"row": row, "data": sink.data, "meta": meta if keep else None}


def _row(plan: Plan, p: int, i: int, values: dict, seed: int) -> dict[str, Any]:
    run = plan.runs[p]
    s = run.spec
    return {
        "experiment": run.experiment, "run": plan.row_id(p, i), "index": plan.index(p, i),
        "variation": i, "plant": s.plant.kind, "controller": run.controller,
        "reference": s.signal.kind, "frequency_hz": s.frequency, "seed": seed, "dt_s": s.dt,
        "e_rms_pct": None, "e_m_pct": None, "max_abs": None, "mean_abs": None, "window": None,
        "window_start_s": None, "window_end_s": None, "n_scored": None, "steady": None,
        "settled_cycle": None, "n_samples": 0, "status": "PENDING", "error": None,
        **plan.variations.flat(values),
    }


def _scored(sc: dict) -> dict[str, Any]:
    return {"e_rms_pct": sc["e_rms_pct"], "e_m_pct": sc["e_m_pct"], "max_abs": sc["max_abs"],
            "mean_abs": sc["mean_abs"], "window": ",".join(str(c) for c in sc["cycles"]),
            "window_start_s": sc["t0"], "window_end_s": sc["t1"],
            "n_scored": sc["n_samples"], "steady": sc["steady"],
            "settled_cycle": sc["settled_cycle"]}


def run_batch(plan: Plan, items) -> list[dict[str, Any]]:
    """:func:`simulate_variation` of every ``(p, i, keep)`` of a task (a worker's call)."""
    return [simulate_variation(plan, p, i, keep=keep) for p, i, keep in items]


def warm(plan: Plan) -> None:
    """Load (or compile) the loop of every part pair of the plan in this process, once.

    A new process pays about 1 s to load a pair's cached loop (about 10 s the first time the
    pair is compiled on a machine); doing it here, before the first batch, keeps that cost
    out of the batches and off the figures of the benchmark.
    """
    seen = set()
    for p, run in enumerate(plan.runs):
        try:
            nominal, sig = plan.nominal(p)
            controller = build_controller(run, plan.model, nominal)
            key = (type(nominal), type(controller))
            if key in seen:
                continue
            seen.add(key)
            n = min(4, sig.t.size)
            simulate(nominal, controller, None if sig.r is None else sig.r[:n], run.spec.dt,
                     exo={k: v[:n] for k, v in sig.exo.items()} or None)
        except Exception:  # noqa: BLE001, S112 - each variation then fails with the reason
            continue


# -- summary.csv and study.csv ----------------------------------------------------------------
def _columns(plan: Plan) -> tuple[str, ...]:
    head = list(SUMMARY_COLUMNS)
    head.insert(head.index("index") + 1, "variation")
    return (*head, *plan.variations.columns())


def _fmt(value: Any, col: str, drawn: set[str]) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        text = value
        if any(c in text for c in ',"\n'):
            text = '"' + text.replace('"', '""').replace("\n", " ") + '"'
        return text
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            return ""
        # drawn values at full precision: a row gives its plant back exactly
        return ("%.17g" if col in drawn else SUMMARY_FORMATS.get(col, "%.6g")) % value
    return str(value)


def format_rows(rows, columns) -> str:
    """CSV text of ``rows`` (sorted by ``index``) in ``columns``, with summary.csv's formats
    (:data:`hystctl.rundir.folder.SUMMARY_FORMATS`) and the drawn values at full precision.

    A row read back from an earlier summary.csv (strings) is written as it was read.
    """
    columns = list(columns)
    drawn = {c for c in columns if c.startswith("plant.")}
    lines = [",".join(columns)]
    for row in sorted(rows, key=lambda r: int(r["index"])):
        if row.get("_text") is not None:
            lines.append(row["_text"])
            continue
        lines.append(",".join(_fmt(row.get(c), c, drawn) for c in columns))
    return "\n".join(lines) + "\n"


def _as_written(row: dict, columns) -> dict[str, str]:
    """The row as summary.csv has it: ``{column: text}``."""
    drawn = {c for c in columns if c.startswith("plant.")}
    return {c: _fmt(row.get(c), c, drawn) for c in columns}


def study_table(plan: Plan, rows: dict[int, dict]):
    """study.csv as a DataFrame: per run, the counts and the percentiles (module docstring)."""
    import pandas as pd

    out = []
    cols = ("index", "run", "status", "e_rms_pct", "e_m_pct")  # what the table reads
    for p, run in enumerate(plan.runs):
        mine = [_as_written(rows[plan.index(p, i)], cols) for i in range(plan.n)]
        ok = [r for r in mine if r["status"] == "COMPLETED"]
        entry: dict[str, Any] = {
            "experiment": run.experiment, "run": run.run_id, "controller": run.controller,
            "reference": run.spec.signal.kind, "frequency_hz": run.spec.frequency,
            "variations": plan.n, "completed": len(ok),
            "failed": sum(r["status"] == "FAILED" for r in mine),
        }
        for metric in ("e_rms_pct", "e_m_pct"):
            vals = np.array([float(r[metric]) for r in ok if r[metric] != ""])
            stats = dict.fromkeys(_STATS, math.nan)
            if vals.size:
                p5, p50, p95 = np.percentile(vals, [5, 50, 95])
                stats = {"p5": p5, "p50": p50, "p95": p95, "worst": float(vals.max()),
                         "mean": float(vals.mean())}
            for k, v in stats.items():
                entry[f"{metric}_{k}"] = float(v)
        for metric, name in (("e_rms_pct", "worst_variation"), ("e_m_pct", "worst_e_m_variation")):
            scored = [(float(r[metric]), -int(r["index"]), r["run"]) for r in ok if r[metric]]
            entry[name] = max(scored)[2] if scored else None
        out.append(entry)
    return pd.DataFrame(out)


def _table_text(table) -> str:
    lines = [",".join(table.columns)]
    for rec in table.to_dict("records"):
        cells = []
        for c, v in rec.items():
            if v is None or (isinstance(v, float) and not math.isfinite(v)):
                cells.append("")
            elif c.startswith(("e_rms_pct", "e_m_pct")):
                cells.append(f"{v:.4f}")
            elif c == "frequency_hz":
                cells.append(f"{v:.6g}")
            else:
                cells.append(str(v))
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


# -- the study --------------------------------------------------------------------------------
@dataclass
class Study:
    """What :func:`run_study` did.

    Attributes
    ----------
    summary : pandas.DataFrame
        summary.csv as read back (one row per run and variation).
    table : pandas.DataFrame
        study.csv (one row per run, the percentiles).
    folder : Path
    backend : str
        The backend's description.
    seconds : float
        Wall time of the variations run now with the workers' warm-up (on a local Dask
        cluster also its start, which overlaps the first task), not the set-up before them.
    ran : int
        Variations run now (the others were kept by ``--resume``).
    kept : list of str
        The variations whose data.csv is in the folder.
    figure : dict
        What ``draw`` wrote: ``{"png": path, "pdf": path}`` of the bands figure (empty when
        not drawn).
    """

    summary: Any
    table: Any
    folder: Path
    backend: str
    seconds: float
    ran: int = 0
    kept: list[str] = field(default_factory=list)
    figure: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[str]:
        """Variations (row ids) that did not complete."""
        return [str(r) for r, s in zip(self.summary["run"], self.summary["status"], strict=True)
                if s != "COMPLETED"]


def _batches(plan: Plan, todo: list[tuple[int, int]], keep_first: set, workers: int
             ) -> list[list[tuple[int, int, bool]]]:
    """The tasks: ``todo`` cut into batches; results never depend on it.

    The spec's ``batch`` fixes their size. By default they shrink as the study goes on
    (guided): each is a quarter of one worker's share of what is left, at most
    :data:`_MAX_BATCH` variations and :data:`_MAX_BATCH_SAMPLES` samples, and at least
    :data:`_MIN_BATCH_SAMPLES` samples (a task's own cost, a few ms, stays small beside it).
    Large batches first keep that cost low; small ones last let the workers finish together
    instead of one waiting for the other's last large batch.
    """
    items = [(p, i, (p, i) in keep_first) for p, i in todo]
    size = plan.variations.spec.batch
    if size is not None:
        return [items[a:a + size] for a in range(0, len(items), size)]
    longest = max(max(r.spec.run_duration / r.spec.dt for r in plan.runs), 1.0)
    cap = max(1, min(_MAX_BATCH, int(_MAX_BATCH_SAMPLES // longest)))
    least = max(1, min(cap, math.ceil(_MIN_BATCH_SAMPLES / longest)))
    share = 4 * max(1, workers)
    out, a = [], 0
    while a < len(items):
        n = max(least, min(cap, math.ceil((len(items) - a) / share)))
        out.append(items[a:a + n])
        a += n
    return out


def run_study(loaded, out_dir, backend, *, force: bool = False, resume: bool = False,
              on_progress: Callable | None = None, on_note: Callable[[str], None] | None = None,
              draw: Callable | None = None) -> Study:
    """Run a study spec into a run folder (module docstring).

    Parameters
    ----------
    loaded : hystctl.spec.schema.LoadedSpec
        A spec with ``variations:`` (:func:`hystctl.spec.load.load_spec`).
    out_dir : str or Path
        The run folder.
    backend : hystctl.engine.backends.Backend
        Not started: it is started once the folder has been checked (a scheduler that does
        not answer is refused with nothing written).
    force, resume : bool
        An earlier result in the folder: replace it, or keep its COMPLETED rows.
    on_progress : callable, optional
        ``on_progress(samples, total, label)`` per finished batch.
    on_note : callable, optional
        Lines for the user (a lock taken over, a result replaced or resumed).
    draw : callable, optional
        ``draw(folder, table, summary) -> {format: path}``: the figure of the study, drawn in
        the folder while it is held (``bands.png`` / ``bands.pdf``:
        :func:`hystctl.report.montecarlo.save_bands`); none when omitted.

    Returns
    -------
    Study

    Raises
    ------
    SpecError, InputError, OutputError
        Before anything runs (exit 2); OutputError also when a kept run cannot be written
        (the summary is written first).
    KeyboardInterrupt
        Ctrl-C, SIGTERM, SIGHUP: after the summary is written.
    """
    if loaded.variations is None:
        raise SpecError(f"{loaded.path}: variations: this spec is not a study")
    if force and resume:
        raise InputError("--force and --resume: give one of them (--force replaces the earlier "
                         "result, --resume keeps its completed variations)")
    out = Path(out_dir)
    note = on_note or (lambda line: None)
    owner = FolderOwner.of("track", loaded.path, loaded.spec.experiment)
    inputs = claim.spec_inputs(loaded)
    size = loaded.size.bytes_to_write
    # read-only first: a folder we may not use is refused before a cluster is started
    pre = check_output_folder(out, owner=owner, inputs=inputs, force=force, writes=STUDY_FILES,
                              expected_bytes=size)
    stale = [p for p in pre.stale if p.name != ".hystctl-folder.json"]
    if stale and not force and not resume:
        _refuse_earlier(out, pre, stale)
    with backend:
        with claim.own_folder(out, owner=owner, inputs=inputs, force=force, writes=STUDY_FILES,
                              expected_bytes=size, note=note) as check:
            stale = [p for p in check.stale if p.name != ".hystctl-folder.json"]
            earlier: dict[int, dict] = {}
            if stale and not force and not resume:
                _refuse_earlier(out, check, stale)
            if stale and force:
                claim.replace_or_refuse(out, check, force=True, what="result", note=note,
                                        stale=stale)
            claim_folder(out, owner)
            model = resolve_model(loaded, out)
            check_result(loaded, model)
            plan = make_plan(loaded, model)
            if stale and resume:
                if not check.same_owner:
                    whose = check.owner.describe() if check.owner else "another command"
                    raise OutputError(f"--resume: {out} holds the results of {whose}, not of "
                                      "this spec; use --force to replace them")
                earlier = _earlier_rows(out, plan)
                note(f"{out}: resuming: kept {len(earlier)} completed variation(s), running "
                     f"{plan.total - len(earlier)}")
            return _run(plan, loaded, out, backend, earlier, on_progress, note, draw)


def _refuse_earlier(out: Path, check, stale) -> None:
    whose = "this spec" if check.same_owner else (
        check.owner.describe() if check.owner else "hystctl")
    raise OutputError(f"--out {out}: holds an earlier result of {whose} "
                      f"({claim.describe(out, stale)}); use --resume to keep its completed "
                      "variations and run the others, or "
                      "--force to replace it")


def _earlier_rows(out: Path, plan: Plan) -> dict[int, dict]:
    """The COMPLETED rows of an earlier summary.csv that this plan would write the same (seed,
    ids and drawn values as text), kept as written."""
    path = out / "summary.csv"
    if not path.is_file():
        return {}
    cols = _columns(plan)
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            lines = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error):
        return {}
    if header is None or tuple(header) != cols:
        return {}
    text = path.read_text(encoding="utf-8").splitlines()[1:]
    want = {}
    for p in range(len(plan.runs)):
        s = plan.runs[p].spec
        nominal = plan.nominal(p)[0]
        for i in range(plan.n):
            values = plan.variations.values(s.plant, nominal, i)
            row = _as_written(_row(plan, p, i, values, plan.variations.noise_seed(i)), cols)
            want[int(row["index"])] = row
    kept = {}
    fixed = [c for c in cols if c in ("experiment", "run", "index", "variation", "plant",
                                      "controller", "reference", "frequency_hz", "seed", "dt_s")
             or c.startswith("plant.")]
    if len(text) != len(lines):  # a quoted field across lines: compare fields only
        text = [None] * len(lines)
    for cells, line in zip(lines, text, strict=True):
        got = dict(zip(cols, cells, strict=False))
        try:
            k = int(got.get("index", ""))
        except ValueError:
            continue
        w = want.get(k)
        if w is None or got.get("status") != "COMPLETED" or any(got.get(c) != w[c]
                                                                  for c in fixed):
            continue
        kept[k] = {**got, "index": k, "_text": line if line is not None else
                   ",".join(_fmt(got[c], c, set()) for c in cols)}
    return kept


def _run(plan: Plan, loaded, out: Path, backend, earlier: dict[int, dict], on_progress, note,
         draw: Callable | None) -> Study:
    var = plan.variations
    keep = var.spec.keep
    first = plan.n if keep == "all" else min(plan.n, keep.first)
    worst = 0 if keep == "all" else keep.worst
    keep_first = {(p, i) for p in range(len(plan.runs)) for i in range(first)}
    rows: dict[int, dict] = dict(earlier)
    kept_ok = {k for k in earlier if _kept_complete(out, plan, earlier[k])}
    todo = [(p, i) for p in range(len(plan.runs)) for i in range(plan.n)
            if plan.index(p, i) not in rows
            or ((p, i) in keep_first and plan.index(p, i) not in kept_ok)]
    for p, i in todo:
        rows.pop(plan.index(p, i), None)
    _remove_unkept(out, plan, keep_first, worst, kept_ok)
    cols = _columns(plan)
    per_run = [int(np.floor(r.spec.run_duration / r.spec.dt + 1e-9)) for r in plan.runs]
    total = sum(per_run[p] for p, _ in todo)
    tasks = _batches(plan, todo, keep_first, backend.workers)
    started = now()
    warm(plan)  # compiled (or loaded) here first: the workers then load it from the cache
    t0 = time.perf_counter()
    last = time.monotonic()
    try:
        for k, result in backend.run(run_batch, plan, tasks, warm=warm):
            with interrupts.deferred():  # a batch's rows and kept runs go down whole
                if isinstance(result, TaskFailed):
                    for p, i, _ in tasks[k]:
                        values = var.values(plan.runs[p].spec.plant, plan.nominal(p)[0], i)
                        row = _row(plan, p, i, values, var.noise_seed(i))
                        row.update(status="FAILED", error=result.reason)
                        rows[row["index"]] = row
                else:
                    for res in result:
                        rows[res["row"]["index"]] = res["row"]
                        if res["data"] is not None:
                            _write_kept(out, plan, res)
            if on_progress is not None:
                on_progress(sum(per_run[p] for p, _, _ in tasks[k]), total,
                            plan.row_id(*tasks[k][-1][:2]))
            if time.monotonic() - last > CHECKPOINT_S:
                with interrupts.deferred():
                    atomic_write(out / "summary.csv", format_rows(_with_pending(
                        plan, rows, set(), "not run yet"), cols))
                last = time.monotonic()
        seconds = time.perf_counter() - t0
        backend.release()  # every result is in: a local cluster stops while the files go down
        _keep_worst(plan, rows, worst, keep_first, kept_ok, out, note)
    except KeyboardInterrupt as exc:
        reason = interrupts.reason_of(exc)
        flying = {(p, i) for k in backend.in_flight for p, i, _ in tasks[k]}
        backend.close(kill=True)
        with interrupts.deferred():
            atomic_write(out / "summary.csv", format_rows(_with_pending(
                plan, rows, flying, f"not started: {reason}", reason), cols))
            _write_json(out, plan, loaded, backend, started, None, _kept(out), "INTERRUPTED")
        raise
    except OutputError as exc:
        backend.close(kill=True)
        flying = {(p, i) for k in backend.in_flight for p, i, _ in tasks[k]}
        stop = f"stopped: a kept run could not be written ({exc.message})"
        try:
            atomic_write(out / "summary.csv", format_rows(_with_pending(
                plan, rows, flying, stop, stop), cols))
            where = f"see {out / 'summary.csv'}"
        except OutputError:
            where = "the summary could not be written either"
        raise OutputError(f"{exc.message} ({where})") from None
    with interrupts.deferred():
        atomic_write(out / "summary.csv", format_rows(rows.values(), cols))
        table = study_table(plan, rows)
        atomic_write(out / "study.csv", _table_text(table))
        _write_json(out, plan, loaded, backend, started, seconds, _kept(out), "COMPLETED",
                    len(todo))
    summary = _read_summary(out)
    files = {}
    if draw is not None:
        with interrupts.deferred():
            files = draw(out, table, summary)
    return Study(summary, table, out, backend.describe(), seconds, len(todo), _kept(out), files)


def _kept(out: Path) -> list[str]:
    """The variations whose data is in the folder (their run folders)."""
    return sorted(p.name for p in out.iterdir() if p.is_dir() and (p / "meta.json").is_file())


def _with_pending(plan: Plan, rows: dict, flying: set, pending: str,
                  interrupted: str | None = None) -> list[dict]:
    """Every row: the finished ones, INTERRUPTED for ``flying``, PENDING for the others."""
    out = list(rows.values())
    var = plan.variations
    for p in range(len(plan.runs)):
        for i in range(plan.n):
            if plan.index(p, i) in rows:
                continue
            values = var.values(plan.runs[p].spec.plant, plan.nominal(p)[0], i)
            row = _row(plan, p, i, values, var.noise_seed(i))
            if (p, i) in flying and interrupted is not None:
                row.update(status="INTERRUPTED", error=interrupted)
            else:
                row.update(status="PENDING", error=pending)
            out.append(row)
    return out


def _read_summary(out: Path):
    import pandas as pd

    return pd.read_csv(out / "summary.csv", keep_default_na=False, na_values=[""])


def _write_json(out: Path, plan: Plan, loaded, backend, started, seconds, kept, status,
                ran: int = 0) -> None:
    data = {
        "experiment": loaded.spec.experiment,
        "status": status,
        "source": str(loaded.path),
        "runs": [r.run_id for r in plan.runs],
        "variations": plan.variations.to_dict(),
        "rows": plan.total,
        "model": plan.model.to_dict() if plan.model is not None else None,
        "backend": backend.describe(),
        "started": started,
        "ended": now(),
        "seconds": None if seconds is None else round(seconds, 3),
        "ran": ran,
        "runs_per_s": None if not seconds or not ran else round(ran / seconds, 2),
        "kept_data": sorted(kept),
        "percentiles": "numpy.percentile (linear) of the COMPLETED rows' values as written "
                       "in summary.csv",
        "environment": environment(),
    }
    atomic_write(out / "study.json", json_text(data))


# -- kept runs --------------------------------------------------------------------------------
def _variation_spec(plan: Plan, p: int, i: int) -> dict:
    run = plan.runs[p]
    nominal = plan.nominal(p)[0]
    ps = plan.variations.plant_spec(run.spec.plant, nominal, i)
    s = run.spec.model_copy(update={"plant": ps, "variations": None})
    return s.model_dump(mode="json", exclude={"sweep", "variations"})


def _write_kept(out: Path, plan: Plan, res: dict) -> str:
    """A kept variation's folder: meta.json (RUNNING, then its terminal status) and data.csv
    in whole rows (:class:`hystctl.rundir.folder.DataWriter`)."""
    row = res["row"]
    i = int(row["variation"])
    p = next(q for q in range(len(plan.runs)) if plan.index(q, i) == row["index"])
    run = plan.runs[p]
    folder = out / row["run"]
    data = res["data"]
    meta = {
        "experiment": run.experiment, "run": row["run"], "index": row["index"],
        "status": "RUNNING", "seed": row["seed"], "source": plan.source, "labels": run.labels,
        "variation": {"i": i, "seed": plan.variations.seed,
                      "values": plan.variations.values(run.spec.plant, plan.nominal(p)[0], i)},
        "spec": _variation_spec(plan, p, i), "versions": versions(),
        "started": res["meta"].get("started"), "ended": None, "duration_s": None,
        "samples": 0, "error": None,
        "model": plan.model.to_dict() if plan.model is not None else None,
        **{k: v for k, v in res["meta"].items() if k not in ("started", "duration_s")},
    }
    with io_errors(folder, "create the run folder"):
        folder.mkdir(parents=True, exist_ok=True)
    write_meta(folder, meta)
    writer = DataWriter(folder / "data.csv", tuple(data))
    try:
        writer.append(data)
    finally:
        writer.close()
    if row["status"] == "COMPLETED":
        meta["summary"] = row
    finish_meta(folder, meta, row["status"], reason=row.get("error"), samples=writer.rows,
                duration_s=res["meta"].get("duration_s"))
    return row["run"]


def _kept_complete(out: Path, plan: Plan, row: dict) -> bool:
    """Whether an earlier kept variation's folder is whole (COMPLETED, its rows on disk)."""
    folder = out / str(row["run"])
    if not folder.is_dir():
        return False
    try:
        meta = read_meta(folder)
    except HystctlError:
        return False
    rows, partial = count_data_rows(folder / "data.csv")
    return meta.get("status") == "COMPLETED" and not partial and rows == meta.get("samples") \
        and str(meta.get("seed")) == str(row["seed"])


def _remove_unkept(out: Path, plan: Plan, keep_first, worst: int, kept_ok: set) -> None:
    """Run folders of an earlier result that this study will not keep as they are."""
    import shutil

    ok_ids = set()
    for p in range(len(plan.runs)):
        for i in range(plan.n):
            if plan.index(p, i) in kept_ok and ((p, i) in keep_first or worst):
                ok_ids.add(plan.row_id(p, i))
    own, _ = hystctl_entries(out)
    for entry in own:
        if entry.is_dir() and entry.name != "identify" and entry.name not in ok_ids:
            shutil.rmtree(entry)


def _keep_worst(plan: Plan, rows: dict, worst: int, keep_first: set, kept_ok: set, out: Path,
                note) -> None:
    """Simulate the ``worst`` worst variations of each run again, with their data; check that
    they give the rows they gave before (at summary.csv's precision)."""
    if worst <= 0:
        return
    cols = _columns(plan)
    for p in range(len(plan.runs)):
        done = [rows[plan.index(p, i)] for i in range(plan.n)]
        scored = [r for r in done if r.get("status") == "COMPLETED"]
        order = sorted(scored, key=lambda r: (-float(r["e_rms_pct"]), int(r["index"])))
        for row in order[:worst]:
            i = int(row["variation"])
            if (p, i) in keep_first or plan.index(p, i) in kept_ok:
                continue
            res = simulate_variation(plan, p, i, keep=True)
            again, before = _as_written(res["row"], cols), _as_written(row, cols)
            if again != before:
                note(f"{row['run']}: simulated again here it differs from its first result "
                     "at summary.csv's precision (the machines compute differently); its "
                     "data.csv is this process's")
            _write_kept(out, plan, res)
