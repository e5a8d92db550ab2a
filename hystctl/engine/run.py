"""One run: its parts and signals built once, pre-roll, learning, the loop in chunks, score.

:func:`run_one` is the one engine every way of running calls: ``track`` (each run of a spec,
its rows to a run folder, :class:`hystctl.rundir.sink.RunFolder`), a Monte-Carlo study (each
variation, its rows kept in memory or dropped, :class:`MemorySink`: the workers never
write), and the rig builds the same parts and signals (:func:`build_signals`,
:func:`build_controller`) for its paced loop::

    sink.open(meta)  ->  plant, signals, controller  ->  sink.start(meta, columns)
      ->  [pre-roll]  ->  [learning: the controller learns its table]
      ->  the compiled loop, chunk by chunk, state carried  ->  sink.append(rows) per chunk
      ->  score  ->  sink.finish(status)

A run depends only on its resolved spec, its seed and its model, never on the chunking or
on which process runs it. Its end is a terminal status the sink records: COMPLETED,
FAILED (any exception: the outcome says why, the rows computed before it stay), or
INTERRUPTED (a stop request: recorded, then the :class:`KeyboardInterrupt` is re-raised).

Columns of a run's data: ``t`` [s], the reference ``r`` (closed loop), every plant input and
output by name (``u`` [kV], ``y`` [mm] for the DEA twin; ``F`` where a load acts), then the
plant's derived columns (the DEA paper's normalized ``r_n``, ``u_n``, ``y_n``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Protocol

import numpy as np

from hystctl import interrupts
from hystctl.engine.learn import LEARNING_FILE, TABLE_FILE, learn_table, one_period
from hystctl.engine.preroll import preroll
from hystctl.engine.score import prediction, tracking
from hystctl.errors import HystctlError
from hystctl.loop import PartialRun, loop_path, simulate
from hystctl.rundir.folder import versions
from hystctl.safeio import OutputError
from hystctl.spec import builders
from hystctl.spec.builders import RunSignals, build_signals

__all__ = ["Sink", "MemorySink", "Outcome", "RunSignals", "run_one", "build_signals",
           "build_controller", "base_meta", "summary_row", "data_columns", "signal_table",
           "now"]


# -- where a run's rows go -------------------------------------------------------------------
class Sink(Protocol):
    """Where :func:`run_one` hands a run's records (a run folder, memory, a recorder).

    ``rows`` is the number of whole rows it holds. :meth:`close` and :meth:`finish` may raise
    a :class:`~hystctl.errors.HystctlError` (a full disk): the run is then FAILED with it.
    """

    rows: int

    def open(self, meta: dict[str, Any]) -> None:
        """Before the parts are built: the run has started (``meta``: status RUNNING)."""

    def start(self, meta: dict[str, Any], columns: tuple[str, ...]) -> None:
        """The parts are built (recorded in ``meta``); the rows will have ``columns``."""

    def append(self, block: dict[str, np.ndarray]) -> None:
        """Whole rows: ``{column: values}``, every column the same length."""

    def table(self, name: str, columns: dict[str, np.ndarray], step: int | None = None
              ) -> bool:
        """A side table of the run (``ilc_table.csv``, ``learning.csv``, ``prediction.csv``);
        whether it was kept as a file."""

    def close(self) -> None:
        """No more rows."""

    def finish(self, meta: dict[str, Any], status: str, reason: str | None,
               duration_s: float) -> None:
        """The terminal status (``meta`` as it is now)."""


@dataclass
class MemorySink:
    """A run's rows kept in memory (``keep``) or only counted: a Monte-Carlo variation.

    Nothing is written, so a study's workers never touch the file system; the process that
    holds the study's folder writes a kept variation from :attr:`data` and :attr:`meta`.
    """

    keep: bool = False
    rows: int = 0
    meta: dict[str, Any] = field(default_factory=dict)
    status: str | None = None
    _blocks: list = field(default_factory=list, repr=False)

    def open(self, meta):
        self.meta = meta

    def start(self, meta, columns):
        self.meta = meta

    def append(self, block):
        n = len(next(iter(block.values()))) if block else 0
        self.rows += n
        if self.keep:
            self._blocks.append({k: np.asarray(v) for k, v in block.items()})

    def table(self, name, columns, step=None):
        return False

    def close(self):
        pass

    def finish(self, meta, status, reason, duration_s):
        self.meta, self.status = meta, status

    @property
    def data(self) -> dict[str, np.ndarray] | None:
        """The kept rows, ``{column: values}`` (None when not kept)."""
        if not self.keep:
            return None
        if not self._blocks:
            return {}
        return {k: np.concatenate([b[k] for b in self._blocks]) for k in self._blocks[0]}


@dataclass
class Outcome:
    """How one run ended.

    Attributes
    ----------
    status : {"COMPLETED", "FAILED"}
        (INTERRUPTED is recorded by the sink, then raised.)
    error : str or None
        Why it failed (and, when the sink could not record it, why not).
    samples : int
        Whole rows the sink holds.
    score : dict or None
        The tracking (or prediction) score: :func:`hystctl.engine.score.tracking`.
    meta : dict
        What the run's ``meta.json`` records (the parts, pre-roll, learning, score).
    io_fault : bool
        It failed because its output could not be written (disk full, read-only): the other
        runs would fail the same way.
    """

    status: str
    error: str | None
    samples: int
    score: dict | None
    meta: dict[str, Any]
    io_fault: bool = False


# -- the parts -------------------------------------------------------------------------------
def build_controller(run, model, plant):
    """A run's controller, built against ``plant`` (its limits and normalization); None for
    an open-loop drive."""
    s = run.spec
    if s.drive is not None:
        return None
    return builders.build_controller(s.controller, model=model, plant=plant, dt=s.dt,
                                     limits=builders.plant_limits(plant), search=run.folder)


def data_columns(plant, controller) -> tuple[str, ...]:
    """The columns of a run's data (module docstring)."""
    refs = tuple(controller.references) if controller is not None else ()
    names = ["t"]
    names += ["r"] if len(refs) == 1 else [f"r_{n}" for n in refs]
    names += list(plant.input_names) + list(plant.output_names)
    empty = {n: np.zeros(0) for n in names[1:]}
    names += list(plant.derived_columns(empty))
    return tuple(names)


def signal_table(plant) -> dict[str, dict[str, str]]:
    """``{name: {"role", "unit", "description"}}`` of a plant's inputs and outputs (the data
    columns' units, recorded in ``meta.json``)."""
    out = {}
    for role, group in (("input", plant.inputs), ("output", plant.outputs)):
        for sig in group:
            out[sig.name] = {"role": role, "unit": sig.unit,
                             "description": getattr(sig, "description", "")}
    return out


def now() -> str:
    """The time now, as ``meta.json`` records it (UTC, ms)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def base_meta(run) -> dict[str, Any]:
    """A run's ``meta.json`` when it starts (status RUNNING)."""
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
        "started": now(),
        "ended": None,
        "duration_s": None,
        "samples": 0,
        "error": None,
    }


def summary_row(run, status: str, *, score=None, n=0, error: str | None = None
                ) -> dict[str, Any]:
    """A run's summary row (:data:`hystctl.rundir.folder.SUMMARY_COLUMNS`) from its spec,
    status and score (also the rows of imported runs, :mod:`hystctl.playback.response`)."""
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


# -- the run ---------------------------------------------------------------------------------
def run_one(run, sink: Sink, *, model=None, meta: dict[str, Any] | None = None,
            plant_spec=None, nominal=None, signals: RunSignals | None = None,
            seed: int | None = None, chunk: int | None = None,
            on_chunk: Callable[[int, int], None] | None = None,
            summary: Callable[..., dict] | None = None) -> Outcome:
    """Run one run into ``sink`` (module docstring); a failure is the outcome, never raised.

    Parameters
    ----------
    run : hystctl.spec.schema.RunSpec
    sink : Sink
    model : HysteresisModel, optional
        The controller's model (identified, from a file, or inline); an open-loop run with a
        model is scored by its prediction.
    meta : dict, optional
        ``meta.json`` so far (default :func:`base_meta`); the run adds its parts, pre-roll,
        learning and score.
    plant_spec : PlantSpec, optional
        The plant simulated, when it is not the run's (a study's drawn variation).
    nominal : Plant, optional
        The plant the controller and the signals are built against (default: the simulated
        plant); a study's nominal plant, built once.
    signals : RunSignals, optional
        The run's signals on ``nominal``, when already built.
    seed : int, optional
        The noise seed (default the run's).
    chunk : int, optional
        Samples per chunk (default ``spec.chunk`` seconds).
    on_chunk : callable, optional
        ``on_chunk(samples_done, samples_total)`` after each chunk.
    summary : callable, optional
        ``summary(status, score=, n=)``: the run's summary row, which a COMPLETED run's
        ``meta.json`` keeps (``summary``; ``track --resume`` reuses it).

    Returns
    -------
    Outcome

    Raises
    ------
    KeyboardInterrupt
        A stop request (Ctrl-C, SIGTERM, SIGHUP, the parent gone), after the sink recorded
        INTERRUPTED with the rows it holds.
    """
    s = run.spec
    seed = run.seed if seed is None else int(seed)
    meta = base_meta(run) if meta is None else meta
    if model is not None:
        meta["model"] = model.to_dict()
    t_start = time.perf_counter()
    ended: dict[str, Any] = {"status": None}

    def finish(status: str, reason: str | None = None) -> None:
        with interrupts.deferred():  # a stop request waits until the status is recorded
            sink.finish(meta, status, reason, time.perf_counter() - t_start)
            ended["status"] = status

    try:
        sink.open(meta)
        plant = builders.build_plant(plant_spec if plant_spec is not None else s.plant,
                                     limits=s.limits, search=run.folder)
        nominal = plant if nominal is None else nominal
        sig = build_signals(run, nominal) if signals is None else signals
        controller = build_controller(run, model, nominal)
        meta["plant"] = plant.to_dict()
        meta["signals"] = signal_table(plant)
        if controller is not None:
            meta["controller"] = controller.to_dict()
        meta["loop"] = loop_path(plant, controller, s.dt)[0]
        meta["dt"] = s.dt
        sink.start(meta, data_columns(plant, controller))
        score = _loop(run, sink, plant, controller, sig, model, meta, seed, chunk, on_chunk)
        sink.close()
        if summary is not None:
            meta["summary"] = summary("COMPLETED", score=score, n=sink.rows)
        finish("COMPLETED")
        return Outcome("COMPLETED", None, sink.rows, score, meta)
    except KeyboardInterrupt as exc:
        _quietly(sink.close)
        if ended["status"] is None:  # a stop just after COMPLETED was recorded keeps it
            _quietly(finish, "INTERRUPTED", interrupts.reason_of(exc))
        raise
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a failed run is recorded, the
        # others go on; sys.exit() in a user's part is that part's failure, not hystctl's end
        msg = exc.message if isinstance(exc, HystctlError) else f"{type(exc).__name__}: {exc}"
        if isinstance(exc, SystemExit):
            msg = f"a part's code called sys.exit({exc.code!r})"
        closing = _quietly(sink.close)
        if closing and not msg.endswith(closing):
            msg = f"{msg}; {closing}"
        error = msg
        if ended["status"] is None:
            unrecorded = _quietly(finish, "FAILED", msg)
            if unrecorded:  # the status itself cannot be recorded (the disk is full)
                error = f"{msg}; its status could not be recorded: {unrecorded}"
        return Outcome("FAILED", error, sink.rows, None, meta,
                       io_fault=isinstance(exc, OutputError))


def _loop(run, sink, plant, controller, sig: RunSignals, model, meta, seed: int,
          chunk: int | None, on_chunk) -> dict | None:
    """Pre-roll, learning, the loop in chunks into the sink; the score."""
    s = run.spec
    t, r, exo_all = sig.t, sig.r, sig.exo
    n = t.size
    step = max(1, int(chunk if chunk is not None else round(s.chunk / s.dt)))
    state = None
    if s.preroll is not None and controller is not None:
        state, meta["preroll"] = preroll(plant, controller, r, s.dt, ramp=s.preroll.ramp,
                                         hold=s.preroll.hold, join=s.preroll.join,
                                         exo=exo_all, seed=seed)
    if controller is not None and getattr(controller, "learns", False):
        state, meta["learning"] = _learn(run, sink, plant, controller, r, state, seed)
    # the output the controller tracks (scored against its reference)
    tracked = controller.references[0] if controller is not None else plant.output_names[0]
    ys = np.empty(n)
    for a in range(0, n, step):
        interrupts.check()  # a held stop request, or this worker's parent gone
        b = min(n, a + step)
        exo_ab = {name: v[a:b] for name, v in exo_all.items()}
        try:
            if controller is None:
                res, state = simulate(plant, None, None, s.dt, seed=seed, state=state,
                                      exo=exo_ab)
            else:
                kw: dict[str, Any] = {"exo": exo_ab} if exo_ab else {}
                if controller.preview:
                    # the next chunk's first samples: the controller sees r(k + preview)
                    kw["ahead"] = r[b:b + controller.preview]
                res, state = simulate(plant, controller, r[a:b], s.dt, seed=seed,
                                      state=state, **kw)
        except PartialRun as partial:
            # the samples before the failure are recorded, then the run fails
            sink.append(partial.result.columns())
            raise
        sink.append(res.columns())
        ys[a:b] = res.outputs[tracked]
        if on_chunk:
            on_chunk(sink.rows, n)
    if controller is not None:
        score, meta["score"] = tracking(t, r, ys, s)
        return score
    if model is not None:  # an open-loop run with a model: scored by its prediction
        score, meta["score"], pred = prediction(model, plant, t, sig.drive, ys, s)
        sink.table("prediction.csv", pred, step)
        return score
    return None


def _learn(run, sink, plant, controller, r, state, seed: int):
    """The learning stage: the controller learns its table on ``plant`` (or replays the
    one it is given), then the run records with it fixed; the table and the iterations go
    to the sink as ``ilc_table.csv`` and ``learning.csv`` (:mod:`hystctl.engine.learn`)."""
    s = run.spec
    state, info, res = learn_table(plant, controller, r, s, state, seed=seed,
                                   search=run.folder)
    n = res.table.size
    r_period = one_period(np.asarray(r, dtype=float), s.frequency, s.dt)
    kept = sink.table(TABLE_FILE, {"t": np.arange(n) * s.dt, "r": r_period,
                                   "u_ilc": res.table})
    df = res.to_pandas()
    kept = sink.table(LEARNING_FILE, {c: df[c].to_numpy(dtype=float) for c in df.columns}) \
        and kept
    if kept:
        info.update(table_file=TABLE_FILE, learning_file=LEARNING_FILE)
    return state, info


def _quietly(fn: Callable, *args) -> str | None:
    """Call ``fn`` after a failure; the message of the error it raises, if any."""
    try:
        fn(*args)
    except HystctlError as exc:
        return exc.message
    return None
