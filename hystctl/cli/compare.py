"""``hystctl compare``: several hysteresis families fitted on one recording, ranked held out."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from hystctl.cli.app import app, console, handle_errors
from hystctl.cli.options import ReadOptions, read_options
from hystctl.errors import InputError

__all__ = ["compare"]


def _kinds(text: str) -> list[str]:
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    if not kinds:
        raise InputError("--models: expected a comma-separated list such as pi,gpi,preisach")
    return kinds


def _settings(items: list[str]) -> dict[str, dict[str, Any]]:
    """``KIND.OPTION=VALUE`` (VALUE read as a YAML scalar or list) -> ``{kind: {option: v}}``."""
    import yaml

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        kind, dot, option = key.strip().partition(".")
        if not sep or not dot or not kind or not option.isidentifier():
            raise InputError(f"--set: {item!r} is not of the form KIND.OPTION=VALUE (e.g. "
                             "preisach.smoothness=0.1)")
        try:
            v = yaml.safe_load(value)
        except yaml.YAMLError:
            raise InputError(f"--set: {item!r}: the value is not a number, word or list"
                             ) from None
        out.setdefault(kind, {})[option] = v
    return out


def _pct(x) -> str:
    return "" if x is None or x != x else f"{x:.3g}"


@app.command()
@handle_errors
@read_options()
def compare(
    data: Annotated[
        list[Path], typer.Option("--data", help="Data file: CSV/TSV or MATLAB .mat (training "
                                 "data; repeatable: pi, mpim, rdpi fitted over all recordings, "
                                 "each from its own state).", exists=True, dir_okay=False,
                                 metavar="FILE")
    ],
    input_col: Annotated[
        str, typer.Option("--input", help="Input column (name, index, variable).")
    ],
    output_col: Annotated[
        str, typer.Option("--output", help="Output column (name, index, variable).")
    ],
    models: Annotated[
        str | None, typer.Option("--models", help="Families to compare, comma separated "
                                 "(default pi,gpi,preisach,bouc_wen, and rdpi,hammerstein "
                                 "when the sample time is known).")
    ] = None,
    validate: Annotated[
        list[Path] | None,
        typer.Option("--validate", help="Held-out recording (same columns; repeatable).",
                     exists=True, dir_okay=False, metavar="FILE"),
    ] = None,
    split: Annotated[
        float | None,
        typer.Option("--split", help="Train on this first fraction of --data, hold out the rest."),
    ] = None,
    warmup: Annotated[
        float, typer.Option("--warmup", help="Seconds of the held-out data run but not scored.")
    ] = 0.0,
    read: ReadOptions = ReadOptions(),
    operators: Annotated[
        int | None, typer.Option("--operators", min=1, help="Play operators (pi, gpi, mpim, rdpi).")
    ] = None,
    levels: Annotated[
        int | None, typer.Option("--levels", help="Preisach grid levels.")
    ] = None,
    degree: Annotated[
        int | None, typer.Option("--degree", help="Degree of the gpi input polynomial.")
    ] = None,
    max_iter: Annotated[
        int | None, typer.Option("--max-iter", min=1,
                                 help="Residual evaluations per Bouc-Wen local search.")
    ] = None,
    settings: Annotated[
        list[str] | None,
        typer.Option("--set", help="A family option, KIND.OPTION=VALUE (repeatable).",
                     metavar="KIND.OPTION=VALUE"),
    ] = None,
    keep_going: Annotated[
        bool, typer.Option("--keep-going", help="Rank the others when a family fails to fit.")
    ] = False,
    input_unit: Annotated[str, typer.Option("--input-unit", help="Unit of the input.")] = "",
    output_unit: Annotated[str, typer.Option("--output-unit", help="Unit of the output.")] = "",
    seed: Annotated[int, typer.Option("--seed", help="Seed of random starts.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder for the table, the figure and the models.",
                     file_okay=False),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace the comparison files in a non-empty --out.")
    ] = False,
) -> None:
    """Fit several hysteresis families on the same data and rank them by held-out error.

    Every family is identified on the training data and scored on held-out data (--validate
    FILE, or --split FRACTION of --data, with an optional --warmup); the best is the one with
    the smallest held-out rms error, never the in-sample one. Prints the table (rms and max in %
    of the output's range, parameters, fit time, invertible or not); with --out writes
    compare.csv/.md/.tex, loops.png/.pdf and models/KIND.yaml.
    """
    from hystctl.identify.compare import DEFAULT_KINDS, RATE_KINDS

    kinds = _kinds(models) if models is not None else []  # empty: the defaults, by dt
    named = kinds or [*DEFAULT_KINDS, *RATE_KINDS]
    if out is not None:
        from hystctl.report.compare import check_compare_out

        check_compare_out(out, force=force)
    options = _settings(settings or [])
    for kind, key, value in (("preisach", "n_levels", levels), ("gpi", "degree", degree),
                             ("bouc_wen", "max_iter", max_iter)):
        if value is not None:
            if kind not in named:
                opt = {"n_levels": "--levels", "degree": "--degree", "max_iter": "--max-iter"}
                raise InputError(f"{opt[key]}: applies to {kind}, which is not among --models")
            options.setdefault(kind, {}).setdefault(key, value)
    cols = {"u": input_col, "y": output_col}
    datas = list(data)
    validates = list(validate or [])
    frames = [read.read(p, cols, min_samples=10) for p in datas]
    df = frames[0]
    dt = df.attrs.get("dt")
    from hystctl.signals.sampling import format_dts, same_dt

    held = None
    vframes = [read.read(p, cols, min_samples=2) for p in validates]
    for p, f in zip(datas[1:] + validates, frames[1:] + vframes, strict=True):
        other = f.attrs.get("dt")
        if dt is not None and other is not None and not same_dt(dt, other):
            a, b = format_dts(dt, other)
            raise InputError(f"--data/--validate: {p} is sampled every {b} s, {datas[0]} every "
                             f"{a} s; compare takes recordings of one sample time")
    if len(vframes) == 1 and len(frames) == 1:
        held = (vframes[0]["u"].to_numpy(), vframes[0]["y"].to_numpy())
    elif vframes:
        held = [(f["u"].to_numpy(), f["y"].to_numpy()) for f in vframes]
    more = [(f["u"].to_numpy(), f["y"].to_numpy()) for f in frames[1:]]
    data = datas[0] if len(datas) == 1 else ", ".join(str(p) for p in datas)
    validate = (validates[0] if len(validates) == 1 else
                ", ".join(str(p) for p in validates) if validates else None)

    from hystctl.identify.compare import compare as run_compare
    from hystctl.models import Signal

    names = df.attrs["names"]
    result = run_compare(kinds, df["u"].to_numpy(), df["y"].to_numpy(), dt=dt, validate=held,
                         split=split, warmup=warmup, options=options, n_operators=operators,
                         keep_going=keep_going, seed=seed, more=more or None,
                         input=Signal(names["u"], input_unit),
                         output=Signal(names["y"], output_unit))

    con = console()
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(f"families ranked by held-out error: {data}"), title_justify="left")
    for name in ("rank", "family", "params", "held rms%", "held max%", "fit rms%", "fit max%",
                 "fit s", "inverse"):
        t.add_column(name, justify="left" if name == "family" else "right",
                     no_wrap=name == "family")
    for c in result.candidates:
        if c.status != "ok":
            t.add_row("", c.kind, "", "failed", "", "", "", "", "")
            continue
        t.add_row(str(c.rank), c.label, str(c.n_parameters), _pct(c.held["rms_pct"]),
                  _pct(c.held["max_pct"]), _pct(c.fit.rms_pct), _pct(c.fit.max_pct),
                  f"{c.fit.seconds:.2g}", "yes" if c.invertible else "no")
    t.caption = escape(f"% of the measured output's peak-to-peak range; {result.held_out}; "
                       f"{result.n_train} training samples, {result.n_scored} scored")
    t.caption_justify = "left"
    con.print(t)
    best = result.best
    con.print(f"best by held-out rms error: {best.label} ({best.held['rms_pct']:.4g} %)")
    for c in result.candidates:
        if c.status != "ok":
            con.print(escape(f"{c.kind}: failed: {c.note}"))
        elif not c.invertible:
            con.print(escape(f"no inverse: {c.why_not}"))
    if out is None:
        return
    from hystctl.report.compare import write_comparison

    source = ({"file": str(datas[0])} if len(datas) == 1 else
              {"files": [str(p) for p in datas]})
    source.update({"input": input_col, "output": output_col, **read.record()})
    blocks = {}
    for c in result.candidates:
        if c.fit is None:
            continue
        b = c.fit.to_dict()
        b["data"] = dict(source)
        b["held_out"] = {"scheme": result.held_out, "n": result.n_scored,
                         **({"file": str(validates[0])} if len(validates) == 1 else
                            {"files": [str(p) for p in validates]} if validates else {}),
                         **{k: float(v) for k, v in c.held.items()}}
        blocks[c.kind] = b
    write_comparison(result, out, fit_blocks=blocks, unit_u=input_unit, unit_y=output_unit)
    con.print(f"wrote {out} (compare.csv, compare.md, loops.png, models/)")
