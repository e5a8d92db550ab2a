"""Experiment commands: ``validate`` and ``track`` (specs in, run folders out)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import NoFigures, app, console, handle_errors
from hystctl.cli.imports import ExportFormat, check_before_track, export_after_track

__all__ = ["validate_spec", "track"]


# -- validate / track (experiment specs) -----------------------------------------------------
SpecArg = Annotated[
    Path,
    typer.Argument(help="An experiment spec (YAML).", exists=True, dir_okay=False,
                   show_default=False),
]


def _runs_line(loaded) -> str:
    from hystctl.rig.session import hardware_runs

    runs = loaded.runs
    ctrls = list(dict.fromkeys(r.controller for r in runs))
    freqs = sorted({r.spec.frequency for r in runs if r.spec.frequency is not None})
    seconds = sum(r.spec.run_duration for r in runs)
    parts = [f"{len(runs)} run(s)"]
    if ctrls:
        parts.append("controllers " + ", ".join(ctrls))
    if freqs:
        parts.append("frequencies " + ", ".join(f"{f:g}" for f in freqs) + " Hz")
    if hardware_runs(runs):  # a real rig: paced in real time, one run after another
        parts.append(f"{seconds:g} s on the rig in real time at dt = {loaded.spec.dt:g} s")
    else:
        parts.append(f"{seconds:g} s simulated at dt = {loaded.spec.dt:g} s")
    size = loaded.size
    if size is not None and size.runs:
        parts.append(f"{size.total_samples:,.0f} samples, about {_mb(size.bytes_to_write)} of "
                     "data.csv")
    return "; ".join(parts)


def _mb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e9 else f"{n / 1e6:.3g} MB"


@app.command("validate")
@handle_errors
def validate_spec(
    spec: SpecArg,
    import_user_code: Annotated[
        bool,
        typer.Option("--import-user-code", help="Import the spec's own classes (kind: python) "
                     "and check them too; without it their modules are only found, never run "
                     "(a spec someone sent cannot run code through validate)."),
    ] = False,
) -> None:
    """Check an experiment spec without running it.

    Every key, kind, type and value is checked, the runs are sized (samples per run and in
    all, bytes of data.csv) against the limits before anything is sampled, the sweep is
    expanded, the sample time checked against the references, the limits against the plant,
    the drive and the feedforward voltage, and a given model's invertibility. Exit code 0 with
    a summary of the runs it would make, 2 with one `file:line: field: message` per problem.
    A spec naming its own classes (kind: python) has their modules found but not imported,
    and the checks that need the classes skipped, unless --import-user-code is given.
    """
    from hystctl.spec.checks import check_spec
    from hystctl.spec.hardware import check_rig_spec
    from hystctl.spec.load import load_spec, locate_user_code, user_code

    loaded = load_spec(spec, check=False)  # reads no user code
    found = []
    if user_code(loaded) and not import_user_code:
        found = locate_user_code(loaded)
    elif loaded.spec.variations is None:
        check_spec(loaded)
        check_rig_spec(loaded)  # what a real rig cannot do (hystctl.spec.hardware)
    else:  # a study's variations are drawn and their plants checked as the spec is loaded
        loaded = load_spec(spec)
    model = loaded.spec.model
    what = "no model" if model is None else f"model: {model.kind}"
    if model is not None and model.kind == "identify":
        what += f" ({model.fit.kind} from a {model.excitation.kind} excitation)"
    if loaded.variations is not None:  # a Monte-Carlo study
        from hystctl.cli.study import study_line

        what += f"; {study_line(loaded)}"
    con = console()
    con.print(f"{spec}: OK: experiment {loaded.spec.experiment}: {_runs_line(loaded)}; {what}")
    for where, part, origin in found:
        con.print(f"{where}: {part}: user code {origin} found, not imported: the checks that "
                  "need the class were skipped (give --import-user-code to run them)")


@app.command()
@handle_errors
def track(
    spec: SpecArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Run folder (default runs/<spec name>)."),
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", min=1, help="Worker processes (default: all cores)."),
    ] = None,
    force: Annotated[
        bool,
        typer.Option("--force", help="Replace an earlier result in the run folder, or write "
                     "into a folder that is not hystctl's (only hystctl's own files are "
                     "replaced; an input never)."),
    ] = False,
    resume: Annotated[
        bool,
        typer.Option("--resume", help="Keep the completed runs of an earlier result of this "
                     "spec in the run folder, and run the others."),
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar or table (CI).")] = False,
    # rigs that play waveforms (hystctl.playback.export; the options in
    # hystctl.cli.imports)
    export: Annotated[
        list[ExportFormat] | None,
        typer.Option("--export", help="Also write each run's command as a waveform file a rig "
                     "plays: csv (t,u), twocol (time, generator volts), arb (Keysight "
                     "33500B/33600A); repeatable. Feedforward experiments only."),
    ] = None,
    export_rate: Annotated[
        float | None,
        typer.Option("--export-rate", help="The rig's sample rate in Hz, a whole multiple of "
                     "1/dt (default 1/dt)."),
    ] = None,
    amplifier_gain: Annotated[
        float,
        typer.Option("--amplifier-gain", help="Plant input units per generator volt, for "
                     "twocol and arb (e.g. 2 for a 2 kV/V amplifier, kV).")
    ] = 1.0,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="A study's variations on Dask: a scheduler's "
                     "address (tcp://HOST:8786), or local[:N] for a local cluster of N "
                     "workers (docs/montecarlo.md)."),
    ] = None,
    scheduler_timeout: Annotated[
        float,
        typer.Option("--scheduler-timeout", min=0.1, help="Seconds to wait for the Dask "
                     "scheduler to answer."),
    ] = 10.0,
    no_figures: NoFigures = False,
) -> None:
    """Run every run of an experiment spec into a run folder.

    Writes `DIR/summary.csv` (one row per run: controller, frequency, e_rms and e_m in % of
    the reference's range over the scored cycles, status) and per run `data.csv` (t, r, u, y
    and normalized columns, written as the run goes, in whole rows) and `meta.json` (resolved
    spec, versions, seed, status, timing, rows on disk). The spec is sized and the folder
    checked before anything runs; one `track` writes a folder at a time; an earlier result
    there needs `--force` (replace) or `--resume`. Ctrl-C, SIGTERM and SIGHUP stop cleanly
    (unfinished runs INTERRUPTED with the reason, data kept, exit code 130, 143, 129); a
    failed run is marked FAILED, the others complete, and the exit code is 1; a run that
    cannot write (disk full, read-only) stops the track with one message and exit code 2.

    With --export, every completed run's folder also gets its command as waveform files at
    the rig's rate (waveform.csv, waveform_tv.csv, waveform.arb; waveform.json says what was
    written); a controller with feedback is refused before anything runs.

    A spec with `variations:` is a Monte-Carlo study (docs/montecarlo.md): its runs on N drawn
    plants, on joblib (`--jobs`) or Dask (`--scheduler`), with `study.csv` (percentiles of
    e_rms and e_m) and `bands.png` beside the summary.

    Figures, unless --no-figures (--quiet keeps them): `summary.png/.pdf` (e_rms and e_m
    against frequency per controller) and in every run folder `run.png/.pdf` (r and y, u with
    its limits, the error with the scored window, y against r, e_rms per cycle; on a rig the
    paced loop's lateness) and `learning.png/.pdf` for a learning controller. `hystctl plot
    DIR` redraws them from the files.
    """
    from hystctl.cli.app import exit_interrupted, print_note, stoppable
    from hystctl.engine.track import raise_on_failures, run_spec
    from hystctl.rig.session import hardware_runs, run_rig_spec
    from hystctl.spec.load import load_spec

    out = out if out is not None else Path("runs") / spec.stem
    loaded = load_spec(spec)
    if loaded.variations is not None:  # a Monte-Carlo study: hystctl.engine.study
        from hystctl.cli.study import track_study

        if export:
            from hystctl.errors import InputError

            raise InputError(f"--export: {spec} is a study (variations:); export one of its "
                             "runs from a plain spec")
        return track_study(loaded, out, jobs=jobs, scheduler=scheduler,
                           timeout=scheduler_timeout, force=force, resume=resume, quiet=quiet)
    if scheduler is not None:
        from hystctl.errors import InputError

        raise InputError(f"--scheduler: {spec} is not a study (no variations: section); its "
                         "runs go on this machine (--jobs N)")
    if export:
        check_before_track(spec, export, export_rate, amplifier_gain)
    try:
        from hystctl.cli.progress import SampleBar

        with stoppable(), SampleBar(spec.stem) as bar:
            if hardware_runs(loaded.runs):  # a real rig: paced, its checks first
                summary = run_rig_spec(spec, out, on_progress=None if quiet else bar,
                                       force=force, resume=resume, on_note=print_note,
                                       loaded=loaded)
            else:
                summary = run_spec(spec, out, jobs=jobs, on_progress=None if quiet else bar,
                                   force=force, resume=resume, on_note=print_note,
                                   loaded=loaded)
    except KeyboardInterrupt as exc:
        raise exit_interrupted(exc, "unfinished runs are marked INTERRUPTED; data so far in "
                               f"{out}") from None
    con = console()
    if not quiet and len(summary):
        from rich.table import Table

        t = Table(title=f"{spec}", title_justify="left")
        for name in ("run", "controller", "f [Hz]", "e_rms %", "e_m %", "status"):
            t.add_column(name, justify="left" if name in ("run", "controller") else "right")
        for row in summary.itertuples():
            f = "" if row.frequency_hz is None or row.frequency_hz != row.frequency_hz \
                else f"{row.frequency_hz:g}"
            em = "" if row.e_rms_pct is None or row.e_rms_pct != row.e_rms_pct else None
            t.add_row(row.run, row.controller, f,
                      em if em is not None else f"{row.e_rms_pct:.3f}",
                      em if em is not None else f"{row.e_m_pct:.3f}", row.status)
        con.print(t)
    con.print(f"wrote {out / 'summary.csv'} ({len(summary)} run(s))")
    if not no_figures and len(summary):
        from hystctl.cli.imports import show_figures

        show_figures(con, out)
    if export:
        export_after_track(out, summary, export, export_rate, amplifier_gain)
    raise_on_failures(summary)
