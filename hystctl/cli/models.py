"""Model commands: ``identify``, ``predict``, ``invert``."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from hystctl.cli.app import (
    Constraint,
    Direction,
    Force,
    InvertMethod,
    Method,
    ModelKind,
    NoFigures,
    app,
    console,
    exit_interrupted,
    guard_output,
    handle_errors,
    print_note,
    stoppable,
)
from hystctl.errors import HystctlError, InputError

__all__ = ["identify", "predict", "invert"]


# -- helpers ----------------------------------------------------------------------------------
def _check_out(path: Path, option: str = "--out", *, not_same_as: Path | None = None,
               inputs: dict[str, Path] | None = None, force: bool = False) -> Path:
    """Fail before any work when ``path`` cannot be written or would replace an input.

    Then :func:`hystctl.cli.app.guard_output`: an existing file only with ``--force``, never a
    device, FIFO or socket, an input never (hard links included), a folder that can really
    be written. Returns the file to write (a symlink's target: links are written through).
    """
    from hystctl.rundir.guards import check_name

    check_name(path, option=option)
    if path.is_dir():
        raise InputError(f"{option}: {path} is a directory; give a file name")
    if not path.parent.is_dir():
        raise InputError(f"{option}: folder {str(path.parent)!r} of {path} does not exist")
    named = dict(inputs or {})
    if not_same_as is not None:
        named.setdefault("the input file", not_same_as)
    for what, other in named.items():
        if other is not None and path.resolve() == Path(other).resolve():
            shown = what if what == "the input file" else f"the {what} file"
            raise InputError(f"{option}: {path} is {shown}; write the result to another file")
    # writable? found by really creating a file there (a read-only mount, an ACL), with the
    # cause named, and an existing file checked for --force: guard_output
    every = {k: v for k, v in named.items() if v is not None}
    return guard_output(path, inputs=every, force=force, option=option)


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

    if d.get("kind") == "crpi":
        # eq. 9: the voltage and load parts as tables, the network in one line
        out = [*_param_tables({**d["h1"], "notes": "H1, voltage hysteresis (eq. 6)"}),
               *_param_tables({**d["h2"], "notes": "H2, load hysteresis (eq. 7)"})]
        if d.get("coupling"):
            out.extend(_param_tables(d["coupling"]))
        return out
    if d.get("kind") == "coupling":
        n = len(d["hidden"]["biases"])
        t = Table(show_header=False, box=None, title=escape(
            f"coupling network lambda(u, F) (eq. 8): 2 inputs, {n} logistic hidden units, "
            "linear output"), title_justify="left")
        t.add_row("output bias", _fmt(float(d["output_layer"]["bias"])))
        return [t]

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
    if isinstance(d.get("static"), dict) and isinstance(d.get("dynamics"), dict):
        from hystctl.cli.dynamics import dynamics_tables  # a Hammerstein model (issue 12)

        tables.extend(_param_tables(d["static"]) + dynamics_tables(d))
    return tables


def _save_and_show(con, result, out: Path, block: dict, rows: list) -> None:
    """Write the fitted model (with its fit record ``block``) to ``out``, then print its
    parameters and its error table."""
    from hystctl.files.modelfile import save_model

    try:
        save_model(result.model_, out, fit=block)
    except OSError as exc:
        raise InputError(f"--out: {out}: cannot write: {exc.strerror or exc}") from None
    for t in _model_tables(result.model_):
        con.print(t)
    con.print(_fit_table(result, rows))


def _fit_table(result, rows: list | None = None):
    """The fit errors: one row per scored part (identification, held-out parts)."""
    from rich.markup import escape
    from rich.table import Table

    unit = result.model_.output.unit
    t = Table(title="fit", title_justify="left")
    for name in ("data", "samples", "rms %", "max %", f"rms {unit}".strip(),
                 f"max {unit}".strip()):
        t.add_column(name, justify="left" if name == "data" else "right")
    if rows is None:
        rows = [("identification", result.n_samples, result, "")]
    for label, n, e, _ in rows:
        get = (lambda k, e=e: getattr(e, k)) if not isinstance(e, dict) else e.__getitem__
        t.add_row(escape(label), str(n), f"{get('rms_pct'):.4g}", f"{get('max_pct'):.4g}",
                  _fmt(get("rms")), _fmt(get("max_abs")))
    # a network's training (the coupling model) solves no linear system: no condition number
    cond = (f", condition number {result.cond:.3g}" if math.isfinite(result.cond)
            else ", no linear regressor (no condition number)")
    caption = (
        f"% of the measured output's peak-to-peak range over the scored samples; method "
        f"{result.method}{cond}, {result.seconds:.3g} s"
        + (f"; {result.notes}" if result.notes else "")
    )
    t.caption = escape(caption)
    t.caption_justify = "left"
    return t


@dataclass
class _ReadOptions:
    """How data files are read (the same for --data and --validate)."""

    sample_rate: float | None = None
    time: str | None = None
    decimal: str = "auto"
    delimiter: str = "auto"
    encoding: str = "utf-8"
    time_unit: str = "s"
    start: float | None = None
    stop: float | None = None

    def record(self) -> dict:
        """The non-default options, for the model file's ``fit.data`` block."""
        d = {}
        for k, default in (("time", None), ("sample_rate", None), ("decimal", "auto"),
                           ("delimiter", "auto"), ("encoding", "utf-8"), ("time_unit", "s"),
                           ("start", None), ("stop", None)):
            v = getattr(self, k)
            if v != default:
                d[k] = float(v) if isinstance(v, int | float) else v
        return d


def _read_io(path: Path, cols: dict[str, str], opts: _ReadOptions, min_samples: int = 2):
    from hystctl.files.datafile import read_table

    labels = {"u": "--input", "y": "--output", "t": "--time", "F": "--load"}
    df = read_table(path, columns=cols, sample_rate=opts.sample_rate, time=opts.time,
                    min_samples=min_samples, labels=labels, decimal=opts.decimal,
                    delimiter=opts.delimiter, encoding=opts.encoding,
                    time_unit=opts.time_unit, start=opts.start, stop=opts.stop)
    names = df.attrs["names"]
    seen: dict[str, str] = {}
    for key, option in (("t", "--time"), ("u", "--input"), ("F", "--load"), ("y", "--output")):
        if key in names:
            if names[key] in seen:
                raise InputError(
                    f"{seen[names[key]]} and {option}: both select column {names[key]!r} of "
                    f"{path}; they must be different columns (identifying a column against "
                    "itself fits the identity)"
                )
            seen[names[key]] = option
    return df


def _warmup_samples(df, seconds: float | None, path: Path) -> int:
    """``--warmup SECONDS`` as a number of leading samples of ``df``."""
    if not seconds:
        return 0
    import math

    import numpy as np

    if not math.isfinite(seconds) or seconds < 0:
        raise InputError(f"--warmup: must be a duration >= 0 s, got {seconds!r}")
    if "t" not in df:
        raise InputError("--warmup: a warm-up in seconds needs the time axis; give --time "
                         "COLUMN or --sample-rate HZ")
    t = df["t"].to_numpy()
    k = int(np.searchsorted(t, t[0] + seconds, side="left"))
    if k >= t.size:
        raise InputError(f"--warmup: {seconds:g} s is not shorter than the record of {path} "
                         f"({t[-1] - t[0]:g} s from t = {t[0]:g} s); nothing would be scored")
    return k


def _split_index(df, fraction: float | None, warmup: int, path: Path) -> int | None:
    """``--split FRACTION``: the first held-out sample (by time when ``t`` is known)."""
    if fraction is None:
        return None
    import numpy as np

    if not 0.0 < fraction < 1.0:
        raise InputError(f"--split: must be a fraction between 0 and 1 (training part), got "
                         f"{fraction!r}")
    n = len(df)
    if "t" in df:
        t = df["t"].to_numpy()
        k = int(np.searchsorted(t, t[0] + fraction * (t[-1] - t[0]), side="left"))
    else:
        k = int(round(fraction * n))
    if k <= warmup or k >= n:
        part = "training samples after the warm-up" if k <= warmup else "held-out samples"
        raise InputError(f"--split: {fraction:g} of {path} leaves no {part} (split at sample "
                         f"{k} of {n}, warm-up {warmup})")
    return k


def _where(df, first: int, last: int) -> str:
    """``samples a..b (t = x..y s)`` of a table, for the scored-samples line."""
    text = f"samples {first}..{last}"
    if "t" in df:
        t = df["t"].to_numpy()
        text += f" (t = {t[first]:.10g}..{t[last]:.10g} s)"
    return text


def _sample_error(exc, df, path: Path, option: dict[str, str]):
    """A too-large sample found by the fit, named by file, option, column and time."""
    from hystctl.errors import DataError

    key = "u" if exc.role == "input" else "y"
    i = exc.index
    when = f", t = {df['t'].to_numpy()[i]:g} s" if "t" in df else ""
    row = df.attrs.get("first_row", 0) + i
    tail = exc.message.split(" is ", 1)[1]
    return DataError(f"{path}: {option[key]} column {df.attrs['names'][key]!r}: sample {i} "
                     f"(data row {row}{when}) is {tail}")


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
    str | None, typer.Option("--time", help="Time column (strictly increasing; see --time-unit).")
]
LoadCol = Annotated[
    str | None,
    typer.Option("--load", help="Load column (N): the second input of a model of voltage and "
                 "load (crpi, coupling: piezo eqs. 8, 9)."),
]


class Training(StrEnum):
    """How the coupling network is trained (hystctl.identify.network)."""

    lbfgs = "lbfgs"
    sdbp = "sdbp"


#: model kinds with a second input, the load (the registry's tag "load")
def _load_kinds() -> tuple[str, ...]:
    from hystctl.models.catalog import MODELS
    return tuple(MODELS.kinds("load"))


class Regularize(StrEnum):
    """How a one-recording crpi fit is regularized (hystctl.identify.crpi)."""

    gcv = "gcv"
    none = "none"


class DecimalSep(StrEnum):
    """Decimal separator of a text table."""

    auto = "auto"
    point = "."
    comma = ","


class FieldSep(StrEnum):
    """Field separator of a text table."""

    auto = "auto"
    comma = ","
    semicolon = ";"
    tab = "tab"
    space = "space"
    pipe = "|"


class TimeUnit(StrEnum):
    """Unit of the time column."""

    s = "s"
    ms = "ms"
    us = "us"
    ns = "ns"
    min = "min"


class InitialState(StrEnum):
    """Operator states before the first sample (hystctl.identify.initial)."""

    zero = "zero"
    input = "input"
    estimate = "estimate"


Decimal = Annotated[
    DecimalSep,
    typer.Option("--decimal", help="Decimal separator of a text file: auto (from the first "
                 "rows; a field written the other way is an error), '.' or ','."),
]
Delimiter = Annotated[
    FieldSep, typer.Option("--delimiter", help="Field separator of a text file (auto: tab, "
                           "';', ',', else white space).")
]
Encoding = Annotated[
    str, typer.Option("--encoding", help="Text encoding, e.g. utf-8, cp1252, latin-1.")
]
TimeUnitOpt = Annotated[
    TimeUnit, typer.Option("--time-unit", help="Unit of the --time column (converted to s).")
]
Start = Annotated[
    float | None, typer.Option("--start", help="Keep samples with t >= START (s).")
]
Stop = Annotated[
    float | None, typer.Option("--stop", help="Keep samples with t < STOP (s).")
]
Warmup = Annotated[
    float | None,
    typer.Option("--warmup", help="Seconds at the start the model runs over but that are "
                 "neither fitted nor scored (the operators' memory settles)."),
]
InitialStateOpt = Annotated[
    InitialState,
    typer.Option("--initial-state", help="Operator states before the first sample: zero "
                 "(the papers'), input (relaxed at the first input), estimate (least squares "
                 "on the warm-up, else on the first samples)."),
]


# -- several recordings -----------------------------------------------------------------------
def _held_recordings(paths, cols, opts, kind, needs_dt, warmups, init):
    """``[(Recording, frame)]`` of the held-out files (each with its own warm-up, s)."""
    from hystctl.identify.recordings import Recording

    out = []
    for path, warmup in zip(paths, warmups or [None] * len(paths), strict=True):
        vdf = _read_io(path, cols, opts, min_samples=2)
        vdt = _dt(vdf, kind, needs_dt, path)
        v_warm = _warmup_samples(vdf, warmup, path)
        out.append((Recording(vdf["u"].to_numpy(), vdf["y"].to_numpy(), vdt, v_warm, init,
                              str(path)), vdf))
    return out


def _held_out_rows(model, vrecs, init) -> tuple[dict, list]:
    """The ``fit.validation`` block and the table rows of the held-out recordings.

    One file keeps the block of one (``file``, ``first_scored``, errors); several give the
    errors per file under ``recordings`` and over all of them together beside.
    """
    from hystctl.identify.recordings import score_recordings

    per, overall = score_recordings(model, [r for r, _ in vrecs])
    rows = [(f"held out ({e['name']})", e["n"], e, _where(vdf, e["first_scored"], len(vdf) - 1))
            for e, (_, vdf) in zip(per, vrecs, strict=True)]
    one = {k: v for k, v in per[0].items() if k != "name"}
    if len(per) == 1:
        return {"file": per[0]["name"], "initial_state": init, **one}, rows
    rows.append(("held out (all files)", overall["n"], overall, ""))
    return {"initial_state": init, "recordings": [
        {"file": e["name"], **{k: v for k, v in e.items() if k != "name"}} for e in per],
        **overall}, rows


def _identify_many(con, kind, datas, validates, cols, out, *, opts, thresholds, operators,
                   constraint, direction, warmup, initial_state, units, refused,
                   no_figures=False):
    """``identify --data A --data B ...``: one model over several recordings
    (:func:`hystctl.identify.recordings.fit_recordings`)."""
    from hystctl.files.modelfile import model_class
    from hystctl.identify.recordings import KINDS, Recording, fit_recordings
    from hystctl.models import Signal

    if refused:
        raise InputError(f"{', '.join(refused)}: a fit over several recordings (--data given "
                         f"{len(datas)} times) is a least-squares fit from each recording's "
                         "own state; hold data out with --validate FILE (repeatable)")
    if kind not in KINDS:
        raise InputError(f"--data: several recordings are fitted for --model "
                         f"{', '.join(KINDS)}; --model {kind} is fitted from one recording")
    needs_dt = model_class(kind).needs_dt
    data_warm, val_warm = warmup
    recs, frames = [], []
    for path, w in zip(datas, data_warm or [None] * len(datas), strict=True):
        df = _read_io(path, cols, opts, min_samples=10)
        dt = _dt(df, kind, needs_dt, path)
        recs.append(Recording(df["u"].to_numpy(), df["y"].to_numpy(), dt,
                              _warmup_samples(df, w, path), initial_state, str(path)))
        frames.append(df)
    vrecs = _held_recordings(validates, cols, opts, kind, needs_dt, val_warm, initial_state)
    names = frames[0].attrs["names"]
    result = fit_recordings(kind, recs, thresholds=thresholds, n_operators=operators,
                            constraint=constraint, direction=direction,
                            input=Signal(names["u"], units[0]),
                            output=Signal(names["y"], units[1]))
    block = result.to_dict()
    block["data"] = {"files": [str(p) for p in datas], "input": cols["u"],
                     "output": cols["y"], **opts.record()}
    if data_warm:
        block["data"]["warmup_s"] = [float(w) for w in data_warm]
    rows = [(f"identification ({e['name']})", e["n"], e,
             _where(df, e["first_scored"], len(df) - 1))
            for e, df in zip(result.recordings, frames, strict=True)]
    rows.append(("identification (all files)", result.n_samples, result, ""))
    if vrecs:
        block["validation"], held_rows = _held_out_rows(result.model_, vrecs, initial_state)
        rows.extend(held_rows)
    _save_and_show(con, result, out, block, rows)
    con.print(f"one {kind} model over {len(recs)} recordings, each run from its own initial "
              f"state ({initial_state}) after its own warm-up ("
              + ", ".join(f"{r.warmup} samples" for r in recs)
              + "); their scored samples stacked into one least-squares problem")
    con.print(f"wrote {out}")
    if not no_figures:
        figs = [(f"identification ({Path(r.name).name})", df, r.warmup, r.dt, state)
                for r, df, state in zip(recs, frames, result.states_, strict=True)]
        figs += [(f"held out ({Path(r.name).name})", frame, r.warmup, r.dt, initial_state)
                 for r, frame in vrecs]
        fit_figures(con, out, figs)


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
        list[Path] | None,
        typer.Option("--data", help="Data file: CSV/TSV (with or without header) or MATLAB .mat. "
                     "Repeat for one model over several recordings (pi, mpim, rdpi), each run "
                     "from its own initial state and warm-up; with --load-data: the "
                     "voltage-only recording of crpi.",
                     exists=True, dir_okay=False, metavar="FILE"),
    ] = None,
    input_col: Annotated[
        str | None, typer.Option("--input", help="Input column (name, 0-based index, variable).")
    ] = None,
    output_col: Annotated[
        str | None, typer.Option("--output", help="Output column (name, 0-based index, variable).")
    ] = None,
    load_col: LoadCol = None,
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
    load_thresholds: Annotated[
        str | None,
        typer.Option("--load-thresholds", help="crpi: thresholds of the load hysteresis H2 (N), "
                     "comma separated (default 5, uniform over the load's range)."),
    ] = None,
    hidden: Annotated[
        int, typer.Option("--hidden", min=1, max=64,
                          help="crpi, coupling: hidden units of the coupling network (eq. 8).")
    ] = 6,
    training: Annotated[
        Training, typer.Option("--training", help="crpi, coupling: L-BFGS (default) or the "
                               "paper's steepest descent (eq. 12).")
    ] = Training.lbfgs,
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
        list[Path] | None,
        typer.Option("--validate", help="Held-out data file (same columns) to report errors on "
                     "(repeatable: errors per file and over all).", exists=True, dir_okay=False,
                     metavar="FILE"),
    ] = None,
    load_data: Annotated[
        Path | None,
        typer.Option("--load-data", help="crpi, the paper's procedure: a load-only recording "
                     "(u at rest) that identifies H2; --data is then the voltage-only recording "
                     "(H1) and --coupled-data the recording of both (lambda).",
                     exists=True, dir_okay=False),
    ] = None,
    coupled_data: Annotated[
        Path | None,
        typer.Option("--coupled-data", help="crpi with --load-data: the recording of voltage "
                     "and load together; the coupling network is trained on what H1 + H2 leave "
                     "of it.", exists=True, dir_okay=False),
    ] = None,
    regularize: Annotated[
        Regularize, typer.Option("--regularize", help="crpi from one recording: gcv (default: "
                                 "ridge towards the voltage-only fit, chosen by generalized "
                                 "cross-validation; confounded load directions dropped) or "
                                 "none (plain least squares, as before).")
    ] = Regularize.gcv,
    split: Annotated[
        float | None,
        typer.Option("--split", help="Train on this first fraction of the record (by time) and "
                     "report the errors on the rest, e.g. 0.5."),
    ] = None,
    warmup: Annotated[
        list[float] | None,
        typer.Option("--warmup", help="Seconds at the start the model runs over but that are "
                     "neither fitted nor scored (the operators' memory settles). Once: every "
                     "file; or once per file, in the order --data..., --validate...."),
    ] = None,
    initial_state: InitialStateOpt = InitialState.zero,
    decimal: Decimal = DecimalSep.auto,
    delimiter: Delimiter = FieldSep.auto,
    encoding: Encoding = "utf-8",
    time_unit: TimeUnitOpt = TimeUnit.s,
    start: Start = None,
    stop: Stop = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Model file to write (with --data); output folder with SPEC."),
    ] = None,
    force: Force = False,
    dynamics: Annotated[
        str | None,
        typer.Option("--dynamics", help="Also fit linear dynamics after the hysteresis "
                     "(Hammerstein): arx:NA,NB, fir:NB (e.g. arx:3,3) or auto (the order, or "
                     "none, that predicts --validate best, else the last 30 % of --data); the "
                     "Hammerstein model is written, and both models' errors printed; one that "
                     "fits worse than the static model is refused."),
    ] = None,
    no_figures: NoFigures = False,
) -> None:
    """Identify a hysteresis model from measured data and write it as a model file.

    Prints the parameters and the fit errors (rms and max, in % of the output's peak-to-peak
    range), the regressor's condition number and the fit time, and which samples were fitted
    and scored; with --validate (another recording) and --split (the end of this one) also
    the errors on held-out data, recorded in the model file's fit block.

    A recording that starts mid-history: --warmup SECONDS runs the model over the first
    seconds without fitting or scoring them; --initial-state estimate fits the operators'
    memory at the first sample too (by least squares; from the warm-up when there is one).

    Several recordings (--data repeated; pi, mpim, rdpi): one model over all of them, each
    run from its own initial state after its own warm-up, their rows stacked into one least
    squares (the signals are never joined); errors per recording and over all.

    Voltage and load (--model crpi, --load COLUMN): H1[u] + H2[F] by one regularized fit
    (the load directions H1 reproduces left out, ridge towards the voltage-only fit by
    generalized cross-validation; --regularize none: plain least squares) and the coupling
    network lambda(u, F) on its residual (piezo eqs. 6-9); what the recording cannot
    determine (confounded H1 and H2, rate terms, the coupling) is printed as warnings and
    recorded in the fit block, and held-out errors are compared with the voltage-only PI's.
    The paper's procedure: --data (voltage only) --load-data (load only) --coupled-data
    (both). --model coupling: the network alone, --output being the coupling displacement.

    Beside the model file, MODEL.png and MODEL.pdf show the measured and the model output
    against the input and the error against time, for the identification data and each
    --validate file side by side (--no-figures: none); `hystctl plot MODEL.yaml --data ...`
    redraws them.
    """
    con = console()
    if spec is not None:
        given = [name for name, v in [("--data", data or None), ("--input", input_col),
                                      ("--output", output_col), ("--model", model),
                                      ("--validate", validate or None),
                                      ("--load-data", load_data),
                                      ("--coupled-data", coupled_data)] if v is not None]
        if given:
            raise InputError(
                f"SPEC and {', '.join(given)}: give either a spec file or --data/--input/"
                "--output/--model, not both"
            )
        try:
            from hystctl.engine.track import identify_spec
        except ModuleNotFoundError as exc:
            if exc.name not in ("hystctl.engine.track",):
                raise
            raise HystctlError(
                f"{spec}: identification from a spec needs hystctl.engine.track, which is not "
                "part of this installation yet; use hystctl identify --data FILE --input COL "
                "--output COL --model KIND --out MODEL.yaml",
                exit_code=1,
            ) from None
        out_dir = out if out is not None else Path("runs") / spec.stem / "identify"
        try:
            with stoppable():
                result = identify_spec(spec, out, force=force, on_note=print_note)
        except KeyboardInterrupt as exc:
            raise exit_interrupted(exc, f"{out_dir} holds no half result (the earlier one, if "
                                   "any, or none)") from None
        for t in _model_tables(result.model_):
            con.print(t)
        con.print(_fit_table(result))
        con.print(f"scored: {result.n_samples} samples after a warm-up of {result.warmup} "
                  f"samples run, not fitted; initial state {result.initial_state} (which "
                  "samples: fit.json, region.scored)")
        return

    datas = list(data or [])
    validates = list(validate or [])
    data = datas[0] if datas else None
    warmups = list(warmup or [])
    if len(warmups) > 1 and len(warmups) != len(datas) + len(validates):
        raise InputError(f"--warmup: given {len(warmups)} times; give it once (every file) or "
                         f"once per file ({len(datas)} --data and {len(validates)} --validate, "
                         "in that order)")
    data_warm = warmups[:len(datas)] if len(warmups) > 1 else warmups * len(datas)
    val_warm = warmups[len(datas):] if len(warmups) > 1 else warmups * len(validates)
    warmup = data_warm[0] if data_warm else None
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
    named = {f"--data {p}" if len(datas) > 1 else "--data": p for p in datas}
    named.update({f"--validate {p}" if len(validates) > 1 else "--validate": p
                  for p in validates})
    named.update({"--load-data": load_data, "--coupled-data": coupled_data})
    _check_out(out, inputs=named, force=force)
    two = model.value in _load_kinds()
    if (load_data is None) != (coupled_data is None):
        raise InputError("--load-data and --coupled-data: the paper's procedure takes both (H1 "
                         "from --data, H2 from --load-data, lambda from --coupled-data); give "
                         "both or neither")
    if load_data is not None and model.value != "crpi":
        raise InputError(f"--load-data/--coupled-data: the paper's separate-experiment "
                         f"procedure identifies --model crpi, not {model.value}")
    if len(datas) > 1 and (two or load_data is not None):
        raise InputError(f"--data: --model {model.value} is fitted from one recording (or, "
                         "with --load-data and --coupled-data, from one recording of each "
                         "kind); give --data once")
    if two and load_col is None:
        raise InputError(f"--load: --model {model.value} is a model of voltage and load; give "
                         "--load COLUMN (the load in N)")
    if not two and load_col is not None:
        raise InputError(f"--load: --model {model.value} has one input (--input); a load "
                         f"column is for --model {' or '.join(_load_kinds())}")
    if not two and load_thresholds is not None:
        raise InputError("--load-thresholds: only --model crpi has a load hysteresis")
    if two:
        _identify_two_inputs(
            con, model.value, data, input_col, load_col, output_col, out,
            thresholds=thresholds, load_thresholds=load_thresholds, operators=operators,
            hidden=hidden, training=training.value, seed=seed, validates=validates,
            split=split, method=method, constraint=constraint, direction=direction,
            warmup=warmup, initial_state=initial_state, regularize=regularize.value,
            load_data=load_data, coupled_data=coupled_data,
            units=(input_unit, output_unit),
            opts=_ReadOptions(sample_rate=sample_rate, time=time, decimal=decimal.value,
                              delimiter=delimiter.value, encoding=encoding,
                              time_unit=time_unit.value, start=start, stop=stop),
            no_figures=no_figures)
        return
    if operators is not None and thresholds is not None:
        raise InputError("--operators and --thresholds: give one of them, not both")
    from hystctl.resources import limit

    cap = int(limit("fit_operators", error=InputError))
    if operators is not None and operators > cap:
        raise InputError(f"--operators: {operators} is above the limit of {cap} operators (the "
                         "fit's time grows with their square; hundreds are already numerically "
                         "rank deficient on measured inputs; HYSTCTL_MAX_FIT_OPERATORS raises it)")
    thr = _parse_thresholds(thresholds) if thresholds is not None else None
    if thr is not None and len(thr) > cap:
        raise InputError(f"--thresholds: {len(thr)} thresholds is above the limit of {cap} "
                         "operators (HYSTCTL_MAX_FIT_OPERATORS raises it)")
    if dynamics is not None:  # a malformed order is refused before any work
        from hystctl.identify.hammerstein import parse_dynamics

        parse_dynamics(dynamics)
    if split is not None and not 0.0 < split < 1.0:
        raise InputError(f"--split: must be a fraction between 0 and 1 (training part), got "
                         f"{split!r}")
    if method is not Method.lsq and (warmup or initial_state is not InitialState.zero):
        raise InputError(f"--warmup/--initial-state: --method {method.value} fits from the "
                         "papers' zero state over every sample; use --method lsq")

    from hystctl.files.modelfile import model_class
    from hystctl.models import Signal

    kind = model.value
    needs_dt = model_class(kind).needs_dt
    cols = {"u": input_col, "y": output_col}
    opts = _ReadOptions(sample_rate=sample_rate, time=time, decimal=decimal.value,
                        delimiter=delimiter.value, encoding=encoding,
                        time_unit=time_unit.value, start=start, stop=stop)
    signals = (input_unit, output_unit)
    if len(datas) > 1:
        _identify_many(con, kind, datas, validates, cols, out, opts=opts, thresholds=thr,
                       operators=operators, constraint=constraint.value,
                       direction=direction.value, warmup=(data_warm, val_warm),
                       initial_state=initial_state.value, units=signals,
                       refused=[name for name, bad in (
                           ("--split", split is not None), ("--dynamics", dynamics is not None),
                           ("--method", method is not Method.lsq)) if bad],
                       no_figures=no_figures)
        return
    df = _read_io(data, cols, opts, min_samples=10)
    dt = _dt(df, kind, needs_dt, data)
    names = df.attrs["names"]
    n_warm = _warmup_samples(df, warmup, data)
    cut = _split_index(df, split, n_warm, data)
    vdf = None
    vrecs = _held_recordings(validates, cols, opts, kind, needs_dt, val_warm,
                             initial_state.value)
    if len(validates) == 1:  # the Hammerstein rows below take the one held-out file
        vdf, vdt, v_warm = vrecs[0][1], vrecs[0][0].dt, vrecs[0][0].warmup


    from hystctl.errors import InputError as _InputError
    from hystctl.identify import SampleError, fit, predict

    u_all, y_all = df["u"].to_numpy(), df["y"].to_numpy()
    u, y = (u_all, y_all) if cut is None else (u_all[:cut], y_all[:cut])
    try:
        result = fit(
            kind, u, y,
            thresholds=thr, n_operators=operators, method=method.value,
            constraint=constraint.value, dt=dt, seed=seed,
            input=Signal(names["u"], input_unit), output=Signal(names["y"], output_unit),
            direction=direction.value, warmup=n_warm, initial_state=initial_state.value,
        )
    except SampleError as exc:
        raise _sample_error(exc, df, data, {"u": "--input", "y": "--output"}) from None
    except _InputError as exc:
        if exc.message.startswith("warmup:"):
            raise InputError(f"--warmup: {warmup:g} s = {exc.message[len('warmup: '):]}"
                             ) from None
        raise
    block = result.to_dict()
    block["data"] = {"file": str(data), "input": input_col, "output": output_col,
                     **opts.record()}
    if "decimal" in df.attrs:  # how the text file was read (detected or given)
        block["data"]["read_as"] = {"decimal": df.attrs["decimal"],
                                    "delimiter": df.attrs["delimiter"]}
    if warmup:
        block["data"]["warmup_s"] = float(warmup)
    rows = [("identification", result.n_samples, result, _where(df, n_warm, len(u) - 1))]
    if cut is not None:
        held = predict(result.model_, u_all, y_all, dt=dt, warmup=cut, initial_state=result.state_)
        h = {**{k: float(v) for k, v in held.errors.items()}, "n": int(len(u_all) - cut)}
        block["split"] = {"fraction": float(split), "first": int(cut),
                          **({"t_first": float(df["t"].iloc[cut])} if "t" in df else {}), **h}
        rows.append(("held out (split)", h["n"], h, _where(df, cut, len(u_all) - 1)))
    if vrecs:
        block["validation"], held_rows = _held_out_rows(result.model_, vrecs,
                                                        initial_state.value)
        rows.extend(held_rows)

    if dynamics is not None:  # a Hammerstein model beside the static one (issue 12)
        from hystctl.cli.dynamics import hammerstein_rows

        result, rows, block = hammerstein_rows(
            dynamics, kind=kind, static=result, rows=rows, block=block, u=u, y=y,
            u_all=u_all, y_all=y_all, cut=cut, vdf=vdf, vdt=vdt if vdf is not None else None,
            v_warm=v_warm if vdf is not None else 0, dt=df.attrs.get("dt"), thresholds=thr,
            operators=operators, warmup=n_warm, initial_state=initial_state.value,
            method=method.value, signals=(Signal(names["u"], input_unit),
                                          Signal(names["y"], output_unit)),
            direction=direction.value, where=lambda a, b: _where(df, a, b))
    _save_and_show(con, result, out, block, rows)
    init = {"zero": "zero (the papers')", "input": "relaxed at the first input",
            "estimate": "estimated" + (" from the warm-up" if n_warm else
                                       " from the first samples"), "given": "given"}
    con.print(f"scored: {rows[0][3]}; warm-up {n_warm} samples"
              + (f" ({warmup:g} s)" if warmup else "")
              + f" run, not fitted; initial state {init[result.initial_state]}"
              + (f"; held out from sample {cut}" if cut is not None else ""))
    con.print(f"wrote {out}")
    if not no_figures:
        recs = [("identification", df, n_warm, dt, result.state_)]
        recs += [(f"held out ({Path(r.name).name})", frame, r.warmup, r.dt, initial_state.value)
                 for r, frame in vrecs]
        fit_figures(con, out, recs)


def fit_figures(con, out: Path, recs) -> None:
    """``MODEL.png/.pdf`` beside the model file (:func:`hystctl.report.draw.draw_model`).

    ``recs``: ``(label, frame, warm-up samples, dt, initial state)`` per recording, the frames
    as read (columns ``u``, ``y``, optionally ``F`` and ``t``).
    """
    from hystctl.report.draw import draw_model
    from hystctl.report.fit_figures import FitRecord

    records = []
    for label, frame, warm, dt, init in recs:
        u = frame["u"].to_numpy()
        if "F" in frame:
            import numpy as np

            u = np.column_stack([u, frame["F"].to_numpy()])
        records.append(FitRecord(label, u, frame["y"].to_numpy(),
                                 frame["t"].to_numpy() if "t" in frame else None, dt=dt,
                                 warmup=int(warm), initial_state=init))
    drew = draw_model(out, records)
    con.print("figures: " + ", ".join(str(p) for p in drew.files))


def _identify_two_inputs(con, kind, data, input_col, load_col, output_col, out, *, thresholds,
                         load_thresholds, operators, hidden, training, seed, validates, split,
                         method, constraint, direction, warmup, initial_state, units, opts,
                         regularize="gcv", load_data=None, coupled_data=None,
                         no_figures=False):
    """``identify --model crpi|coupling --load COL`` (:mod:`hystctl.identify.crpi`)."""
    fixed = [name for name, bad in (
        ("--method", method is not Method.lsq), ("--constraint", constraint is not Constraint.none),
        ("--direction", direction is not Direction.forward), ("--warmup", bool(warmup)),
        ("--initial-state", initial_state is not InitialState.zero)) if bad]
    if fixed:
        raise InputError(f"{', '.join(fixed)}: --model {kind} is fitted by least squares from "
                         "the zero state, forward (voltage and load -> displacement); leave "
                         "them at their defaults")
    if kind == "coupling" and (thresholds or load_thresholds or operators):
        raise InputError("--thresholds/--load-thresholds/--operators: the coupling network "
                         "has no operators; use --hidden")
    if load_data is not None and split is not None:
        raise InputError("--split: the paper's procedure (--load-data, --coupled-data) fits "
                         "three whole recordings; hold data out with --validate FILE")
    from hystctl.identify import fit, fit_coupling, fit_crpi
    from hystctl.identify.crpi import fit_crpi_separate
    from hystctl.models import Signal
    from hystctl.signals.sampling import format_dts, same_dt

    cols = {"u": input_col, "F": load_col, "y": output_col}
    thr = _parse_thresholds(thresholds) if thresholds else None
    lthr = _parse_thresholds(load_thresholds) if load_thresholds else None
    in_unit, out_unit = units
    if load_data is not None:
        vdf0 = _read_io(data, {"u": input_col, "y": output_col}, opts, min_samples=10)
        ldf = _read_io(load_data, {"F": load_col, "y": output_col}, opts, min_samples=10)
        df = _read_io(coupled_data, cols, opts, min_samples=10)
        dt = _dt(df, kind, True, coupled_data)
        for path, frame in ((data, vdf0), (load_data, ldf)):
            other = _dt(frame, kind, True, path)
            if not same_dt(other, dt):
                a, b = format_dts(other, dt)
                raise InputError(f"--sample-rate/--time: {path} is sampled every {a} s, "
                                 f"{coupled_data} every {b} s; the rate-dependent parts take "
                                 "one sample time")
        cut = None
    else:
        df = _read_io(data, cols, opts, min_samples=10)
        dt = _dt(df, kind, kind == "crpi", data)
        cut = _split_index(df, split, 0, data)
    names = df.attrs["names"]
    u_all, f_all, y_all = (df[c].to_numpy() for c in ("u", "F", "y"))
    sl = slice(None, cut)
    sig_u = Signal(names["u"], in_unit or "V")
    sig_f = Signal(names["F"], "N")
    sig_y = Signal(names["y"], out_unit)
    common = dict(thresholds=thr, load_thresholds=lthr, n_operators=operators or 7,
                  n_hidden=hidden, training=training, seed=seed, input=sig_u, load=sig_f,
                  output=sig_y)
    if load_data is not None:
        result = fit_crpi_separate((vdf0["u"].to_numpy(), vdf0["y"].to_numpy()),
                                   (ldf["F"].to_numpy(), ldf["y"].to_numpy()),
                                   (u_all, f_all, y_all), dt=dt, **common)
    elif kind == "crpi":
        result = fit_crpi(u_all[sl], f_all[sl], y_all[sl], dt=dt, regularize=regularize,
                          **common)
    else:
        result = fit_coupling(u_all[sl], f_all[sl], y_all[sl], n_hidden=hidden,
                              training=training, seed=seed, output=sig_y)
    from hystctl.identify.crpi import score_against_pi

    # the simplest model beside it: the voltage-only PI on the same (coupled) samples
    baseline = None
    if kind == "crpi":
        baseline = fit("pi", u_all[sl], y_all[sl], input=sig_u, output=sig_y).model_

    def score(frame, first=0):  # the model's errors on a frame with u, F, y
        return score_against_pi(result.model_, baseline, *(frame[c].to_numpy() for c in
                                                           ("u", "F", "y")), dt=dt,
                                first=first)

    block = result.to_dict()
    if load_data is not None:
        block["data"] = {"file": str(coupled_data), "voltage_only": str(data),
                         "load_only": str(load_data), "input": input_col, "load": load_col,
                         "output": output_col, **opts.record()}
        rows = [(e["name"], e["n"], e, "") for e in result.recordings]
    else:
        block["data"] = {"file": str(data), "input": input_col, "load": load_col,
                         "output": output_col, **opts.record()}
        rows = [("identification", result.n_samples, result,
                 _where(df, 0, (cut or len(df)) - 1))]
    held = []
    if cut is not None:
        h = score(df, cut)
        block["split"] = {"fraction": float(split), "first": int(cut), **h}
        rows.append(("held out (split)", h["n"], h, _where(df, cut, len(df) - 1)))
        held.append(("the split", h))
    vblocks, vframes = [], []
    for path in validates:
        vdf = _read_io(path, cols, opts, min_samples=2)
        _dt(vdf, kind, kind == "crpi", path)
        vframes.append((path, vdf))
        h = score(vdf)
        vblocks.append({"file": str(path), **h})
        rows.append((f"held out ({path})", h["n"], h, _where(vdf, 0, len(vdf) - 1)))
        held.append((str(path), h))
    if vblocks:
        block["validation"] = vblocks[0] if len(vblocks) == 1 else {"recordings": vblocks}
    warnings = list(result.warnings)
    for where, h in held:  # never worse than the simplest model, silently
        if "warning" in h:
            warnings.append(f"held out ({where}): {h.pop('warning')}")
    if warnings:
        block["warnings"] = warnings
    _save_and_show(con, result, out, block, rows)
    from rich.markup import escape

    for w in warnings:
        con.print(escape(f"warning: {w}"), style="bold yellow")
    if load_data is not None:
        con.print(f"H1 from {data}, H2 from {load_data}, lambda from {coupled_data} (the "
                  "paper's procedure); initial state zero (the papers')")
    else:
        con.print(f"scored: {rows[0][3]}; inputs {names['u']} and {names['F']} (load); initial "
                  "state zero (the papers')")
    con.print(f"wrote {out}")
    if not no_figures:
        recs = [("identification", df, 0, dt, "zero")]
        recs += [(f"held out ({Path(path).name})", vdf, 0, dt, "zero") for path, vdf in vframes]
        fit_figures(con, out, recs)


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
    load_col: LoadCol = None,
    sample_rate: SampleRate = None,
    time: TimeCol = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="CSV/TSV/.mat to write; without it the CSV goes to stdout."),
    ] = None,
    warmup: Warmup = None,
    initial_state: InitialStateOpt = InitialState.zero,
    decimal: Decimal = DecimalSep.auto,
    delimiter: Delimiter = FieldSep.auto,
    encoding: Encoding = "utf-8",
    time_unit: TimeUnitOpt = TimeUnit.s,
    start: Start = None,
    stop: Stop = None,
    force: Force = False,
) -> None:
    """The model's output on measured input.

    Writes the columns t (when known), the input (named as in the data file), the load (with
    --load) and the prediction, named after the model's output with a ``_pred`` suffix, for
    every sample (the warm-up included); the errors (with --output) are over the scored
    samples only. A model of voltage and load (crpi, coupling) needs --load COLUMN.
    """
    if out is not None:
        target = _check_out(out, not_same_as=data, inputs={"model": model_file}, force=force)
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
    opts = _ReadOptions(sample_rate=sample_rate, time=time, decimal=decimal.value,
                        delimiter=delimiter.value, encoding=encoding,
                        time_unit=time_unit.value, start=start, stop=stop)
    df = _read_io(data, cols, opts)
    dt = _dt(df, m.kind, getattr(m, "needs_dt", False), data)
    n_warm = _warmup_samples(df, warmup, data)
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
        f"{pred_name} in [{_fmt(y_hat.min())}, {_fmt(y_hat.max())}] {unit}"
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
            f"(max {_fmt(ab['max'])}, mean {_fmt(ab['mean'])} {unit}); scored "
            f"{_where(df, n_warm, len(u) - 1)}, warm-up {n_warm} samples; initial state {init}"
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
    force: Force = False,
) -> None:
    """Invert a model and write the inverse as a model file.

    PI: analytic (piezo eqs. 16-18); rate-dependent PI: analytic, evaluated online
    (eqs. 19-21); MPIM, generalized PI, Preisach, Bouc-Wen: exact numerical inverse. A model
    whose inverse does not exist is refused with the operator, level or input range at fault.
    """
    _check_out(out, not_same_as=model_file, force=force)
    rng = None
    if input_range is not None:
        parts = input_range.replace(",", " ").split()
        try:
            rng = tuple(float(p) for p in parts)
        except ValueError:
            rng = ()
        if len(rng) != 2 or not rng[0] < rng[1]:
            raise InputError(f"--input-range: expected LO,HI with LO < HI, got {input_range!r}")

    from hystctl.files.modelfile import load_model, save_model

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
