"""A measured response taken back from a rig, aligned with its command, scored as a run.

The rig played a run's exported waveform (:mod:`hystctl.playback.export`) and a scope or DAQ
recorded
the response, and usually the applied input too, starting some time before the trigger.
:func:`import_response` reads that record (:func:`hystctl.files.recording.read_recording`: CSV/TSV,
decimal commas, ``.mat``; a time column or a sample rate), finds its lag behind the command by
cross-correlation (:func:`hystctl.playback.align.find_lag`), cuts out the samples of the run and
scores
them exactly as ``hystctl track`` scores a run (:mod:`hystctl.engine.score`): a tracking run
against its reference over ``score.cycles``, an open-loop run that names a model by the
model's prediction. It writes a run folder like ``track``'s::

    OUT/summary.csv          one row (the run's id), the columns of hystctl.rundir.folder
    OUT/<run-id>/data.csv    t, r, the command, the measured output (and input) at the run's
                             samples
    OUT/<run-id>/meta.json   the run's spec and score, the record (file, SHA-256, columns),
                             the lag in samples and seconds and its correlation

What is aligned on what
-----------------------
With the recorded input (``input=``) the lag is that of the recorded input behind the played
command (pre-roll included): the instruments' offset alone. Without it, the measured output is
aligned with the output the twin simulated in the run (what the rig should have done), so any
dynamics the twin lacks shift the lag too; ``meta.json`` says which. The record may be sampled
faster than the run (a whole multiple: the export's ``--export-rate``); the run's samples are
then every ``m``-th point after the lag (the value at the start of each run sample, where the
twin measures it).

Everything is checked before anything is written; a problem is one message naming the file,
the column or the option (exit code 2), and nothing is written.
"""

from __future__ import annotations

import math
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from hystctl.errors import DataError, HystctlError, InputError

__all__ = ["import_response", "Imported"]

#: relative difference accepted between the run's sample time and a whole multiple of the
#: record's (time columns are often written with a few digits)
RATE_TOL = 1e-4


class Imported(dict):
    """The summary row of an imported run, with ``.meta`` (its meta.json) and ``.folder``."""

    meta: dict
    folder: Path


def _points_per_sample(dt_run: float, dt_rec: float, src: str, option: str) -> int:
    m = dt_run / dt_rec
    k = round(m)
    if k < 1 or abs(m - k) > RATE_TOL * k:
        raise InputError(
            f"{option}: {src} is sampled every {dt_rec:.9g} s; the run's sample time "
            f"{dt_run:g} s must be a whole multiple of it (the rig's rate, as exported)")
    return int(k)


def _check_out(out: Path, run_folder: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} is a file; give a folder")
    if out.resolve() in (run_folder.resolve(), run_folder.resolve().parent):
        raise InputError(f"--out: {out} is the run's own folder (or its experiment's); give a "
                         "new folder for the imported run")
    if out.is_dir() and any(out.iterdir()):
        raise InputError(f"--out: {out} is not empty; give a new folder for the imported run")
    if not out.parent.is_dir():
        raise InputError(f"--out: folder {str(out.parent)!r} of {out} does not exist")


def import_response(run_folder: str | Path, data: str | Path, *, output: str | int,
                    input: str | int | None = None, time: str | int | None = None,
                    sample_rate: float | None = None, time_unit: str = "s",
                    decimal: str = "auto", delimiter: str = "auto", encoding: str = "utf-8",
                    max_lag: float | None = None, min_correlation: float | None = None,
                    out: str | Path) -> Imported:
    """Align a measured response with a run's command and score it as a run.

    Parameters
    ----------
    run_folder : str or Path
        The run whose command the rig played (``DIR/<run-id>`` of ``hystctl track``).
    data : str or Path
        The record (scope or DAQ export).
    output : str or int
        Its column of the measured output (the plant's tracked output, e.g. ``y`` in mm).
    input : str or int, optional
        Its column of the applied input as recorded (any scale: a generator voltage or an
        amplifier monitor); aligned on when given.
    time, sample_rate, time_unit, decimal, delimiter, encoding
        How the record is read (:func:`hystctl.files.datafile.read_table`); it needs a time axis.
    max_lag : float, optional
        Largest lag searched, in s (default: any at which the waveform fits in the record).
    min_correlation : float, optional
        Least correlation at the lag (default :data:`hystctl.playback.align.MIN_CORRELATION`).
    out : str or Path
        A new folder for the imported run.

    Returns
    -------
    Imported
        The summary row; ``.meta`` the run's meta.json, ``.folder`` its folder.

    Raises
    ------
    DataError, InputError, SpecError
        One message naming the file, the column or the option; nothing is written.
    """
    from hystctl.engine import score as runscore
    from hystctl.engine.run import summary_row
    from hystctl.files.recording import read_recording
    from hystctl.playback.align import MIN_CORRELATION, find_lag
    from hystctl.playback.export import run_command
    from hystctl.rundir.folder import DataWriter, read_data_csv, versions, write_meta, write_summary
    from hystctl.spec.schema import RunSpec

    t_start, clock = _now(), _clock()
    run_folder, data, out = Path(run_folder), Path(data), Path(out)
    _check_out(out, run_folder)
    if min_correlation is None:
        min_correlation = MIN_CORRELATION
    if not (isinstance(min_correlation, int | float) and 0 < min_correlation <= 1):
        raise InputError(f"--min-correlation: must be in (0, 1], got {min_correlation!r}")
    if max_lag is not None and not (math.isfinite(max_lag) and max_lag >= 0):
        raise InputError(f"--max-lag: must be a duration >= 0 s, got {max_lag!r}")
    no_time = ("--time/--sample-rate: the record's sample time is needed to match it with the "
               f"run's; give --time COLUMN or --sample-rate HZ for {data}")
    if time is None and sample_rate is None and data.suffix.lower() != ".mat":
        raise InputError(no_time)  # (a dSPACE capture in a .mat carries its time axis)
    cmd = run_command(run_folder)
    cols = {"y": output} if input is None else {"y": output, "u": input}
    labels = {"y": "--output", "u": "--input", "t": "--time"}
    rec = read_recording(data, cols, time=time, sample_rate=sample_rate, time_unit=time_unit,
                         decimal=decimal, delimiter=delimiter, encoding=encoding, labels=labels)
    if rec.dt is None:
        raise InputError(no_time)
    src = str(data)
    m = _points_per_sample(cmd.dt, rec.dt, src, "--time" if time is not None else
                           "--sample-rate")
    n = cmd.u.size
    plant = cmd.plant
    tracked = cmd.controller.references[0] if cmd.controller is not None else \
        plant.output_names[0]
    if input is not None:
        x, ref, key, on = rec.columns["u"], np.repeat(cmd.waveform, m), "u", "input"
        offset = cmd.pre.size * m  # the run starts after the pre-roll's points
        what = "the command played"
    else:
        sim = read_data_csv(run_folder / "data.csv").column(tracked)
        x, ref, key, on = rec.columns["y"], np.repeat(sim, m), "y", "output"
        offset = 0
        what = f"the twin's simulated {tracked} of run {cmd.meta.get('run')}"
    lag_pts = None if max_lag is None else int(round(max_lag / rec.dt))
    try:
        al = find_lag(x, ref, max_lag=lag_pts, min_correlation=min_correlation)
    except HystctlError as exc:
        option = "--input" if key == "u" else "--output"
        raise DataError(f"{src}: {option} column {rec.names[key]!r} against {what}: "
                        f"{exc.message}") from None
    start = al.lag + offset
    if start + (n - 1) * m >= rec.n:  # pragma: no cover - the valid-mode search prevents it
        raise DataError(f"{src}: the record ends before the run does")
    sl = slice(start, start + n * m, m)
    y = np.asarray(rec.columns["y"][sl], dtype=float)
    t = cmd.t
    s = cmd.spec
    if cmd.controller is not None:
        score, meta_score = runscore.tracking(t, cmd.r, y, s)
    elif cmd.model is not None:
        score, meta_score, _ = runscore.prediction(cmd.model, plant, t, cmd.u, y, s)
    else:
        score, meta_score = None, None
    meta0 = cmd.meta
    run = RunSpec(experiment=meta0["experiment"], index=int(meta0.get("index", 0)),
                  run_id=meta0["run"], seed=int(meta0["seed"]), spec=s,
                  labels=dict(meta0.get("labels") or {}), source=meta0.get("source") or "")
    row = summary_row(run, "COMPLETED", score=score, n=n)
    columns: dict[str, np.ndarray] = {"t": t}
    if cmd.r is not None:
        columns["r"] = cmd.r
    u_name = plant.input_names[0]
    columns[u_name] = cmd.u
    columns[tracked] = y
    if input is not None:
        columns[f"{u_name}_meas"] = np.asarray(rec.columns["u"][sl], dtype=float)
    meta = {
        "experiment": meta0["experiment"], "run": meta0["run"], "index": run.index,
        "status": "COMPLETED", "seed": run.seed, "source": src, "labels": run.labels,
        "spec": meta0["spec"], "versions": versions(), "started": t_start,
        "ended": None, "duration_s": None, "samples": n, "error": None,
        "imported": {
            "from_run": str(run_folder), "record": rec.describe(), "aligned_on": on,
            "against": what, "alignment": al.to_dict(rec.dt),
            "points_per_sample": m, "preroll_points": int(cmd.pre.size * m),
            "run_starts_at_point": int(start),
            "run_starts_at_s": float(rec.t[start]),
            "command": cmd.how,
        },
        "plant": meta0.get("plant"), "controller": meta0.get("controller"),
        "dt": cmd.dt,
    }
    if meta0.get("model") is not None:
        meta["model"] = meta0["model"]
    if meta_score is not None:
        meta["score"] = meta_score
    # everything is known: write the run folder
    folder = out / run.run_id
    folder.mkdir(parents=True, exist_ok=True)
    with DataWriter(folder / "data.csv", tuple(columns)) as w:
        w.append(columns)
    meta.update(ended=_now(), duration_s=round(_clock() - clock, 6))
    write_meta(folder, meta)
    write_summary(out / "summary.csv", [row])
    result = Imported(row)
    result.meta = meta
    result.folder = folder
    return result


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _clock() -> float:
    return time.perf_counter()

