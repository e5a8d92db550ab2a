"""``hystctl predict``: a model's output on measured input (and its errors on the output)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from hystctl.cli.app import Force, app, console, handle_errors
from hystctl.cli.options import (
    DataFile,
    InitialState,
    InitialStateOpt,
    InputCol,
    LoadCol,
    ReadOptions,
    Warmup,
    check_out,
    read_options,
    sample_time,
    warmup_samples,
)
from hystctl.cli.output import fmt, where
from hystctl.errors import InputError

__all__ = ["predict"]


@app.command()
@handle_errors
@read_options()
def predict(
    model_file: Annotated[
        Path, typer.Argument(help="Model file (YAML).", exists=True, dir_okay=False,
                             show_default=False)
    ],
    data: DataFile,
    input_col: InputCol,
    output_col: Annotated[
        str | None,
        typer.Option("--output", help="Measured output column: also print the errors."),
    ] = None,
    load_col: LoadCol = None,
    read: ReadOptions = ReadOptions(),
    out: Annotated[
        Path | None,
        typer.Option("--out", help="CSV/TSV/.mat to write; without it the CSV goes to stdout."),
    ] = None,
    warmup: Warmup = None,
    initial_state: InitialStateOpt = InitialState.zero,
    force: Force = False,
) -> None:
    """The model's output on measured input.

    Writes the columns t (when known), the input (named as in the data file), the load (with
    --load) and the prediction, named after the model's output with a ``_pred`` suffix, for
    every sample (the warm-up included); the errors (with --output) are over the scored
    samples only. A model of voltage and load (crpi, coupling) needs --load COLUMN.
    """
    if out is not None:
        target = check_out(out, not_same_as=data, inputs={"model": model_file}, force=force)
    if initial_state is InitialState.estimate and output_col is None:
        raise InputError("--initial-state estimate: needs the measured output; give --output "
                         "COLUMN")
    from hystctl.files.modelfile import load_model

    m = load_model(model_file)
    two = int(getattr(m, "n_inputs", 1)) == 2
    if two and load_col is None:
        names = " and ".join(f"{s.name} [{s.unit}]" if s.unit else s.name for s in m.inputs)
        raise InputError(f"--load: {model_file} is a {m.kind} model of two inputs ({names}); "
                         f"give --load COLUMN, the load column of {data}")
    if not two and load_col is not None:
        raise InputError(f"--load: {model_file} is a {m.kind} model of one input; --load is for "
                         "models of voltage and load (crpi, coupling)")
    if two and initial_state is not InitialState.zero:
        raise InputError(f"--initial-state: a {m.kind} model starts from the zero state (the "
                         "papers'); leave --initial-state at zero")
    cols = {"u": input_col}
    if two:
        cols["F"] = load_col
    if output_col is not None:
        cols["y"] = output_col
    df = read.read(data, cols)
    dt = sample_time(df, m.kind, getattr(m, "needs_dt", False), data)
    n_warm = warmup_samples(df, warmup, data)
    u = df["u"].to_numpy()

    if two:
        import numpy as np

        y_hat = m.predict(np.column_stack([u, df["F"].to_numpy()]), dt=dt)[0]
    else:
        from hystctl.identify import predict as run_model

        pred = run_model(m, u, df["y"].to_numpy() if output_col is not None else None, dt=dt,
                         warmup=n_warm, initial_state=initial_state.value)
        y_hat = pred.y_hat

    import pandas as pd

    in_name = df.attrs["names"]["u"]
    out_sig = getattr(m, "output", None)
    unit = getattr(out_sig, "unit", "")
    pred_name = f"{getattr(out_sig, 'name', '') or 'y'}_pred"
    table: dict[str, Any] = {}
    if "t" in df:
        table["t"] = df["t"].to_numpy()
    table[in_name if in_name not in ("t", pred_name) else "input"] = u
    if two:
        f_name = df.attrs["names"]["F"]
        table[f_name if f_name not in table and f_name != pred_name else "load"] = \
            df["F"].to_numpy()
    table[pred_name] = y_hat
    res = pd.DataFrame(table)
    if out is None:
        sys.stdout.write(res.to_csv(index=False, lineterminator="\n"))
        return

    from hystctl.files.datafile import write_table

    write_table(res, target)  # a symlink's target: the link is kept
    con = console()
    con.print(
        f"{m.kind} model {model_file} on {data}: {len(u)} samples, "
        f"{pred_name} in [{fmt(y_hat.min())}, {fmt(y_hat.max())}] {unit}"
    )
    if output_col is not None:
        from hystctl.metrics import tracking as metrics

        y = df["y"].to_numpy()[n_warm:]
        ab = metrics.abs_errors(y, y_hat[n_warm:])
        init = {"zero": "zero", "input": "relaxed at the first input",
                "estimate": "estimated" + (" from the warm-up" if n_warm else
                                           " from the first samples")}[initial_state.value]
        con.print(
            f"errors vs column {df.attrs['names']['y']!r}: rms "
            f"{metrics.e_rms(y, y_hat[n_warm:]):.4g} %, max "
            f"{metrics.e_m(y, y_hat[n_warm:]):.4g} % of its peak-to-peak range "
            f"(max {fmt(ab['max'])}, mean {fmt(ab['mean'])} {unit}); scored "
            f"{where(df, n_warm, len(u) - 1)}, warm-up {n_warm} samples; initial state {init}"
        )
    con.print(f"wrote {out}")
