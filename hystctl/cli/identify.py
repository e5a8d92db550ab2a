"""``hystctl identify``: a model from measured data (or a spec's identification runs).

Parses the options, reads the files (:class:`~hystctl.cli.options.ReadOptions`), calls
:func:`hystctl.identify.fitrecording.fit_recording` and prints what it returns
(:mod:`hystctl.cli.output`); the model file is written only at the end.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import (
    Constraint,
    Direction,
    Force,
    Method,
    ModelKind,
    NoFigures,
    app,
    console,
    exit_interrupted,
    handle_errors,
    print_note,
    stoppable,
)
from hystctl.cli.options import (
    H1Kind,
    InitialState,
    InitialStateOpt,
    LoadCol,
    ReadOptions,
    Regularize,
    Training,
    check_out,
    parse_thresholds,
    read_options,
    sample_time,
    warmup_samples,
)
from hystctl.cli.output import (
    fit_figures,
    fit_table,
    model_tables,
    sample_error,
    save_and_show,
    scored_rows,
    show_warnings,
)
from hystctl.errors import HystctlError, InputError, SpecError

__all__ = ["identify"]


def _load_kinds() -> tuple[str, ...]:
    """Model kinds with a second input, the load (the registry's tag ``load``)."""
    from hystctl.models.catalog import MODELS

    return tuple(MODELS.kinds("load"))


@app.command()
@handle_errors
@read_options()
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
                     "Repeat for one model over several recordings (every --model but crpi "
                     "and coupling), each run from its own initial state and warm-up; with "
                     "--load-data: the voltage-only recording(s) of crpi (repeated: H1 over "
                     "all of them, e.g. at different frequencies).",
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
        typer.Option("--operators", min=1,
                     help="Number of play operators, thresholds uniform over the input's "
                     "range (default without --thresholds: 5 for mpim, 7 for pi, rdpi and "
                     "gpi)."),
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
    read: ReadOptions = ReadOptions(),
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
                     "of it (lambda = theta u F when u and F move together there).",
                     exists=True, dir_okay=False),
    ] = None,
    regularize: Annotated[
        Regularize, typer.Option("--regularize", help="crpi from one recording: gcv (default: "
                                 "ridge towards the voltage-only fit, chosen by generalized "
                                 "cross-validation; confounded load directions dropped) or "
                                 "none (plain least squares, as before).")
    ] = Regularize.gcv,
    h1: Annotated[
        H1Kind, typer.Option("--h1", help="crpi: the voltage part H1, rdpi (default, eq. 6) or "
                             "pi (classical, eq. 5: rate terms fitted on one rate profile "
                             "predict other rates badly; a warning says when).")
    ] = H1Kind.rdpi,
    rate_ridge: Annotated[
        str | None,
        typer.Option("--rate-ridge", metavar="auto|none|LAMBDA",
                     help="rdpi over several recordings (--data repeated; crpi: its RDPI H1 "
                     "over several voltage-only ones): the rate slopes shrunk by a ridge "
                     "chosen by leave-one-recording-out prediction (auto, the default), "
                     "plain least squares (none) or a given ridge strength >= 0, relative to "
                     "the scaled Gram matrix's largest eigenvalue."),
    ] = None,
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
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Model file to write (with --data); output folder with SPEC."),
    ] = None,
    force: Force = False,
    dynamics: Annotated[
        str | None,
        typer.Option("--dynamics", help="Also fit linear dynamics after the hysteresis "
                     "(Hammerstein): arx:NA,NB, fir:NB (e.g. arx:3,3) or auto (the order, or "
                     "none, that predicts --validate best, else the last 30 % of --data; with "
                     "--data repeated: the last --data, fitted on the others); the "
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

    Several recordings (--data repeated; every one-input model): one model over all of them,
    each run from its own initial state after its own warm-up, their rows stacked into one
    least squares (pi, mpim, rdpi, gpi, preisach) or one output-error residual (bouc_wen,
    lugre, bouc_wen_oscillator; the signals are never joined); errors per recording and over
    all.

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
        from hystctl.files.yamlio import load_yaml
        from hystctl.spec.identification import is_identification

        doc = load_yaml(spec, error=SpecError)
        if is_identification(doc.data):
            extra = [name for name, v in [
                ("--operators", operators), ("--thresholds", thresholds),
                ("--split", split), ("--warmup", warmup or None), ("--dynamics", dynamics),
                ("--load", load_col), ("--load-thresholds", load_thresholds),
                ("--rate-ridge", rate_ridge),
                ("--h1", None if h1 is H1Kind.rdpi else h1),
                ("--method", None if method is Method.lsq else method),
                ("--constraint", None if constraint is Constraint.none else constraint),
                ("--direction", None if direction is Direction.forward else direction),
                ("--initial-state", None if initial_state is InitialState.zero else 1),
                ("--input-unit", input_unit or None), ("--output-unit", output_unit or None),
                ("--seed", seed or None), ("--time/--sample-rate/...", read.record() or None)]
                if v is not None]
            if extra:
                raise InputError(f"SPEC and {', '.join(extra)}: an identification spec says "
                                 "this per recording and in its fit: section; give it there")
            _identify_recordings(con, spec, doc, out, force=force, no_figures=no_figures)
            return
        _identify_spec(con, spec, out, force)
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
    check_out(out, inputs=named, force=force)
    two = model.value in _load_kinds()
    if (load_data is None) != (coupled_data is None):
        raise InputError("--load-data and --coupled-data: the paper's procedure takes both (H1 "
                         "from --data, H2 from --load-data, lambda from --coupled-data); give "
                         "both or neither")
    if load_data is not None and model.value != "crpi":
        raise InputError(f"--load-data/--coupled-data: the paper's separate-experiment "
                         f"procedure identifies --model crpi, not {model.value}")
    if len(datas) > 1 and two and load_data is None:
        raise InputError(f"--data: --model {model.value} is fitted from one recording of "
                         "voltage and load, or by the paper's procedure from voltage-only "
                         "recordings (--data, repeatable), --load-data and --coupled-data; "
                         "give --data once")
    if rate_ridge is not None:
        from hystctl.identify.rate_ridge import check_choice

        rate_ridge = check_choice(rate_ridge, "--rate-ridge")
        rdpi = (model.value == "rdpi" if load_data is None
                else model.value == "crpi" and h1 is H1Kind.rdpi)
        if not rdpi or len(datas) < 2:
            raise InputError("--rate-ridge: the rate slopes' ridge applies to --model rdpi "
                             "over several recordings (--data repeated), or to crpi's RDPI H1 "
                             "over several voltage-only recordings (--data repeated with "
                             f"--load-data); got --model {model.value}"
                             + (" --h1 pi" if h1 is not H1Kind.rdpi else "")
                             + f" with --data given {len(datas)} time(s)")
    if two and load_col is None:
        raise InputError(f"--load: --model {model.value} is a model of voltage and load; give "
                         "--load COLUMN (the load in N)")
    if not two and load_col is not None:
        raise InputError(f"--load: --model {model.value} has one input (--input); a load "
                         f"column is for --model {' or '.join(_load_kinds())}")
    if not two and load_thresholds is not None:
        raise InputError("--load-thresholds: only --model crpi has a load hysteresis")
    if h1 is not H1Kind.rdpi and model.value != "crpi":
        raise InputError(f"--h1: only --model crpi has a voltage part H1, not --model "
                         f"{model.value}")
    if two:
        _identify_two_inputs(
            con, model.value, datas, input_col, load_col, output_col, out,
            thresholds=thresholds, load_thresholds=load_thresholds, operators=operators,
            hidden=hidden, training=training.value, seed=seed, validates=validates,
            split=split, method=method, constraint=constraint, direction=direction,
            warmup=warmup, initial_state=initial_state, regularize=regularize.value,
            h1=h1.value, load_data=load_data, coupled_data=coupled_data, rate_ridge=rate_ridge,
            units=(input_unit, output_unit), read=read, no_figures=no_figures)
        return
    if operators is not None and thresholds is not None:
        raise InputError("--operators and --thresholds: give one of them, not both")
    thr = parse_thresholds(thresholds) if thresholds is not None else None
    if dynamics is not None:  # a malformed order is refused before any work
        from hystctl.identify.hammerstein import parse_dynamics

        parse_dynamics(dynamics)
    if split is not None and not 0.0 < split < 1.0:
        raise InputError(f"--split: must be a fraction between 0 and 1 (training part), got "
                         f"{split!r}")
    if method is not Method.lsq and (warmup or initial_state is not InitialState.zero):
        raise InputError(f"--warmup/--initial-state: --method {method.value} fits from the "
                         "papers' zero state over every sample; use --method lsq")
    cols = {"u": input_col, "y": output_col}
    units = (input_unit, output_unit)
    init = initial_state.value
    srcs = [_FlagSource(p, cols, read, w, init, "--data")
            for p, w in zip(datas, data_warm or [None] * len(datas), strict=True)]
    vsrcs = [_FlagSource(p, cols, read, w, init, "--validate")
             for p, w in zip(validates, val_warm or [None] * len(validates), strict=True)]
    fit_opts = dict(thresholds=thr, operators=operators, method=method.value,
                    constraint=constraint.value, direction=direction.value, seed=seed)
    source = {"input": cols["u"], "output": cols["y"], **read.record()}
    if rate_ridge is not None:
        fit_opts["rate_ridge"] = rate_ridge
    if len(datas) > 1:
        source = {"files": [str(p) for p in datas], **source}
        if data_warm:
            source["warmup_s"] = [float(w) for w in data_warm]
        _identify_many(con, model.value, srcs, vsrcs, out, units=units, source=source,
                       refused=[name for name, bad in (
                           ("--split", split is not None),
                           ("--method", method is not Method.lsq)) if bad],
                       dynamics=dynamics, no_figures=no_figures, **fit_opts)
        return
    source = {"file": str(data), **source}
    if warmup:
        source["warmup_s"] = float(warmup)
    _identify_one(con, model.value, srcs[0], vsrcs, out, units=units, split=split,
                  dynamics=dynamics, no_figures=no_figures, source=source, **fit_opts)


def _identify_spec(con, spec: Path, out: Path | None, force: bool) -> None:
    """``identify SPEC``: the spec's identification runs (:mod:`hystctl.engine.track`)."""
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
    for t in model_tables(result.model_):
        con.print(t)
    con.print(fit_table(result))
    con.print(f"scored: {result.n_samples} samples after a warm-up of {result.warmup} "
              f"samples run, not fitted; initial state {result.initial_state} (which "
              "samples: fit.json, region.scored)")


def _recording(df, path: Path, *, warmup: int = 0, initial_state="zero", dt=None):
    """A file's table as read, as a :class:`hystctl.identify.recordings.Recording`."""
    from hystctl.identify.recordings import Recording

    return Recording(df["u"].to_numpy(), df["y"].to_numpy(), dt, warmup, initial_state,
                     str(path), t=df["t"].to_numpy() if "t" in df else None,
                     load=df["F"].to_numpy() if "F" in df else None)


class _FlagSource:
    """A recording named by ``--data``/``--validate`` and the shared options: read, warm-up
    and sample time as :class:`~hystctl.spec.identification.RecordingEntry` reads one of a
    spec (the same reader, the same checks, the options' names in messages)."""

    def __init__(self, path: Path, cols, read: ReadOptions, warmup, initial_state: str,
                 option: str) -> None:
        self.path, self.cols, self.read, self.option = path, cols, read, option
        self.warmup, self.initial_state = warmup, initial_state

    def read_frame(self, min_samples: int = 2):
        return self.read.read(self.path, self.cols, min_samples=min_samples)

    def warmup_samples(self, df) -> int:
        return warmup_samples(df, self.warmup, self.path)

    def sample_time(self, df, kind: str, needs_dt: bool):
        return sample_time(df, kind, needs_dt, self.path)


def _read_recording(src, kind: str, needs_dt: bool, min_samples: int):
    """``(Recording, frame)`` of a source (its own warm-up, initial state, sample time)."""
    df = src.read_frame(min_samples)
    dt = src.sample_time(df, kind, needs_dt)
    return _recording(df, src.path, warmup=src.warmup_samples(df),
                      initial_state=src.initial_state, dt=dt), df


def _flag_labels(warmup) -> dict:
    labels = {"split": "--split", "dynamics": "--dynamics", "n_operators": "--operators:",
              "thresholds": "--thresholds:"}
    if warmup:
        labels["warmup"] = f"--warmup: {warmup:g} s ="
    return labels


def _identify_one(con, kind, src, vsrcs, out, *, thresholds, operators, method, constraint,
                  direction, seed, units, split, dynamics, no_figures, source,
                  labels=None) -> None:
    """``identify --data FILE``: one input, one recording (and held-out files)."""
    from hystctl.files.modelfile import model_class
    from hystctl.identify import SampleError
    from hystctl.identify.fitrecording import fit_recording
    from hystctl.models import Signal

    needs_dt = model_class(kind).needs_dt
    rec, df = _read_recording(src, kind, needs_dt, 10)
    names = df.attrs["names"]
    n_warm, warmup, initial_state = rec.warmup, src.warmup, src.initial_state
    vrecs = [_read_recording(v, kind, needs_dt, 2) for v in vsrcs]
    if dynamics is not None:  # the options the Hammerstein fit needs, named as given
        if df.attrs.get("dt") is None:
            raise InputError("--dynamics: the dynamics need the sample time; give --time "
                             "COLUMN or --sample-rate HZ")
        if method != "lsq":
            raise InputError(f"--dynamics: the Hammerstein fit fixes the thresholds (--method "
                             f"lsq), got --method {method}")
        if initial_state not in ("zero", "input"):
            raise InputError("--dynamics: the Hammerstein fit starts from the zero state or "
                             "relaxed at the first input; use --initial-state zero or input")
    if "decimal" in df.attrs:  # how the text file was read (detected or given)
        source["read_as"] = {"decimal": df.attrs["decimal"], "delimiter": df.attrs["delimiter"]}
    try:
        fitted = fit_recording(
            kind, rec, validate=[r for r, _ in vrecs], split=split, dynamics=dynamics,
            source=source, labels=labels if labels is not None else _flag_labels(warmup),
            thresholds=thresholds, n_operators=operators, method=method,
            constraint=constraint, seed=seed, direction=direction,
            input=Signal(names["u"], units[0]), output=Signal(names["y"], units[1]))
    except SampleError as exc:
        raise sample_error(exc, df, src.path, {"u": "--input", "y": "--output"}) from None
    result, cut = fitted.result, fitted.cut
    rows = scored_rows(fitted.scored, [df, *(f for _, f in vrecs)])
    save_and_show(con, result, out, fitted.block, rows)
    show_warnings(con, fitted.warnings)
    init = {"zero": "zero (the papers')", "input": "relaxed at the first input",
            "estimate": "estimated" + (" from the warm-up" if n_warm else
                                       " from the first samples"), "given": "given"}
    con.print(f"scored: {rows[0][3]}; warm-up {n_warm} samples"
              + (f" ({warmup:g} s)" if warmup else "")
              + f" run, not fitted; initial state {init[result.initial_state]}"
              + (f"; held out from sample {cut}" if cut is not None else ""))
    con.print(f"wrote {out}")
    if not no_figures:
        recs = [("identification", df, n_warm, rec.dt, result.state_)]
        recs += [(f"held out ({Path(r.name).name})", frame, r.warmup, r.dt, r.initial_state)
                 for r, frame in vrecs]
        fit_figures(con, out, recs)


def _identify_many(con, kind, srcs, vsrcs, out, *, thresholds, operators, method, constraint,
                   direction, seed, units, refused, source, labels=None, dynamics=None,
                   no_figures=False, rate_ridge=None):
    """``identify --data A --data B ...``: one model over several recordings
    (:func:`hystctl.identify.families.fit_several`)."""
    from hystctl.files.modelfile import model_class
    from hystctl.identify.families import several_kinds
    from hystctl.identify.fitrecording import fit_recording
    from hystctl.models import Signal

    del method, seed  # refused (--method) or unused by a least-squares fit over recordings
    if refused:
        raise InputError(f"{', '.join(refused)}: a fit over several recordings (--data given "
                         f"{len(srcs)} times) is a least-squares fit from each recording's "
                         "own state; hold data out with --validate FILE (repeatable)")
    if kind not in several_kinds():
        raise InputError(f"--data: several recordings are fitted for --model "
                         f"{', '.join(several_kinds())}; --model {kind} is fitted from one "
                         "recording")
    needs_dt = model_class(kind).needs_dt or dynamics is not None
    what = "hammerstein" if dynamics is not None else kind
    pairs = [_read_recording(s, what, needs_dt, 10) for s in srcs]
    recs, frames = [r for r, _ in pairs], [f for _, f in pairs]
    vrecs = [_read_recording(v, what, needs_dt, 2) for v in vsrcs]
    names = frames[0].attrs["names"]
    fitted = fit_recording(kind, recs, validate=[r for r, _ in vrecs], source=source,
                           dynamics=dynamics, labels=labels if labels is not None else
                           {"n_operators": "--operators:", "thresholds": "--thresholds:",
                            "dynamics": "--dynamics"},
                           thresholds=thresholds, n_operators=operators, constraint=constraint,
                           direction=direction, input=Signal(names["u"], units[0]),
                           output=Signal(names["y"], units[1]),
                           **({} if rate_ridge is None else {"rate_ridge": rate_ridge}))
    result = fitted.result
    rows = scored_rows(fitted.scored, [*frames, *(f for _, f in vrecs)])
    save_and_show(con, result, out, fitted.block, rows)
    show_warnings(con, fitted.warnings)
    inits = sorted({r.initial_state for r in recs})
    got = result.model_.kind
    con.print(f"one {kind if got != 'hammerstein' else 'hammerstein ' + kind} model over "
              f"{len(recs)} recordings, each run from its own initial "
              f"state ({', '.join(inits)}) after its own warm-up ("
              + ", ".join(f"{r.warmup} samples" for r in recs)
              + ("); their scored samples stacked into one least-squares problem"
                 if got in ("pi", "mpim", "rdpi", "gpi", "preisach") else
                 "); one output-error residual over their scored samples, each simulated "
                 "from its own state" if got != "hammerstein" else
                 "); one hysteresis and one filter fitted on their scored samples together "
                 "(output error)"))
    con.print(f"wrote {out}")
    if not no_figures:
        figs = [(f"identification ({Path(r.name).name})", df, r.warmup, r.dt, state)
                for r, df, state in zip(recs, frames, result.states_, strict=True)]
        figs += [(f"held out ({Path(r.name).name})", frame, r.warmup, r.dt, r.initial_state)
                 for r, frame in vrecs]
        fit_figures(con, out, figs)


def _identify_recordings(con, spec: Path, doc, out: Path | None, *, force: bool,
                         no_figures: bool) -> None:
    """``identify SPEC`` of an identification spec (:mod:`hystctl.spec.identification`): the
    fit of repeated ``--data``/``--validate``/``--warmup`` flags, each recording read, warmed
    up and started as the spec says."""
    from hystctl.models.catalog import MODELS
    from hystctl.spec.identification import load_identification

    loaded = load_identification(spec, doc)
    sp = loaded.spec
    if sp.fit is None:
        raise SpecError(f"{loaded.where()}: fit: required by hystctl identify (e.g. fit: "
                        "{kind: pi}); the spec has no fit: section")
    f = sp.fit
    where = loaded.where
    kinds = list(MODELS.kinds("fit"))
    if f.kind not in kinds:
        raise SpecError(f"{where('fit', 'kind')}: fit.kind: unknown or unfittable model kind "
                        f"{f.kind!r}; valid: {', '.join(kinds)}")
    if f.kind in _load_kinds():
        raise SpecError(f"{where('fit', 'kind')}: fit.kind: {f.kind} is a model of voltage "
                        "and load, identified with --data, --load and (the paper's "
                        "procedure) --load-data, --coupled-data; an identification spec "
                        "lists one-input recordings")
    if f.thresholds is not None and f.n_operators is not None:
        raise SpecError(f"{where('fit', 'thresholds')}: fit.thresholds and fit.n_operators: "
                        "give one of them, not both")
    if out is None:
        raise InputError("--out: required (hystctl identify SPEC --out MODEL.yaml for an "
                         "identification spec)")
    thr = None
    if f.thresholds is not None:
        from hystctl.operators import check_thresholds

        try:
            thr = [float(x) for x in check_thresholds(f.thresholds, name="fit.thresholds")]
        except HystctlError as exc:
            raise SpecError(f"{where('fit', 'thresholds')}: {exc.message}") from None
    srcs, vsrcs = loaded.recordings, loaded.validate
    several = len(srcs) > 1
    if several:
        bad = ["split"] if f.split is not None else []
        bad += ["method"] if f.method != "lsq" else []
        if bad:
            raise SpecError(f"{where('fit', bad[0])}: fit.{bad[0]}: a fit over several "
                            f"recordings ({len(srcs)} under recordings:) is a least-squares "
                            "fit from each recording's own state; hold data out under "
                            "validate:")
    if f.method != "lsq":
        for e in [*srcs, *vsrcs]:
            if e.warmup or e.initial_state != "zero":
                key = "warmup" if e.warmup else "initial_state"
                raise SpecError(f"{e.where(key)}: fit.method {f.method} fits from the "
                                "papers' zero state over every sample; use method: lsq")
    if f.dynamics is not None:
        from hystctl.identify.hammerstein import parse_dynamics

        try:
            parse_dynamics(f.dynamics)
        except HystctlError as exc:
            raise SpecError(f"{where('fit', 'dynamics')}: fit.{exc.message}") from None
    named = {f"{e.name}.path": e.path for e in [*srcs, *vsrcs]}
    named["the spec"] = spec
    check_out(out, inputs=named, force=force)
    source = {"spec": str(spec), "files": [str(e.path) for e in srcs],
              "input": [e.cols["u"] for e in srcs], "output": [e.cols["y"] for e in srcs],
              "warmup_s": [e.warmup for e in srcs]}
    fit_opts = dict(thresholds=thr, operators=f.n_operators, method=f.method,
                    constraint=f.constraint, direction=f.direction, seed=f.seed)
    if f.rate_ridge is not None:
        from hystctl.identify.rate_ridge import check_choice

        try:
            fit_opts["rate_ridge"] = check_choice(f.rate_ridge, "fit.rate_ridge")
        except HystctlError as exc:
            raise SpecError(f"{where('fit', 'rate_ridge')}: {exc.message}") from None
        if f.kind != "rdpi" or not several:
            raise SpecError(f"{where('fit', 'rate_ridge')}: fit.rate_ridge: the rate slopes' "
                            "ridge applies to kind rdpi over several recordings, got "
                            f"{f.kind} over {len(srcs)}")
    labels = {k: f"{where('fit', k)}: fit.{k}" + (":" if k in ("n_operators", "thresholds")
                                                  else "")
              for k in ("split", "dynamics", "n_operators", "thresholds")}
    if several:
        _identify_many(con, f.kind, srcs, vsrcs, out, units=srcs[0].units, source=source,
                       refused=[], labels=labels, dynamics=f.dynamics, no_figures=no_figures,
                       **fit_opts)
        return
    if srcs[0].warmup:
        labels["warmup"] = f"{srcs[0].where('warmup')}: {srcs[0].warmup:g} s ="
    _identify_one(con, f.kind, srcs[0], vsrcs, out, units=srcs[0].units, split=f.split,
                  dynamics=f.dynamics, no_figures=no_figures, source=source, labels=labels,
                  **fit_opts)

def _identify_two_inputs(con, kind, datas, input_col, load_col, output_col, out, *,
                         thresholds, load_thresholds, operators, hidden, training, seed,
                         validates, split, method, constraint, direction, warmup,
                         initial_state, units, read: ReadOptions, regularize="gcv", h1="rdpi",
                         load_data=None, coupled_data=None, rate_ridge=None,
                         no_figures=False):
    """``identify --model crpi|coupling --load COL`` (:mod:`hystctl.identify.crpi`); the
    paper's procedure from the voltage-only recordings ``datas`` (one or more)."""
    data = datas[0]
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
    from hystctl.identify.fitrecording import fit_recording
    from hystctl.models import Signal
    from hystctl.signals.sampling import format_dts, same_dt

    cols = {"u": input_col, "F": load_col, "y": output_col}
    thr = parse_thresholds(thresholds) if thresholds else None
    lthr = parse_thresholds(load_thresholds, "--load-thresholds") if load_thresholds else None
    in_unit, out_unit = units
    separate = None
    if load_data is not None:
        vdfs = [read.read(p, {"u": input_col, "y": output_col}, min_samples=10) for p in datas]
        ldf = read.read(load_data, {"F": load_col, "y": output_col}, min_samples=10)
        df = read.read(coupled_data, cols, min_samples=10)
        dt = sample_time(df, kind, True, coupled_data)
        for path, frame in (*zip(datas, vdfs, strict=True), (load_data, ldf)):
            other = sample_time(frame, kind, True, path)
            if not same_dt(other, dt):
                a, b = format_dts(other, dt)
                raise InputError(f"--sample-rate/--time: {path} is sampled every {a} s, "
                                 f"{coupled_data} every {b} s; the rate-dependent parts take "
                                 "one sample time")
        from hystctl.identify.recordings import Recording

        vrecs = [_recording(v, p, dt=dt) for p, v in zip(datas, vdfs, strict=True)]
        separate = (vrecs[0] if len(vrecs) == 1 else vrecs,
                    # the load-only one: u at rest, not read
                    Recording(None, ldf["y"].to_numpy(), dt, name=str(load_data),
                              load=ldf["F"].to_numpy()))
        source = {"file": str(coupled_data),
                  "voltage_only": str(data) if len(datas) == 1 else [str(p) for p in datas],
                  "load_only": str(load_data), "input": input_col, "load": load_col,
                  "output": output_col, **read.record()}
    else:
        df = read.read(data, cols, min_samples=10)
        dt = sample_time(df, kind, kind == "crpi", data)
        source = {"file": str(data), "input": input_col, "load": load_col,
                  "output": output_col, **read.record()}
    names = df.attrs["names"]
    vframes = []
    for path in validates:
        vdf = read.read(path, cols, min_samples=2)
        sample_time(vdf, kind, kind == "crpi", path)
        vframes.append((path, vdf))
    options = dict(n_hidden=hidden, training=training, seed=seed,
                   output=Signal(names["y"], out_unit))
    if kind == "crpi":
        options.update(thresholds=thr, load_thresholds=lthr, n_operators=operators or 7, h1=h1,
                       input=Signal(names["u"], in_unit or "V"), load=Signal(names["F"], "N"))
        if separate is None:
            options["regularize"] = regularize
        if rate_ridge is not None:
            options["rate_ridge"] = rate_ridge
    fitted = fit_recording(
        kind, _recording(df, coupled_data if load_data is not None else data, dt=dt),
        validate=[_recording(vdf, path, dt=dt) for path, vdf in vframes], split=split,
        separate=separate, source=source, labels={"split": "--split"}, **options)
    result = fitted.result
    rows = scored_rows(fitted.scored, [df, *(f for _, f in vframes)])
    save_and_show(con, result, out, fitted.block, rows)
    show_warnings(con, fitted.warnings)
    if load_data is not None:
        con.print(f"H1 from {', '.join(str(p) for p in datas)}, H2 from {load_data}, lambda "
                  f"from {coupled_data} (the paper's procedure); initial state zero (the "
                  "papers')")
    else:
        con.print(f"scored: {rows[0][3]}; inputs {names['u']} and {names['F']} (load); initial "
                  "state zero (the papers')")
    con.print(f"wrote {out}")
    if not no_figures:
        recs = [("identification", df, 0, dt, "zero")]
        recs += [(f"held out ({Path(path).name})", vdf, 0, dt, "zero") for path, vdf in vframes]
        fit_figures(con, out, recs)
