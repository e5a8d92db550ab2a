"""Run an experiment spec: identify (if asked), then every run, in parallel, into a run folder.

:func:`run_spec` is what ``hystctl track SPEC`` and the report call (the parts are built by
:mod:`hystctl.builders`, the loop is :mod:`hystctl.loop`; progress goes to a callback, the
CLI draws the bar)::

    load_spec  ->  identify stage (once, in this process)  ->  runs (joblib, processes)
               ->  DIR/summary.csv (+ one folder per run, see :mod:`hystctl.runs`)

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
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hystctl import builders
from hystctl.errors import HystctlError, InputError, RunError, SpecError

__all__ = [
    "run_spec",
    "identify_spec",
    "identify_model",
    "execute_run",
    "preroll",
    "failed_runs",
    "raise_on_failures",
    "data_columns",
]

#: ``on_progress(samples, total, label)``: ``samples`` newly simulated of ``total`` in all
Progress = Callable[[int, int, str], None]


# -- the identification stage ----------------------------------------------------------------
def _excite(plant, stage, dt: float, seed: int):
    """Drive the plant open loop with the stage's excitation; ``(t, u, y)`` in s and the
    first input's and output's units (kV, mm for the DEA twin)."""
    from hystctl.spec import excitation_duration

    if stage.excitation.needs_duration and stage.duration is None:
        raise SpecError(f"model.duration: a {stage.excitation.kind} excitation needs duration: "
                        "[s]")
    t, u = builders.build_signal(stage.excitation, excitation_duration(stage), dt)
    y, _ = plant.respond(u, dt, seed=seed)
    if y.ndim > 1:
        y = y[:, 0]
    return t, u, y


def identify_model(loaded, *, plant=None, out: Path | None = None):
    """Run a spec's ``identify`` stage: excite the plant, fit, optionally write files.

    Parameters
    ----------
    loaded : hystctl.spec.LoadedSpec
    plant : Plant, optional
        Default: the spec's plant.
    out : Path, optional
        Folder for ``model.yaml`` and ``data.csv`` (the excitation and the response).

    Returns
    -------
    FitResult
        ``.model_`` is the identified model (inverse direction for the DEA's DIHC: normalized
        displacement -> normalized voltage, as Table I).
    """
    from hystctl.identify import fit
    from hystctl.metrics import cycle_window
    from hystctl.modelfile import save_model
    from hystctl.models import Signal
    from hystctl.spec import derive_seed

    spec = loaded.spec
    stage = spec.model
    if stage is not None and stage.kind == "identify_crpi":  # the piezo paper's (issue 9)
        from hystctl.identification import identify_crpi

        return identify_crpi(loaded, plant=plant, out=out)
    if stage is None or stage.kind != "identify":
        raise SpecError(
            f"{loaded.where('model')}: model: this spec has no identification stage "
            "(model: {kind: identify, excitation: ..., fit: ...})"
        )
    if plant is None:
        plant = builders.build_plant(spec.plant, where=loaded.where("plant"), limits=spec.limits,
                                     search=loaded.path.resolve().parent)
    seed = derive_seed(spec.seed, 0)
    t, u, y = _excite(plant, stage, spec.dt, seed)
    norm = plant.normalization
    if norm is None:
        raise SpecError(f"{loaded.where('model')}: model: identification in the paper's "
                        f"normalized units needs a plant with a normalization; {plant.kind} "
                        "has none")
    u_n, y_n = norm.u_to_n(u), norm.y_to_n(y)
    mask = np.ones(t.size, dtype=bool)
    region = {"kind": "all", "t_start_s": float(t[0]), "t_end_s": float(t[-1] + spec.dt)}
    if stage.cycles is not None:
        f = stage.excitation.frequency_hz
        try:
            mask = cycle_window(t, f, stage.cycles)
        except HystctlError as exc:
            raise SpecError(f"{loaded.where('model', 'cycles')}: model.cycles: {exc.message}") \
                from None
        region = {"kind": "cycles", "cycles": stage.cycles}
    elif stage.region == "stable":
        mask, region = _stable_mask(loaded, stage, t, y_n, spec.dt)
    region["samples_used"] = int(mask.sum())
    fs = stage.fit
    v_sig = Signal("V", "normalized voltage")
    d_sig = Signal("y", "normalized displacement")
    # DIHC (DEA Fig. 7): the inverse model maps displacement to voltage, so fit y_n -> V_n
    uin, uout = (y_n, u_n) if fs.direction == "inverse" else (u_n, y_n)
    sin, sout = (d_sig, v_sig) if fs.direction == "inverse" else (v_sig, d_sig)
    # a contiguous window after a transition is fitted with that transition as warm-up: the
    # model runs over it (its operators carry the true history), nothing there is fitted
    idx = np.flatnonzero(mask)
    contiguous = idx.size > 0 and idx[-1] - idx[0] + 1 == idx.size
    warm = int(idx[0]) if contiguous and fs.method == "lsq" else 0
    sel = slice(0, int(idx[-1]) + 1) if warm else mask
    if warm:
        region["warmup_samples"] = warm
        region.pop("note", None)
    try:
        result = fit(
            fs.kind, uin[sel], uout[sel], thresholds=fs.thresholds, n_operators=fs.n_operators,
            method=fs.method, constraint=fs.constraint, dt=spec.dt, seed=seed,
            n_starts=fs.n_starts, max_iter=fs.max_iter, input=sin, output=sout,
            direction=fs.direction, warmup=warm,
        )
    except HystctlError as exc:
        raise SpecError(f"{loaded.where('model', 'fit')}: model.fit: {exc.message}") from None
    if out is not None:
        from hystctl.runs import DataWriter

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        block = {**result.to_dict(), "region": region}
        save_model(result.model_, out / "model.yaml", fit=block)
        from hystctl.runs import write_json_atomic

        write_json_atomic(out / "fit.json", block)
        with DataWriter(out / "data.csv", ("t", "u", "y", "u_n", "y_n", "used")) as w:
            w.append({"t": t, "u": u, "y": y, "u_n": u_n, "y_n": y_n, "used": mask})
    return result


def _stable_mask(loaded, stage, t, y, dt):
    """The samples of the stable region of a repeated excitation (DEA Sec. II.C, Fig. 5B).

    Returns the mask and a description for ``fit.json``: the repetition period, the drift of
    every repetition against the one before (:func:`hystctl.metrics.stable_region`), the first
    stable repetition and the time window used.
    """
    from hystctl.metrics import stable_region

    period_s = stage.excitation.period_s
    where = loaded.where("model", "region")
    if period_s is None:
        raise SpecError(f"{where}: model.region: stable needs a repeating excitation (a "
                        f"staircase with repeats, a sine); {stage.excitation.kind} does not repeat")
    period = int(round(period_s / dt))
    sr = stable_region(y, period, drift_tol=stage.drift_tol)
    if sr["repetitions"] < 2:
        raise SpecError(f"{where}: model.region: stable needs at least two repetitions of the "
                        f"excitation to compare (got {sr['repetitions']}); add repeats: 3")
    if sr["first_stable"] is None:
        drifts = ", ".join(f"{d:.2e}" for d in sr["drift"][1:])
        raise SpecError(f"{where}: model.region: the response still drifts at the last "
                        f"repetition (drifts {drifts} of the range; tolerance "
                        f"{stage.drift_tol:g}); add repeats or raise drift_tol")
    start = sr["first_stable"] * period
    stop = sr["repetitions"] * period
    mask = np.zeros(t.size, dtype=bool)
    mask[start:stop] = True
    return mask, {
        "kind": "stable",
        "period_s": float(period_s),
        "repetitions": sr["repetitions"],
        "first_stable": sr["first_stable"],
        "drift": [None if not np.isfinite(d) else float(d) for d in sr["drift"]],
        "rms_change": [None if not np.isfinite(d) else float(d) for d in sr["rms_change"]],
        "drift_tol": float(stage.drift_tol),
        "t_start_s": float(t[start]),
        "t_end_s": float(t[stop - 1] + dt),
        "note": "fitted on the stable samples alone, the model's operators starting from zero "
                "at the first of them (the identification method takes no warm-up)",
    }


def identify_spec(spec_path: str | Path, out: str | Path | None = None):
    """``hystctl identify SPEC``: excite the plant as the spec says and identify the model.

    Parameters
    ----------
    spec_path : str or Path
        A spec with ``model: {kind: identify, ...}``.
    out : str or Path, optional
        Output folder (default ``runs/<spec stem>/identify``): ``model.yaml`` (with the fit's
        errors in its ``fit:`` block), ``fit.json`` (the same block) and ``data.csv``
        (t [s], u [kV], y [mm], u_n, y_n normalized, used: 1 where the fit used the sample).

    Returns
    -------
    FitResult
    """
    from hystctl.spec import load_spec

    loaded = load_spec(spec_path, check=False)
    out = Path(out) if out is not None else Path("runs") / Path(spec_path).stem / "identify"
    return identify_model(loaded, out=out)


# -- one run ---------------------------------------------------------------------------------
def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _simulate_chunk(plant, controller, r, dt, seed, state, *, exo=None):
    """One chunk of the closed loop (:func:`hystctl.loop.simulate`, state carried); ``exo``:
    the chunk of the signals of the inputs the controller does not command."""
    from hystctl.loop import simulate

    return simulate(plant, controller, r, dt, seed=seed, state=state, exo=exo)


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


def _base_meta(run, out_dir: Path) -> dict[str, Any]:
    from hystctl.runs import versions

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


def execute_run(run, out_dir: str | Path, model=None, *, on_chunk: Callable | None = None):
    """Simulate one run into ``out_dir/<run_id>/`` and return its summary row.

    ``meta.json`` goes RUNNING -> COMPLETED, or FAILED (any exception: the row says so and the
    error is returned, not raised, so the other runs complete), or INTERRUPTED (Ctrl-C: the
    KeyboardInterrupt is re-raised). ``data.csv`` is flushed after every chunk.

    Parameters
    ----------
    run : hystctl.spec.RunSpec
    out_dir : Path
        The experiment's run folder.
    model : HysteresisModel, optional
        The controller's model (identified, from a file, or inline).
    on_chunk : callable, optional
        ``on_chunk(samples_done, samples_total)`` after each chunk (progress bars).

    Returns
    -------
    dict
        The run's summary row (:data:`hystctl.runs.SUMMARY_COLUMNS`).
    """
    from hystctl.runs import DataWriter, write_meta

    folder = Path(out_dir) / run.run_id
    if _on_hardware(run):
        return _execute_on_rig(run, folder, _base_meta(run, out_dir), model, on_chunk)
    folder.mkdir(parents=True, exist_ok=True)
    meta = _base_meta(run, out_dir)
    if model is not None:
        meta["model"] = model.to_dict()
    t_start = time.perf_counter()
    write_meta(folder, meta)
    s = run.spec
    writer = None
    n_done = 0

    def finish(status: str, error: str | None = None) -> None:
        meta.update(status=status, ended=_now(), samples=n_done, error=error,
                    duration_s=round(time.perf_counter() - t_start, 6))
        write_meta(folder, meta)

    try:
        plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
        meta["plant"] = plant.to_dict()
        t, v = builders.build_signal(s.signal, s.run_duration, s.dt)
        n = t.size
        step = max(1, int(round(s.chunk / s.dt)))
        state = None
        controller = None
        if s.drive is not None:
            exo = builders.to_plant_units(plant, v, s.drive.units, use="drive")
        else:
            r = builders.to_plant_units(plant, v, s.reference.units or _default_units(plant))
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
        if s.preroll is not None and controller is not None:
            state, meta["preroll"] = _preroll(plant, controller, s, r, exo_all, run.seed)
        writer = DataWriter(folder / "data.csv", data_columns(plant, controller))
        # the output the controller tracks (scored against its reference)
        tracked = controller.references[0] if controller is not None else plant.output_names[0]
        ys = np.empty(n)
        for a in range(0, n, step):
            b = min(n, a + step)
            try:
                exo_ab = {name: v[a:b] for name, v in exo_all.items()}
                if controller is None:
                    res, state = _respond_chunk(plant, exo_ab, s.dt, run.seed, state)
                elif exo_ab:
                    res, state = _simulate_chunk(plant, controller, r[a:b], s.dt, run.seed,
                                                 state, exo=exo_ab)
                else:
                    res, state = _simulate_chunk(plant, controller, r[a:b], s.dt, run.seed,
                                                 state)
            except PartialRun as partial:
                # the samples before the failure are recorded, then the run fails
                writer.append(partial.result.columns())
                n_done = a + len(partial.result)
                raise
            writer.append(res.columns())
            ys[a:b] = res.outputs[tracked]
            n_done = b
            if on_chunk:
                on_chunk(n_done, n)
        score = None
        if controller is not None:
            from hystctl.metrics import Settling
            from hystctl.metrics import score as score_fn

            score = score_fn(t, r, ys, frequency=s.frequency, cycles=s.score.cycles,
                             settle=Settling(**s.score.settle.model_dump()))
            f = s.frequency
            score["t0"] = float(t[0] + score["cycles"][0] / f)
            score["t1"] = float(t[0] + (score["cycles"][-1] + 1) / f)
            meta["score"] = {k: score[k] for k in (
                "e_rms_pct", "e_m_pct", "max_abs", "min_abs", "mean_abs", "window",
                "n_samples", "steady", "settled_cycle", "band_pp", "drift_pp")}
        writer.close()
        finish("COMPLETED")
        return _row(run, "COMPLETED", score=score, n=n_done)
    except KeyboardInterrupt:
        if writer is not None:
            writer.close()
        finish("INTERRUPTED", "interrupted (Ctrl-C)")
        raise
    except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the others go on
        if writer is not None:
            writer.close()
        msg = exc.message if isinstance(exc, HystctlError) else f"{type(exc).__name__}: {exc}"
        finish("FAILED", msg)
        return _row(run, "FAILED", n=n_done, error=msg)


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
    """Bring the plant to ``r[0]`` before a run (:class:`hystctl.spec.PrerollSpec`).

    Returns the :class:`hystctl.loop.LoopState` at the end of the pre-roll, restarted at
    sample 0 with the run's own seed (the recorded run sees exactly the noise it would see
    without a pre-roll), and a description for ``meta.json``.
    """
    from hystctl.loop import LoopState, simulate
    from hystctl.spec import derive_seed

    exo_all = dict(exo or {})
    n_ramp = int(round(ramp / dt))
    n_hold = int(round(hold / dt))
    if n_ramp + n_hold == 0:
        return None, {"ramp_s": 0.0, "hold_s": 0.0, "samples": 0}
    rest = float(np.asarray(plant.output(plant.initial_state(),
                                         np.zeros(max(plant.n_noise, 1))))[0])
    r0 = float(r[0])
    k = np.arange(n_ramp)
    rise = rest + (r0 - rest) * 0.5 * (1.0 - np.cos(np.pi * k / max(n_ramp, 1)))
    pre = np.concatenate([rise, np.full(n_hold, r0)])
    exo = {name: np.full(pre.size, float(v[0])) for name, v in exo_all.items()}
    pre_seed = derive_seed(seed, 2)
    res, st = simulate(plant, controller, pre, dt, seed=pre_seed, state=None, exo=exo or None)
    y_end = float(res.outputs[controller.references[0]][-1])
    info = {"ramp_s": float(ramp), "hold_s": float(hold),
            "samples": int(pre.size), "seed": int(pre_seed), "reference_start": r0,
            "output_at_end": y_end, "error_at_end": r0 - y_end}
    return LoopState(st.plant, st.controller, 0, int(seed), st.u_last), info


def _default_units(plant) -> str | None:
    """A reference's units when the spec gives none: normalized for a normalized plant."""
    return "normalized" if plant.normalization is not None else None


def _execute_in_worker(run, out_dir, model):
    """:func:`execute_run` in a worker process.

    Ctrl-C belongs to the parent: it stops the pool (joblib kills the workers) and marks the
    unfinished runs INTERRUPTED; a worker that took SIGINT itself would print a traceback.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return execute_run(run, out_dir, model)


# -- a whole spec ----------------------------------------------------------------------------
def _resolve_model(loaded, out_dir: Path):
    """The model shared by the runs: identified now (files under out/identify), or loaded."""
    spec = loaded.spec
    if spec.model is None:
        return None
    if spec.model.kind in ("identify", "identify_crpi"):
        return identify_model(loaded, out=out_dir / "identify").model_
    return builders.build_model(spec.model, loaded.path, loaded.doc)


def _check_identified(loaded, model) -> None:
    """The spec checks an identified model can only get after identification (exit 2)."""
    from hystctl.spec import check_model_for_reference

    for run in loaded.runs:
        s = run.spec
        if s.reference is None or not builders.uses_model(
                builders.controller_class(s.controller, search=run.folder)):
            continue
        plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
        if plant.normalization is None:
            continue
        _, v = builders.build_signal(s.signal, s.run_duration, s.dt)
        r = builders.to_plant_units(plant, v, s.reference.units or _default_units(plant))
        check_model_for_reference(model, plant, plant.normalization.y_to_n(r),
                                  builders.plant_limits(plant), where=loaded.where("model"),
                                  run_id=run.run_id)


def failed_runs(summary) -> list[str]:
    """Run ids whose status is not COMPLETED in a summary DataFrame."""
    return [str(r) for r, s in zip(summary["run"], summary["status"], strict=True)
            if s != "COMPLETED"]


def _summary_frame(rows):
    import pandas as pd

    from hystctl.runs import SUMMARY_COLUMNS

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
):
    """Run every run of a spec and write the run folder.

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

    Returns
    -------
    pandas.DataFrame
        The summary, one row per run in :func:`hystctl.spec.expand`'s order. Runs that failed
        have status FAILED (see :func:`failed_runs`); the others completed.

    Raises
    ------
    SpecError
        Bad spec, or an identified model that cannot serve the references (exit code 2).
    KeyboardInterrupt
        After marking unfinished runs INTERRUPTED and writing the summary.
    """
    from hystctl.runs import read_meta, write_summary
    from hystctl.spec import load_spec

    loaded = load_spec(spec_path)
    out_dir = Path(out_dir)
    hardware = _rigs_checked(loaded)  # real rigs: checked now, before anything runs
    out_dir.mkdir(parents=True, exist_ok=True)
    model = _resolve_model(loaded, out_dir)
    if model is not None and loaded.spec.model.kind == "identify":
        _check_identified(loaded, model)
    runs = loaded.runs
    n_jobs = 1 if hardware else _n_jobs(jobs, len(runs))  # a rig: never parallel workers
    rows: dict[int, dict] = {}
    sizes = {r.index: _n_samples(r) for r in runs}
    total = sum(sizes.values())
    bar = _Tally(on_progress, total) if on_progress is not None else None
    try:
        if n_jobs == 1:
            for run in runs:
                done = {"n": 0}

                def tick(n: int, total: int, _done=done, _run=run) -> None:
                    # samples of this run since the last chunk
                    bar.advance(n - _done["n"], _run.run_id)
                    _done["n"] = n

                rows[run.index] = execute_run(run, out_dir, model, on_chunk=tick if bar else None)
                if bar:
                    bar.advance(sizes[run.index] - done["n"], run.run_id)
        else:
            from joblib import Parallel, delayed

            par = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator")
            for row in par(delayed(_execute_in_worker)(r, out_dir, model) for r in runs):
                rows[row["index"]] = row
                if bar:
                    bar.advance(sizes[row["index"]], row["run"])
    except KeyboardInterrupt:
        for run in runs:
            if run.index in rows:
                continue
            folder = out_dir / run.run_id
            status = "PENDING"
            if folder.is_dir():
                from hystctl.runs import write_meta

                # a run a killed worker had started: say so (its data.csv is kept as it is)
                meta = read_meta(folder) if (folder / "meta.json").exists() else \
                    {**_base_meta(run, out_dir), "started": None}
                status = meta["status"]
                if status == "RUNNING":
                    meta.update(status="INTERRUPTED", ended=_now(), error="interrupted (Ctrl-C)")
                    write_meta(folder, meta)
                    status = "INTERRUPTED"
            rows[run.index] = _row(run, status, error="interrupted (Ctrl-C)"
                                   if status != "COMPLETED" else None)
        write_summary(out_dir / "summary.csv", list(rows.values()))
        raise
    write_summary(out_dir / "summary.csv", list(rows.values()))
    return _summary_frame(rows.values())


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
