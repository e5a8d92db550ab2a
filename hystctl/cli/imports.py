"""Rig commands: ``import`` (a measured response back into a run folder) and ``track``'s
``--export`` of waveform files (:mod:`hystctl.playback.export`,
:mod:`hystctl.playback.response`)."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import NoFigures, app, console, handle_errors
from hystctl.cli.options import ReadOptions, read_options

__all__ = ["import_run", "ExportFormat", "export_after_track", "check_before_track"]


class ExportFormat(StrEnum):
    """Waveform files ``track --export`` writes (:mod:`hystctl.playback.formats`)."""

    csv = "csv"
    twocol = "twocol"
    arb = "arb"


def check_before_track(spec: Path, formats, rate: float | None, gain: float) -> None:
    """``track --export``'s checks that need no run (exit 2 before anything runs)."""
    from hystctl.playback.export import check_export

    check_export(spec, [f.value for f in formats], rate, gain)


def export_after_track(out: Path, summary, formats, rate: float | None, gain: float) -> None:
    """Write the waveform files of every completed run of ``out`` and say so."""
    from hystctl.playback.export import export_run

    con = console()
    for run, status in zip(summary["run"], summary["status"], strict=True):
        if status != "COMPLETED":
            continue
        doc = export_run(out / str(run), [f.value for f in formats], rate=rate, gain=gain)
        files = ", ".join(doc["files"].values())
        pre = (f", the first {doc['preroll_points']} the pre-roll" if doc["preroll_points"]
               else "")
        con.print(f"exported {out / str(run)}: {files} ({doc['points']} points at "
                  f"{doc['rate_hz']:g} Hz{pre}; generator {doc['generator_volts'][0]:.6g}.."
                  f"{doc['generator_volts'][1]:.6g} V at gain {doc['amplifier_gain']:g} "
                  f"{doc['unit']}/V)")


@app.command("import")
@handle_errors
@read_options(exclude=("start", "stop"))
def import_run(
    run: Annotated[
        Path,
        typer.Argument(help="The run folder whose command the rig played (DIR/RUN-ID of "
                       "hystctl track).", exists=True, file_okay=False, show_default=False),
    ],
    data: Annotated[
        Path,
        typer.Option("--data", help="The measured record (CSV/TSV, .mat, .npz).", exists=True,
                     dir_okay=False),
    ],
    output_col: Annotated[
        str, typer.Option("--output", help="Column of the measured output (name, 0-based "
                          "index, .mat variable).")
    ],
    out: Annotated[Path, typer.Option("--out", help="A new folder for the imported run.")],
    input_col: Annotated[
        str | None,
        typer.Option("--input", help="Column of the applied input as recorded (any scale); "
                     "aligned on when given, else the output is aligned with the twin's."),
    ] = None,
    read: ReadOptions = ReadOptions(),
    max_lag: Annotated[
        float | None, typer.Option("--max-lag", help="Largest lag searched, s (default: any "
                                   "at which the waveform fits in the record).")
    ] = None,
    min_correlation: Annotated[
        float | None, typer.Option("--min-correlation", help="Least correlation at the lag "
                                   "(default 0.9).")
    ] = None,
    no_figures: NoFigures = False,
) -> None:
    """Take a rig's measured response back: align it with the run's command, score it.

    The record (from before the trigger to after the waveform's end) is aligned by
    cross-correlation, of the recorded input with the command played (--input) or of the
    measured output with the twin's simulated one; the lag is reported in samples and
    seconds. The run's samples are then scored as hystctl track scores a run and written
    to OUT/summary.csv and OUT/RUN-ID/ (data.csv, meta.json with the lag), with the run's
    figures (run.png/.pdf) and the summary's (summary.png/.pdf) unless --no-figures.
    """
    from hystctl.playback.response import import_response

    res = import_response(run, data, output=output_col, input=input_col, time=read.time,
                          sample_rate=read.sample_rate, time_unit=read.time_unit,
                          decimal=read.decimal, delimiter=read.delimiter,
                          encoding=read.encoding, max_lag=max_lag,
                          min_correlation=min_correlation, out=out)
    imp = res.meta["imported"]
    a = imp["alignment"]
    con = console()
    con.print(f"aligned the measured {imp['aligned_on']} of {data} with {imp['against']}: lag "
              f"{a['lag_samples']} samples ({a['lag_s']:.9g} s), correlation "
              f"{a['correlation']:.6f}; the run starts at t = {imp['run_starts_at_s']:.9g} s "
              "of the record")
    if res.get("e_rms_pct") is not None:
        what = "prediction" if res.meta.get("score", {}).get("kind") == "prediction" else \
            "tracking"
        con.print(f"{what} error of run {res['run']}: e_rms {res['e_rms_pct']:.4f} %, e_m "
                  f"{res['e_m_pct']:.4f} % ({res['n_scored']} samples scored)")
    con.print(f"wrote {out / 'summary.csv'} and {res.folder}")
    if not no_figures:
        show_figures(con, out)


def show_figures(con, folder: Path) -> None:
    """Draw an experiment folder's figures (:func:`hystctl.report.draw.draw_experiment`) and
    say where they are; a run that cannot be drawn is named, never an error."""
    from hystctl.report.draw import draw_experiment

    drew = draw_experiment(folder)
    runs = sorted({p.parent for p in drew.files if p.name.startswith("run.")})
    con.print(f"figures: {folder / 'summary.png'} and run.png in {len(runs)} run folder(s)")
    for where, why in drew.skipped:
        con.print(f"no figure for {where}: {why}")
