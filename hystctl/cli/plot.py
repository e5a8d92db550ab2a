"""``hystctl plot``: redraw the figures of a run, an experiment or a model from its files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import app, console, handle_errors
from hystctl.cli.options import ReadOptions, read_options
from hystctl.errors import InputError

__all__ = ["plot"]


@app.command()
@handle_errors
@read_options()
def plot(
    path: Annotated[
        Path,
        typer.Argument(help="A run folder, an experiment folder (summary.csv), a folder of "
                       "experiments, or a model file (with --data).", exists=True,
                       show_default=False),
    ],
    data: Annotated[
        list[Path] | None,
        typer.Option("--data", help="With a model file: a recording to draw it against "
                     "(repeatable; the first is labelled identification, the others held "
                     "out).", exists=True, dir_okay=False),
    ] = None,
    input_col: Annotated[
        str | None, typer.Option("--input", help="With --data: the model's input column.")
    ] = None,
    output_col: Annotated[
        str | None, typer.Option("--output", help="With --data: the measured output column.")
    ] = None,
    load_col: Annotated[
        str | None, typer.Option("--load", help="With --data: the load column (crpi).")
    ] = None,
    read: ReadOptions = ReadOptions(),
    out: Annotated[
        Path | None,
        typer.Option("--out", help="With a model file: the folder for MODEL.png/.pdf (default "
                     "beside the model file).", file_okay=False),
    ] = None,
) -> None:
    """Redraw figures from the files a command wrote; nothing is run again.

    A run folder gets run.png/.pdf (and learning.png/.pdf for a learning run), an experiment
    folder summary.png/.pdf and every run's, a folder of experiments each experiment's. A
    model file with --data FILE --input COL --output COL gets MODEL.png/.pdf: the measured and
    the model output against the input and the error against time, one column per recording.
    """
    from hystctl.report.draw import draw_model, draw_path

    con = console()
    if path.is_file():
        if not data or input_col is None or output_col is None:
            raise InputError(f"{path}: a model file is drawn against a recording: give --data "
                             "FILE --input COL --output COL (and --load COL for a crpi model)")
        from hystctl.report.fit_figures import FitRecord

        cols = {"u": input_col, "y": output_col}
        if load_col is not None:
            cols["F"] = load_col
        records = []
        for i, f in enumerate(data):
            df = read.read(f, cols, min_samples=2)
            u = df["u"].to_numpy()
            if "F" in df:
                import numpy as np

                u = np.column_stack([u, df["F"].to_numpy()])
            t = df["t"].to_numpy() if "t" in df else None
            records.append(FitRecord("identification" if i == 0 else f"held out ({f.name})", u,
                                     df["y"].to_numpy(), t, dt=df.attrs.get("dt")))
        drew = draw_model(path, records, dest=out)
    else:
        if data or out is not None:
            raise InputError("--data/--out: only with a model file; a folder is redrawn from "
                             "its own files")
        drew = draw_path(path)
    for p in drew.files:
        con.print(f"wrote {p}")
    for where, why in drew.skipped:
        con.print(f"no figure for {where}: {why}")
    if not drew.files:
        raise InputError(f"{path}: nothing to draw (no completed run with data)")
