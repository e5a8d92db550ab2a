"""Model commands: ``identify``, ``predict``, ``invert``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from hystctl.cli.app import (
    Constraint,
    Direction,
    InvertMethod,
    Method,
    ModelKind,
    app,
    console,
    handle_errors,
)
from hystctl.errors import HystctlError, InputError

__all__ = ["identify", "predict", "invert"]


# -- helpers ----------------------------------------------------------------------------------
def _check_out(path: Path, option: str = "--out", *, not_same_as: Path | None = None) -> Path:
    """Fail before any work when ``path`` cannot be written."""
    if path.is_dir():
        raise InputError(f"{option}: {path} is a directory; give a file name")
    if not path.parent.is_dir():
        raise InputError(f"{option}: folder {str(path.parent)!r} of {path} does not exist")
    if not_same_as is not None and path.resolve() == not_same_as.resolve():
        raise InputError(f"{option}: {path} is the input file; write the result to another file")
    return path


def _parse_thresholds(text: str) -> list[float]:
    parts = [p for p in text.replace(",", " ").split() if p]
    if not parts:
        raise InputError("--thresholds: expected a comma-separated list such as 0,0.1,0.2")
    values = []
    for p in parts:
        try:
            values.append(float(p))
        except ValueError:
            raise InputError(f"--thresholds: {p!r} is not a number") from None
    from hystctl.operators import check_thresholds

    return [float(x) for x in check_thresholds(values, name="--thresholds")]


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _model_tables(model) -> list:
    """Rich tables of a model's parameters."""
    return _param_tables(model.to_dict())


def _param_tables(d: dict) -> list:
    """One row per operator, then the scalars; an inverse model's forward model follows."""
    from rich.markup import escape
    from rich.table import Table

    inp, outp = d.get("input") or {}, d.get("output") or {}
    title = f"{d.get('kind', '?')} model ({d.get('direction', 'forward')}"
    def sig(x: dict) -> str:
        return f"{x.get('name', '?')} [{x['unit']}]" if x.get("unit") else x.get("name", "?")

    if inp or outp:
        title += f": {sig(inp)} -> {sig(outp)}"
    title = escape(title + ")")
    if d.get("kind") == "inverse":
        title = escape(f"inverse model ({d.get('method', '?')}) of:")
    tables: list = []
    per_op: list[str] = []
    thresholds = d.get("thresholds")
    if isinstance(thresholds, list):
        m = len(thresholds)
        per_op = [k for k, v in d.items() if isinstance(v, list) and len(v) == m and k != "poly"]
        t = Table(title=title, title_justify="left")
        t.add_column("i", justify="right")
        for k in per_op:
            t.add_column(k, justify="right")
        for i in range(m):
            t.add_row(str(i + 1), *(_fmt(d[k][i]) for k in per_op))
        tables.append(t)
    s = Table(show_header=False, box=None, title=None if per_op else title, title_justify="left")
    for k, v in d.items():
        if k in per_op or k in ("kind", "direction", "input", "output", "notes", "fit", "model",
                                "method"):
            continue
        if k == "poly" and d.get("kind") == "mpim" and len(v) == 3:
            for name, x in zip(("g1", "g2", "g3"), v, strict=True):
                s.add_row(name, _fmt(x))
        elif isinstance(v, float):
            s.add_row(k, _fmt(v))
        elif isinstance(v, (str, int)):
            s.add_row(k, escape(str(v)))
        elif isinstance(v, list) and v and all(isinstance(x, list) for x in v):
            # a Preisach triangle: its size (the weights are in the model file)
            s.add_row(k, f"{len(v)} rows, {sum(len(x) for x in v)} values (see the file)")
        elif isinstance(v, list) and 0 < len(v) <= 10 and all(
                isinstance(x, int | float) for x in v):
            s.add_row(k, ", ".join(_fmt(x) for x in v))
    if d.get("notes"):
        s.add_row("notes", escape(str(d["notes"])))
    tables.append(s)
    if isinstance(d.get("model"), dict):
        tables.extend(_param_tables(d["model"]))
    return tables


def _fit_table(result, validation: dict | None = None, validation_file: str | None = None):
    from rich.markup import escape
    from rich.table import Table

    unit = result.model_.output.unit
    t = Table(title="fit", title_justify="left")
    for name in ("data", "samples", "rms %", "max %", f"rms {unit}".strip(),
                 f"max {unit}".strip()):
        t.add_column(name, justify="left" if name == "data" else "right")
    t.add_row("identification", str(result.n_samples), f"{result.rms_pct:.4g}",
              f"{result.max_pct:.4g}", _fmt(result.rms), _fmt(result.max_abs))
    if validation is not None:
        t.add_row("held out", str(validation.get("n", "")),
                  f"{validation['rms_pct']:.4g}", f"{validation['max_pct']:.4g}",
                  _fmt(validation["rms"]), _fmt(validation["max_abs"]))
    caption = (
        f"% of the measured output's peak-to-peak range; method {result.method}, "
        f"condition number {result.cond:.3g}, {result.seconds:.3g} s"
        + (f"; {result.notes}" if result.notes else "")
        + (f"; held out: {validation_file}" if validation is not None else "")
    )
    t.caption = escape(caption)
    t.caption_justify = "left"
    return t


def _read_io(path: Path, cols: dict[str, str], sample_rate, time, min_samples: int = 2):
    from hystctl.datafile import read_table

    labels = {"u": "--input", "y": "--output", "t": "--time"}
    return read_table(path, columns=cols, sample_rate=sample_rate, time=time,
                      min_samples=min_samples, labels=labels)


def _dt(df, model_kind: str, needs_dt: bool, path: Path) -> float | None:
    dt = df.attrs.get("dt")
    if not needs_dt:
        return dt
    if dt is None:
        raise InputError(
            f"--sample-rate/--time: the {model_kind} model is rate-dependent and needs the "
            f"sample time of {path}; give --sample-rate HZ or --time COLUMN"
        )
    import numpy as np

    # rate-dependent models take one sample time; 1 % covers ordinary logger jitter
    steps = np.diff(df["t"].to_numpy())
    worst = float(np.max(np.abs(steps - dt)))
    if worst > 0.01 * dt:
        i = int(np.argmax(np.abs(steps - dt))) + 1
        raise InputError(
            f"--time: {path}: the {model_kind} model needs uniform sampling, but sample {i} "
            f"is {steps[i - 1]:g} s after the previous one (median {dt:g} s); resample the "
            "data or give --sample-rate"
        )
    return dt


# -- options shared by commands -----------------------------------------------------------------
DataFile = Annotated[
    Path,
    typer.Option("--data", help="Data file: CSV/TSV (with or without header) or MATLAB .mat.",
                 exists=True, dir_okay=False),
]
InputCol = Annotated[
    str, typer.Option("--input", help="Input column: header name, 0-based index or .mat variable.")
]
SampleRate = Annotated[
    float | None,
    typer.Option("--sample-rate", help="Samples per second (Hz), if the file has no time column."),
]
TimeCol = Annotated[
    str | None, typer.Option("--time", help="Time column (s, strictly increasing).")
]


# -- identify ---------------------------------------------------------------------------------
@app.command()
@handle_errors
def identify(
    spec: Annotated[
        Path | None,
        typer.Argument(
            help="An experiment spec (YAML) with identification runs; instead of --data.",
            exists=True, dir_okay=False, show_default=False,
        ),
    ] = None,
    data: Annotated[
        Path | None,
        typer.Option("--data", help="Data file: CSV/TSV (with or without header) or MATLAB .mat.",
                     exists=True, dir_okay=False),
    ] = None,
    input_col: Annotated[
        str | None, typer.Option("--input", help="Input column (name, 0-based index, variable).")
    ] = None,
    output_col: Annotated[
        str | None, typer.Option("--output", help="Output column (name, 0-based index, variable).")
    ] = None,
    model: Annotated[
        ModelKind | None, typer.Option("--model", help="Model kind to fit.", case_sensitive=False)
    ] = None,
    operators: Annotated[
        int | None,
        typer.Option("--operators", min=1, help="Number of play operators (uniform thresholds)."),
    ] = None,
    thresholds: Annotated[
        str | None,
        typer.Option("--thresholds", help="Fixed thresholds, comma separated, e.g. 0,0.1,0.2,0.4."),
    ] = None,
    method: Annotated[Method, typer.Option("--method", help="Identification method.")] = Method.lsq,
    constraint: Annotated[
        Constraint, typer.Option("--constraint", help="Constraint on the weights.")
    ] = Constraint.none,
    direction: Annotated[
        Direction,
        typer.Option("--direction", help="forward: input -> output; inverse: identified as DIHC."),
    ] = Direction.forward,
    sample_rate: SampleRate = None,
    time: TimeCol = None,
    input_unit: Annotated[str, typer.Option("--input-unit", help="Unit of the input.")] = "",
    output_unit: Annotated[str, typer.Option("--output-unit", help="Unit of the output.")] = "",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the multistart method.")] = 0,
    validate: Annotated[
        Path | None,
        typer.Option("--validate", help="Held-out data file (same columns) to report errors on.",
                     exists=True, dir_okay=False),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Model file to write (with --data); output folder with SPEC."),
    ] = None,
) -> None:
    """Identify a hysteresis model from measured data and write it as a model file.

    Prints the parameters and the fit errors (rms and max, in % of the output's peak-to-peak
    range), the regressor's condition number and the fit time; with --validate also the
    errors on held-out data.
    """
    con = console()
    if spec is not None:
        given = [name for name, v in [("--data", data), ("--input", input_col),
                                      ("--output", output_col), ("--model", model),
                                      ("--validate", validate)] if v is not None]
        if given:
            raise InputError(
                f"SPEC and {', '.join(given)}: give either a spec file or --data/--input/"
                "--output/--model, not both"
            )
        try:
            from hystctl.runner import identify_spec
        except ModuleNotFoundError as exc:
            if exc.name not in ("hystctl.runner",):
                raise
            raise HystctlError(
                f"{spec}: identification from a spec needs hystctl.runner, which is not part of "
                "this installation yet; use hystctl identify --data FILE --input COL "
                "--output COL --model KIND --out MODEL.yaml",
                exit_code=1,
            ) from None
        result = identify_spec(spec, out)
        for t in _model_tables(result.model_):
            con.print(t)
        con.print(_fit_table(result))
        return

    missing = [name for name, v in [("--data", data), ("--input", input_col),
                                    ("--output", output_col), ("--model", model),
                                    ("--out", out)] if v is None]
    if missing:
        raise InputError(
            f"{', '.join(missing)}: required (hystctl identify --data FILE --input COL "
            "--output COL --model KIND --out MODEL.yaml, or hystctl identify SPEC)"
        )
    assert data is not None and out is not None and model is not None  # for type checkers
    assert input_col is not None and output_col is not None
    _check_out(out)
    if operators is not None and thresholds is not None:
        raise InputError("--operators and --thresholds: give one of them, not both")
    thr = _parse_thresholds(thresholds) if thresholds is not None else None

    from hystctl.modelfile import model_class, save_model
    from hystctl.models import Signal

    kind = model.value
    needs_dt = model_class(kind).needs_dt
    cols = {"u": input_col, "y": output_col}
    df = _read_io(data, cols, sample_rate, time, min_samples=10)
    dt = _dt(df, kind, needs_dt, data)
    names = df.attrs["names"]
    vdf = None
    if validate is not None:
        vdf = _read_io(validate, cols, sample_rate, time, min_samples=2)
        vdt = _dt(vdf, kind, needs_dt, validate)

    from hystctl.identify import evaluate, fit

    result = fit(
        kind, df["u"].to_numpy(), df["y"].to_numpy(),
        thresholds=thr, n_operators=operators, method=method.value,
        constraint=constraint.value, dt=dt, seed=seed,
        input=Signal(names["u"], input_unit), output=Signal(names["y"], output_unit),
        direction=direction.value,
    )
    block = result.to_dict()
    block["data"] = {"file": str(data), "input": input_col, "output": output_col}
    if time is not None:
        block["data"]["time"] = time
    if sample_rate is not None:
        block["data"]["sample_rate"] = float(sample_rate)
    held = None
    if vdf is not None:
        held = evaluate(result.model_, vdf["u"].to_numpy(), vdf["y"].to_numpy(), dt=vdt)
        held = {**{k: float(v) for k, v in held.items()}, "n": len(vdf)}
        block["validation"] = {"file": str(validate), **held}

    save_model(result.model_, out, fit=block)
    for t in _model_tables(result.model_):
        con.print(t)
    con.print(_fit_table(result, held, str(validate) if validate else None))
    con.print(f"wrote {out}")


# -- predict ----------------------------------------------------------------------------------
@app.command()
@handle_errors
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
    sample_rate: SampleRate = None,
    time: TimeCol = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="CSV/TSV/.mat to write; without it the CSV goes to stdout."),
    ] = None,
) -> None:
    """The model's output on measured input.

    Writes the columns t (when known), the input (named as in the data file) and the
    prediction, named after the model's output with a ``_pred`` suffix.
    """
    if out is not None:
        _check_out(out, not_same_as=data)
    from hystctl.modelfile import load_model

    m = load_model(model_file)
    cols = {"u": input_col}
    if output_col is not None:
        cols["y"] = output_col
    df = _read_io(data, cols, sample_rate, time)
    dt = _dt(df, m.kind, getattr(m, "needs_dt", False), data)
    u = df["u"].to_numpy()
    y_hat, _ = m.predict(u, dt=dt)

    import pandas as pd

    in_name = df.attrs["names"]["u"]
    out_sig = getattr(m, "output", None)
    unit = getattr(out_sig, "unit", "")
    pred_name = f"{getattr(out_sig, 'name', '') or 'y'}_pred"
    table: dict[str, Any] = {}
    if "t" in df:
        table["t"] = df["t"].to_numpy()
    table[in_name if in_name not in ("t", pred_name) else "input"] = u
    table[pred_name] = y_hat
    res = pd.DataFrame(table)
    if out is None:
        sys.stdout.write(res.to_csv(index=False, lineterminator="\n"))
        return

    from hystctl.datafile import write_table

    write_table(res, out)
    con = console()
    con.print(
        f"{m.kind} model {model_file} on {data}: {len(u)} samples, "
        f"{pred_name} in [{_fmt(y_hat.min())}, {_fmt(y_hat.max())}] {unit}"
    )
    if output_col is not None:
        from hystctl import metrics

        y = df["y"].to_numpy()
        ab = metrics.abs_errors(y, y_hat)
        con.print(
            f"errors vs column {df.attrs['names']['y']!r}: rms {metrics.e_rms(y, y_hat):.4g} %, "
            f"max {metrics.e_m(y, y_hat):.4g} % of its peak-to-peak range "
            f"(max {_fmt(ab['max'])}, mean {_fmt(ab['mean'])} {unit})"
        )
    con.print(f"wrote {out}")


# -- invert -----------------------------------------------------------------------------------
@app.command()
@handle_errors
def invert(
    model_file: Annotated[
        Path, typer.Argument(help="Model file (YAML) to invert.", exists=True, dir_okay=False,
                             show_default=False)
    ],
    out: Annotated[Path, typer.Option("--out", help="Inverse model file to write.")],
    method: Annotated[
        InvertMethod,
        typer.Option("--method",
                     help="auto: analytic for pi/rdpi, numerical for mpim, gpi, preisach, "
                          "bouc_wen."),
    ] = InvertMethod.auto,
    input_range: Annotated[
        str | None,
        typer.Option("--input-range",
                     help="LO,HI: check invertibility on this range of the model's input."),
    ] = None,
) -> None:
    """Invert a model and write the inverse as a model file.

    PI: analytic (piezo eqs. 16-18); rate-dependent PI: analytic, evaluated online
    (eqs. 19-21); MPIM, generalized PI, Preisach, Bouc-Wen: exact numerical inverse. A model
    whose inverse does not exist is refused with the operator, level or input range at fault.
    """
    _check_out(out, not_same_as=model_file)
    rng = None
    if input_range is not None:
        parts = input_range.replace(",", " ").split()
        try:
            rng = tuple(float(p) for p in parts)
        except ValueError:
            rng = ()
        if len(rng) != 2 or not rng[0] < rng[1]:
            raise InputError(f"--input-range: expected LO,HI with LO < HI, got {input_range!r}")

    from hystctl.modelfile import load_model, save_model

    m = load_model(model_file)
    from hystctl.errors import NotInvertibleError
    from hystctl.inverse import check_invertible
    from hystctl.inverse import invert as invert_model

    try:
        check_invertible(m, input_range=rng)
        inv = invert_model(m, method=method.value, input_range=rng)
    except NotInvertibleError as exc:
        raise NotInvertibleError(f"{model_file}: cannot invert: {exc.message}") from None
    save_model(inv, out)
    con = console()
    for t in _model_tables(inv):
        con.print(t)
    con.print(f"wrote {out} (inverse of {model_file})")
