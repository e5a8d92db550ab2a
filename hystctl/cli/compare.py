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
    spec: Annotated[
        Path | None,
        typer.Argument(help="An identification spec (YAML: recordings:, validate:, compare:) "
                       "instead of --data/--validate/--input/--output.", exists=True,
                       dir_okay=False, show_default=False),
    ] = None,
    data: Annotated[
        list[Path] | None, typer.Option("--data", help="Data file: CSV/TSV or MATLAB .mat "
                                        "(training data; repeatable: every family, and "
                                        "hammerstein, fitted over all recordings, each from "
                                        "its own state).",
                                        exists=True, dir_okay=False, metavar="FILE")
    ] = None,
    input_col: Annotated[
        str | None, typer.Option("--input", help="Input column (name, index, variable).")
    ] = None,
    output_col: Annotated[
        str | None, typer.Option("--output", help="Output column (name, index, variable).")
    ] = None,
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
        float, typer.Option("--warmup", help="Seconds at the start of every recording run but "
                                             "not scored (held out) or fitted (training).")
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

    The static PI is always scored on the same held-out data: named among --models it is
    ranked with them, else it is shown as the reference, and when it predicts better than
    every family compared it is the one recommended, with a warning.

    SPEC, an identification spec, lists the recordings instead (each with its own file,
    columns, time axis, warm-up and initial state; docs/spec.md) and its compare: section
    the families and their options.
    """
    from hystctl.identify.compare import DEFAULT_KINDS, RATE_KINDS

    if spec is not None:
        given = [name for name, v in [
            ("--data", data or None), ("--input", input_col), ("--output", output_col),
            ("--models", models), ("--validate", validate or None), ("--split", split),
            ("--warmup", warmup or None), ("--operators", operators), ("--levels", levels),
            ("--degree", degree), ("--max-iter", max_iter), ("--set", settings or None),
            ("--keep-going", keep_going or None), ("--seed", seed or None),
            ("--input-unit", input_unit or None), ("--output-unit", output_unit or None),
            ("--time/--sample-rate/...", read.record() or None)] if v is not None]
        if given:
            raise InputError(f"SPEC and {', '.join(given)}: an identification spec says this "
                             "per recording and in its compare: section; give it there")
        _compare_spec(spec, out, force)
        return
    missing = [name for name, v in (("--data", data), ("--input", input_col),
                                    ("--output", output_col)) if not v]
    if missing:
        raise InputError(f"{', '.join(missing)}: required (hystctl compare --data FILE --input "
                         "COL --output COL --validate FILE, or hystctl compare SPEC)")
    assert data is not None and input_col is not None and output_col is not None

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
    if "rate_ridge" in options.get("rdpi", {}):
        from hystctl.identify.rate_ridge import check_choice

        check_choice(options["rdpi"]["rate_ridge"], "--set rdpi.rate_ridge")
        if len(datas) < 2:
            raise InputError("--set rdpi.rate_ridge: the rate slopes' ridge applies to an rdpi "
                             "fitted over several recordings; give --data more than once")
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

    _show(result, data)
    source = ({"file": str(datas[0])} if len(datas) == 1 else
              {"files": [str(p) for p in datas]})
    source.update({"input": input_col, "output": output_col, **read.record()})
    _write(result, out, source, validates, input_unit, output_unit)


def _write(result, out, source, validates, input_unit, output_unit) -> None:
    """``--out``: the table, the figure and every family's model file."""
    if out is None:
        return
    from hystctl.report.compare import write_comparison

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
    console().print(f"wrote {out} (compare.csv, compare.md, loops.png, models/)")


def _show(result, data) -> None:
    """Print the ranking, the reference (the static PI when not ranked), the recommendation
    and the warnings."""
    con = console()
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    from hystctl.cli.output import show_warnings

    # narrow enough for 80 columns (a pipe, a CI log): no vertical rules, the headers on two
    # lines; the numbers are never cut, a long family label folds onto a second line instead
    t = Table(title=escape(f"families ranked by held-out error: {data}"), title_justify="left",
              box=box.SIMPLE_HEAD)
    for name in ("rank", "family", "params", "held\nrms %", "held\nmax %", "fit\nrms %",
                 "fit\nmax %", "fit s", "inverse"):
        fam = name == "family"
        t.add_column(name, justify="left" if fam else "right", no_wrap=not fam,
                     overflow="fold", min_width=16 if fam else None)
    rows = list(result.candidates)
    if result.reference is not None:
        rows.append(result.reference)
    for c in rows:
        ref = c is result.reference
        label = f"{c.label} (reference)" if ref else c.label
        if c.status != "ok":
            t.add_row("", label, "", "failed", "", "", "", "", "")
            continue
        t.add_row("" if ref else str(c.rank), label, str(c.n_parameters),
                  _pct(c.held["rms_pct"]), _pct(c.held["max_pct"]), _pct(c.fit.rms_pct),
                  _pct(c.fit.max_pct), f"{c.fit.seconds:.2g}", "yes" if c.invertible else "no")
    t.caption = escape(f"% of the measured output's peak-to-peak range; {result.held_out}; "
                       f"{result.n_train} training samples, {result.n_scored} scored"
                       + ("; the reference is the static PI on the same samples, not ranked"
                          if result.reference is not None else ""))
    t.caption_justify = "left"
    con.print(t)
    best, rec = result.best, result.recommended
    con.print(f"best by held-out rms error: {best.label} ({best.held['rms_pct']:.4g} %)")
    if rec is not best:
        con.print(f"recommended: {rec.label} ({rec.held['rms_pct']:.4g} %), the static PI")
    for c in rows:
        if c.status != "ok":
            con.print(escape(f"{c.kind}: failed: {c.note}"))
        elif not c.invertible:
            con.print(escape(f"no inverse: {c.why_not}"))
        if c.status == "ok" and c.kind == "hammerstein" and " (auto: " in c.note:
            # what the training data chose for it (the held-out data only rank)
            con.print(escape(f"hammerstein: {c.note.split(' (auto: ', 1)[1].split('); ')[0]}"))
    show_warnings(con, result.warnings)


def _compare_spec(spec: Path, out: Path | None, force: bool) -> None:
    """``compare SPEC`` of an identification spec (:mod:`hystctl.spec.identification`): the
    ranking of the same ``--data``/``--validate`` flags, each recording read, warmed up and
    started as the spec says."""
    from hystctl.errors import HystctlError, SpecError
    from hystctl.files.yamlio import load_yaml
    from hystctl.identify.compare import compare as run_compare
    from hystctl.identify.compare import compare_recordings
    from hystctl.identify.recordings import Recording
    from hystctl.models import Signal
    from hystctl.signals.sampling import format_dts, same_dt
    from hystctl.spec.identification import is_identification, load_identification

    doc = load_yaml(spec, error=SpecError)
    if not is_identification(doc.data):
        raise SpecError(f"{doc.where(())}: hystctl compare SPEC takes an identification spec "
                        "(recordings: [...], validate: [...], compare: {...}; docs/spec.md)")
    loaded = load_identification(spec, doc)
    cs = loaded.spec.compare
    if cs is None:
        from hystctl.spec.identification import CompareSection

        cs = CompareSection()
    if out is not None:
        from hystctl.report.compare import check_compare_out

        check_compare_out(out, force=force)
    train_e, held_e = loaded.recordings, loaded.validate
    frames = [e.read_frame(10) for e in train_e]
    vframes = [e.read_frame(2) for e in held_e]
    dt = frames[0].attrs.get("dt")
    for e, f in zip(train_e[1:] + held_e, frames[1:] + vframes, strict=True):
        other = f.attrs.get("dt")
        if dt is not None and other is not None and not same_dt(dt, other):
            a, b = format_dts(dt, other)
            raise SpecError(f"{e.where('path')}: {e.path} is sampled every {b} s, "
                            f"{train_e[0].path} every {a} s; compare takes recordings of one "
                            "sample time")
    if not held_e and cs.split is None:
        raise SpecError(f"{loaded.where()}: validate: compare ranks the families on held-out "
                        "data; list held-out recordings under validate: (or give "
                        "compare.split for one recording)")

    def rec(e, f):
        return Recording(f["u"].to_numpy(), f["y"].to_numpy(), dt, e.warmup_samples(f),
                         e.initial_state, str(e.path))

    names = frames[0].attrs["names"]
    units = train_e[0].units
    common = dict(options=cs.options, n_operators=cs.n_operators, keep_going=cs.keep_going,
                  input=Signal(names["u"], units[0]), output=Signal(names["y"], units[1]))
    plain = (len(train_e) == 1 and len(held_e) <= 1 and not train_e[0].warmup
             and all(e.initial_state == "zero" for e in [*train_e, *held_e]))
    try:
        if plain:  # the ranking of one --data and one --validate (or a split)
            held = (None if not held_e else
                    (vframes[0]["u"].to_numpy(), vframes[0]["y"].to_numpy()))
            result = run_compare(cs.models or [], frames[0]["u"].to_numpy(),
                                 frames[0]["y"].to_numpy(), dt=dt, validate=held,
                                 split=cs.split, warmup=held_e[0].warmup if held_e else 0.0,
                                 train_warmup=train_e[0].warmup,
                                 seed=cs.seed, **common)
        else:
            if cs.split is not None:
                raise SpecError(f"{loaded.where('compare', 'split')}: compare.split: with "
                                "several recordings, or a training warm-up or initial state, "
                                "hold data out under validate:")
            result = compare_recordings(cs.models or [],
                                        [rec(e, f) for e, f in zip(train_e, frames,
                                                                   strict=True)],
                                        [rec(e, f) for e, f in zip(held_e, vframes,
                                                                   strict=True)],
                                        dt=dt, **common)
    except SpecError:
        raise
    except HystctlError as exc:
        key, sep, rest = exc.message.partition(":")
        field = {"--models": "models", "options": "options"}.get(key) if sep else None
        if field is not None:
            raise SpecError(f"{loaded.where('compare', field)}: compare.{field}:{rest}"
                            ) from None
        raise type(exc)(f"{spec}: {exc.message}") from None
    _show(result, ", ".join(str(e.path) for e in train_e))
    source = {"spec": str(spec), "files": [str(e.path) for e in train_e],
              "input": [e.cols["u"] for e in train_e], "output": [e.cols["y"] for e in train_e]}
    _write(result, out, source, [e.path for e in held_e], *units)
