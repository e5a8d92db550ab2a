"""One run on a real rig, from spec to run folder: the spec's rig checks and the preflight first.

:func:`run_rig_spec` is ``hystctl track`` of a spec whose plant is a real device: the rig's
checks (:func:`hystctl.spec.hardware.check_rig_spec`) and :func:`preflight`, then the scheduler of
every spec (:func:`hystctl.engine.track.run_spec`: the folder, its lock, resume, the summary)
with this module's ``execute`` (:func:`execute_on_rig`), one run after another. Where a
simulated run is computed chunk by chunk, a rig run is *paced* (:mod:`hystctl.rig.paced`)::

    build the parts (the run engine's)  ->  take the port's lock  ->  open the link
      ->  hello (y(0))  ->  [pre-roll, paced, preroll.csv]  ->  the run, paced, data.csv
      ->  safe values  ->  every row on disk  ->  meta.json: status, reason, timing, score

The folder is the simulated run's (``data.csv`` with the same columns, plus ``rtt``, the
reply's round trip [s]; ``t`` is *measured*: the cycle's start since the first deadline), and
``meta.json`` adds ``timing`` (lateness and round trip median / p99 / max, every overrun, the
scheduling, the load average), ``safe`` (whether the safe values were sent and acknowledged)
and ``rig`` (the port). The score is taken on the nominal grid ``k Ts`` the reference was
sampled on.

Statuses: COMPLETED; FAILED with the fault's reason (:mod:`hystctl.rig.faults`); INTERRUPTED
("interrupted (Ctrl-C)", ...) after which :class:`hystctl.interrupts.Interrupted` (with the
signal: exit 128 + signal) is raised so that
the runner stops. :func:`preflight` opens every rig of a spec once before anything runs, so
that a missing port, a device that does not answer, a broken hello or a port another run
holds is one message with exit code 2 and no run folder.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.engine.learn import one_period, starting_table
from hystctl.engine.preroll import preroll_reference
from hystctl.engine.run import base_meta, build_controller, build_signals, summary_row
from hystctl.engine.score import tracking
from hystctl.engine.track import execute_run, run_spec
from hystctl.errors import HystctlError, SpecError
from hystctl.interrupts import Interrupted
from hystctl.rig.faults import RigError
from hystctl.spec import builders
from hystctl.spec.hardware import check_rig_spec
from hystctl.spec.load import load_spec

__all__ = ["RigOutcome", "is_hardware", "hardware_runs", "preflight", "run_on_rig",
           "execute_on_rig", "run_rig_spec"]


@dataclass
class RigOutcome:
    """How a rig run ended (the runner makes its summary row of it).

    Attributes
    ----------
    status : {"COMPLETED", "FAILED", "INTERRUPTED"}
    error : str or None
        The reason, for FAILED and INTERRUPTED.
    samples : int
        Rows of data.csv on disk.
    score : dict or None
        The metrics (as a simulated run's), when a controller tracked a reference.
    """

    status: str
    error: str | None
    samples: int
    score: dict | None = None


def is_hardware(run) -> bool:
    """Whether a run's plant is a real device (its class says ``hardware = True``)."""
    try:
        cls = builders.plant_class(run.spec.plant, search=run.folder)
    except HystctlError:
        return False  # the spec's own checks report it
    return bool(getattr(cls, "hardware", False))


def hardware_runs(runs) -> bool:
    """Whether any run of a spec drives a real device (then every run is serial)."""
    return any(is_hardware(r) for r in runs)


def run_rig_spec(spec_path, out_dir, *, force: bool = False, resume: bool = False,
                 on_progress=None, on_note=None, loaded=None):
    """``hystctl track`` of a spec that drives a real rig (module docstring).

    The rig's checks and :func:`preflight` come first: a spec a rig cannot run, a missing
    port, a silent device or a port in use is one message, exit code 2, before any run folder
    exists. Then :func:`hystctl.engine.track.run_spec` with :func:`execute_on_rig`: the same
    folder rules as a simulated spec, the runs one after another.

    Returns
    -------
    pandas.DataFrame
        The summary (:func:`hystctl.engine.track.run_spec`).
    """
    loaded = loaded if loaded is not None else load_spec(spec_path)
    check_rig_spec(loaded)
    preflight(loaded)
    return run_spec(spec_path, out_dir, jobs=1, on_progress=on_progress, force=force,
                    resume=resume, on_note=on_note, loaded=loaded, execute=execute_on_rig)


def execute_on_rig(run, out_dir, model=None, *, on_chunk=None) -> dict[str, Any]:
    """One run on its rig into ``out_dir/<run_id>/``; its summary row. A stop request
    re-raises :class:`KeyboardInterrupt` after the run is marked INTERRUPTED (as a simulated
    run)."""
    folder = Path(out_dir) / run.run_id
    if not is_hardware(run):  # a spec mixing a twin's runs with a rig's: the twin simulated
        return execute_run(run, out_dir, model, on_chunk=on_chunk)
    meta = base_meta(run)
    if model is not None:
        meta["model"] = model.to_dict()
    out = run_on_rig(run, folder, meta, model, on_chunk=on_chunk)
    return summary_row(run, out.status, score=out.score, n=out.samples, error=out.error)


def _rig_of(run, where: str = "plant"):
    from hystctl.plants.rig import RigPlant

    s = run.spec
    plant = builders.build_plant(s.plant, where=where, search=run.folder)
    if not isinstance(plant, RigPlant):
        raise RigError(f"{where}: plant {type(plant).__name__} declares hardware = True but is "
                       "not a hystctl.plants.rig.RigPlant (docs/rig_protocol.md)")
    try:
        return plant.with_limits(s.limits)
    except HystctlError as exc:
        raise RigError(f"{where}: {exc.message}") from None


def _command() -> str:
    import shlex
    import sys

    return shlex.join(["hystctl", *sys.argv[1:]]) if sys.argv else "hystctl"


def preflight(loaded) -> None:
    """Open every rig of a spec, say hello, close: before anything runs.

    Raises
    ------
    RigError
        (exit code 2) A port that does not exist or cannot be opened, one another run holds
        (the message names it), a device that never answers, or a hello that is not valid.
    """
    from hystctl.rig.link import open_link
    from hystctl.rig.paced import PacedLoop
    from hystctl.rig.portlock import port_lock
    from hystctl.rundir.locks import LockError

    seen: set[tuple[str, float]] = set()
    for run in loaded.runs:
        if not is_hardware(run):
            continue
        where = loaded.where("plant", "params", "url")
        plant = _rig_of(run, where)
        key = (plant.url, run.spec.dt)
        if key in seen:
            continue
        seen.add(key)
        lock = port_lock(plant.url, _command())
        try:
            lock.acquire()
        except LockError as exc:
            raise RigError(f"{where}: plant.params.url: {plant.url}: another run uses this "
                           f"rig: {exc.message}") from None
        try:
            try:
                link = open_link(plant.url, baudrate=plant.params.baudrate)
            except OSError as exc:
                raise RigError(f"{where}: plant.params.url: cannot open {plant.url}: {exc}; "
                               "check the cable and the port name (ls /dev/tty*), or start "
                               "the emulator (hystctl emulate)") from None
            try:
                PacedLoop(link, plant, None, run.spec.dt, seed=run.seed).hello()
            except RigError as exc:
                raise RigError(f"{where}: {exc.message.removeprefix('plant.params.url: ')}") \
                    from None
            finally:
                link.close()
        finally:
            lock.release()


def _columns(plant, controller) -> tuple[str, ...]:
    refs = tuple(controller.references) if controller is not None else ()
    names = ["t"]
    names += ["r"] if len(refs) == 1 else [f"r_{n}" for n in refs]
    return (*names, *plant.input_names, *plant.output_names, "rtt")


def run_on_rig(run, folder: Path, meta: dict[str, Any], model=None, *,
               on_chunk=None) -> RigOutcome:
    """Run ``run`` on its rig into ``folder`` (module docstring).

    Parameters
    ----------
    run : hystctl.spec.schema.RunSpec
    folder : Path
        The run's folder (created).
    meta : dict
        Its ``meta.json`` so far (the runner's base: experiment, run, seed, spec, versions,
        started, status RUNNING).
    model : HysteresisModel, optional
        The controller's model.
    on_chunk : callable, optional
        ``on_chunk(samples_done, samples_total)`` as rows reach the disk (from the writer
        thread).

    Returns
    -------
    RigOutcome

    Raises
    ------
    KeyboardInterrupt
        After an INTERRUPTED run is on disk (a stop request: Ctrl-C, SIGTERM, SIGHUP).
    """
    from hystctl.rundir.folder import finish_meta, write_meta

    folder = Path(folder)
    t_start = time.perf_counter()
    s = run.spec
    state: dict[str, Any] = {"writer": None, "rows": 0}

    def finish(status: str, reason: str | None) -> RigOutcome:
        rows = state["rows"]
        finish_meta(folder, meta, status, reason=reason, samples=rows,
                    duration_s=time.perf_counter() - t_start)
        return RigOutcome(status, reason, rows, state.get("score"))

    folder.mkdir(parents=True, exist_ok=True)
    write_meta(folder, meta)
    try:
        plant = _rig_of(run)
        parts = _parts(run, plant, model)
    except HystctlError as exc:
        return finish("FAILED", exc.message)
    meta["plant"] = plant.to_dict()
    if parts.controller is not None:
        meta["controller"] = parts.controller.to_dict()
    meta["dt"] = s.dt
    meta["rig"] = {"url": plant.url}
    return _paced_run(run, plant, parts, folder, meta, finish, state, on_chunk)


@dataclass
class _Parts:
    t: np.ndarray
    r: np.ndarray | None
    exo: np.ndarray
    controller: Any


def _parts(run, plant, model) -> _Parts:
    """The run's signals and controller, in plant units: the run engine's
    (:func:`hystctl.engine.run.build_signals`, :func:`~hystctl.engine.run.build_controller`),
    the inputs as the frame's columns (every input at rest where no signal drives it)."""
    s = run.spec
    sig = build_signals(run, plant)
    n = sig.t.size
    names = plant.input_names
    exo = np.tile(plant.rest_input(), (n, 1))
    for name, values in sig.exo.items():
        exo[:, names.index(name)] = values
    controller = build_controller(run, model, plant)
    if controller is not None and getattr(controller, "learns", False):
        # a table controller (ilc, hammerstein_ff) replays its table on a rig: the table
        # file, or the one its model gives (hystctl.spec.hardware refuses iterations > 0)
        starting_table(controller, one_period(sig.r, s.frequency, s.dt), s.dt, run.folder)
    return _Parts(sig.t, sig.r, exo, controller)


def _paced_run(run, plant, parts, folder, meta, finish, state, on_chunk) -> RigOutcome:
    from hystctl.rig.link import open_link
    from hystctl.rig.paced import PacedLoop, Stop
    from hystctl.rig.portlock import port_lock
    from hystctl.rig.recorder import Recorder
    from hystctl.rundir.folder import write_meta
    from hystctl.rundir.locks import LockError

    s = run.spec
    controller = parts.controller
    n = parts.t.size
    lock = port_lock(plant.url, _command())
    try:
        lock.acquire()
    except LockError as exc:
        return finish("FAILED", f"plant.params.url: {plant.url}: another run uses this rig: "
                                f"{exc.message}")
    link = None
    loop = None
    recorders: list = []
    stop = Stop()
    old = stop.install()
    status, reason = "FAILED", None
    interrupted = False
    try:
        try:
            link = open_link(plant.url, baudrate=plant.params.baudrate)
        except OSError as exc:
            return finish("FAILED", f"plant.params.url: cannot open {plant.url}: {exc}")
        loop = PacedLoop(link, plant, controller, s.dt, seed=run.seed)
        loop.warm_up()
        meta["loop"] = loop.path
        write_meta(folder, meta)
        try:
            y0 = loop.hello()
        except RigError as exc:
            loop.send_safe()
            return finish("FAILED", exc.message)
        columns = _columns(plant, controller)
        tracked = controller.references[0] if controller is not None else None
        nb = loop.batch
        block = max(nb, int(round(min(s.chunk, 1.0) / s.dt)) // nb * nb)
        n_ref = len(controller.references) if controller is not None else 0
        ref = (parts.r.reshape(-1, 1) if parts.r is not None else np.zeros((n, max(n_ref, 1))))
        phases = []
        if s.preroll is not None and controller is not None and (s.preroll.ramp or
                                                                  s.preroll.hold):
            # the simulated pre-roll's shape, from where the rig really is: its measured y(0)
            rest = float(y0[plant.output_names.index(controller.references[0])])
            try:
                pre = preroll_reference(plant, parts.r, s.dt, ramp=s.preroll.ramp,
                                        hold=s.preroll.hold, rest=rest, join=s.preroll.join)
            except SpecError as exc:  # join: slope from where the rig is (nothing sent yet)
                loop.send_safe()
                return finish("FAILED", f"{exc.message} (the rig's measured y(0) = {rest:.6g})")
            pre_exo = np.tile(parts.exo[0], (pre.size, 1))
            rec = Recorder(folder / "preroll.csv", columns, pre.size, block_rows=block,
                           plant=plant)
            recorders.append(rec)
            phases.append(("preroll", pre.reshape(-1, 1), pre_exo, pre.size, rec))
            meta["preroll"] = {"ramp_s": float(s.preroll.ramp), "hold_s": float(s.preroll.hold),
                               "join": s.preroll.join,
                               "samples": int(pre.size), "reference_start": float(parts.r[0]),
                               "output_at_start": float(y0[0]), "file": "preroll.csv"}

        def progress(rows: int) -> None:
            if on_chunk is not None:
                on_chunk(rows, n)

        main = Recorder(folder / "data.csv", columns, n, block_rows=block, plant=plant,
                        tracked=tracked, on_rows=progress)
        recorders.append(main)
        state["writer"] = main
        phases.append(("run", ref, parts.exo, n, main))
        fault = None
        for i, (name, ref_p, exo_p, n_p, rec) in enumerate(phases):
            # a controller with preview sees the run's first references after the pre-roll's
            # last, as in the simulated pre-roll (hystctl.engine.preroll.preroll)
            ahead = phases[i + 1][1] if i + 1 < len(phases) else None
            res = loop.run(ref_p, exo_p, n_p, rec, stop, ahead=ahead)
            if name == "preroll":
                meta["preroll"]["samples_done"] = res.samples
            if res.fault is not None:
                fault = res.fault
                break
            if res.stopped:
                break
        loop.send_safe()  # the end of every run: the actuator at its safe values
        if fault is not None:
            status, reason = "FAILED", fault.reason
        elif stop.signum is not None:
            status, reason, interrupted = "INTERRUPTED", stop.reason, True
        else:
            status = "COMPLETED"
    except KeyboardInterrupt:  # a second stop request: at once (the safe values are out)
        if loop is not None:
            loop.send_safe()
        status, reason, interrupted = "INTERRUPTED", stop.reason, True
    except Exception as exc:  # noqa: BLE001 - a rig run records every failure
        if loop is not None:
            loop.send_safe()
        reason = exc.message if isinstance(exc, HystctlError) else \
            f"{type(exc).__name__}: {exc}"
        status = "FAILED"
    finally:
        stop.closing = True
        try:
            closing = _close_recorders(recorders)
            if closing and status == "COMPLETED":
                status, reason = "FAILED", closing
            elif closing:
                reason = f"{reason}; {closing}"
            if loop is not None:
                loop.stop_watchdog()
            if link is not None:
                link.close()
            lock.release()
            if recorders and state["writer"] is not None:
                state["rows"] = state["writer"].rows
        finally:
            Stop.restore(old)
    if loop is not None:
        meta["timing"] = loop.timing()
        meta["timing"]["samples_planned"] = n
        meta["timing"]["samples_recorded"] = state["rows"]
        meta["timing"]["lost_samples"] = n - state["rows"]
        meta["safe"] = {"values": plant.safe.tolist(), "sent": loop.safe_sent,
                        "acknowledged": loop.safe_acked, "error": loop.safe_error}
        if not loop.safe_sent and status != "COMPLETED":
            reason = (f"{reason}; the safe values could not be sent ({loop.safe_error}): the "
                      "device's own watchdog must bring it to rest")
    if status == "COMPLETED" and controller is not None:
        try:
            # scored as a simulated run (hystctl.engine.score.tracking), on the nominal grid
            # k Ts the reference was sampled on
            t = np.arange(parts.t.size) * s.dt
            state["score"], meta["score"] = tracking(t, parts.r, state["writer"].tracked, s)
        except HystctlError as exc:
            status, reason = "FAILED", f"scoring: {exc.message}"
    out = finish(status, reason)
    if interrupted:  # as a simulated run: the command exits with 128 + the signal
        raise Interrupted(stop.signum if stop.signum is not None else signal.SIGINT, stop.reason)
    return out


def _close_recorders(recorders) -> str | None:
    """Close every recorder (each writes what it has); the first error's message."""
    first = None
    for rec in recorders:
        try:
            rec.close(getattr(rec, "done", None))
        except HystctlError as exc:
            first = first or exc.message
    return first
