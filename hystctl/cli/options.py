"""The options the commands share, declared once: how a data file is read, its columns.

:class:`ReadOptions` is how every command that reads a measured record reads it (``identify``,
``predict``, ``compare``, ``plot``, ``import``): the time axis (``--time``, ``--sample-rate``,
``--time-unit``), the text format (``--decimal``, ``--delimiter``, ``--encoding``) and the
window kept (``--start``, ``--stop``). A command takes them as one parameter::

    @app.command()
    @handle_errors
    @read_options()
    def predict(model_file: ..., data: DataFile, input_col: InputCol, read: ReadOptions, ...):
        df = read.read(data, {"u": input_col})

:func:`read_options` puts the options' declarations in the command's signature where ``read``
stands (so ``--help`` and ``docs/cli.md`` list them there) and hands the command the
:class:`ReadOptions` they make. The columns (``--input``, ``--output``, ``--load``) and the
other shared options are ``Annotated`` aliases below.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, get_type_hints

import typer

from hystctl.errors import InputError

__all__ = ["ReadOptions", "read_options", "DataFile", "InputCol", "LoadCol", "DecimalSep",
           "FieldSep", "TimeUnit", "InitialState", "InitialStateOpt", "Warmup", "Training",
           "Regularize", "H1Kind", "check_out", "parse_thresholds", "sample_time", "warmup_samples",
           "LABELS"]

#: the option that selects each column, for messages about it
LABELS = {"u": "--input", "y": "--output", "t": "--time", "F": "--load"}


# -- choices ---------------------------------------------------------------------------------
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


class Training(StrEnum):
    """How the coupling network is trained (hystctl.identify.network)."""

    lbfgs = "lbfgs"
    sdbp = "sdbp"


class Regularize(StrEnum):
    """How a one-recording crpi fit is regularized (hystctl.identify.crpi)."""

    gcv = "gcv"
    none = "none"


class H1Kind(StrEnum):
    """The voltage part of a crpi model: rate-dependent (eq. 6) or classical (eq. 5)."""

    rdpi = "rdpi"
    pi = "pi"


# -- how a data file is read -------------------------------------------------------------------
#: each field of ReadOptions as a typer parameter: (annotation, default)
_READ_PARAMS: dict[str, tuple[Any, Any]] = {
    "sample_rate": (Annotated[
        float | None,
        typer.Option("--sample-rate", help="Samples per second (Hz), if the file has no time "
                     "column.")], None),
    "time": (Annotated[
        str | None,
        typer.Option("--time", help="Time column (strictly increasing; see --time-unit).")],
        None),
    "time_unit": (Annotated[
        TimeUnit, typer.Option("--time-unit", help="Unit of the --time column (converted to "
                               "s).")], TimeUnit.s),
    "decimal": (Annotated[
        DecimalSep,
        typer.Option("--decimal", help="Decimal separator of a text file: auto (from the first "
                     "rows; a field written the other way is an error), '.' or ','.")],
        DecimalSep.auto),
    "delimiter": (Annotated[
        FieldSep, typer.Option("--delimiter", help="Field separator of a text file (auto: tab, "
                               "';', ',', else white space).")], FieldSep.auto),
    "encoding": (Annotated[
        str, typer.Option("--encoding", help="Text encoding, e.g. utf-8, cp1252, latin-1.")],
        "utf-8"),
    "start": (Annotated[
        float | None, typer.Option("--start", help="Keep samples with t >= START (s).")],
        None),
    "stop": (Annotated[
        float | None, typer.Option("--stop", help="Keep samples with t < STOP (s).")], None),
}


@dataclass(frozen=True)
class ReadOptions:
    """How a data file is read: its time axis, its text format, the window kept.

    Attributes
    ----------
    sample_rate : float or None
        Samples per second (Hz) of a file without a time column.
    time : str or None
        The time column (name, 0-based index or .mat variable).
    time_unit : str
        Unit of the time column (``s``, ``ms``, ``us``, ``ns``, ``min``; converted to s).
    decimal, delimiter, encoding : str
        A text file's decimal separator, field separator (``auto``: detected) and encoding.
    start, stop : float or None
        Keep the samples with ``start <= t < stop`` (s).
    """

    sample_rate: float | None = None
    time: str | None = None
    time_unit: str = "s"
    decimal: str = "auto"
    delimiter: str = "auto"
    encoding: str = "utf-8"
    start: float | None = None
    stop: float | None = None

    def record(self) -> dict:
        """The options not at their defaults, for a model file's ``fit.data`` block."""
        d = {}
        for k in ("time", "sample_rate", "decimal", "delimiter", "encoding", "time_unit",
                  "start", "stop"):
            v = getattr(self, k)
            if v != _READ_PARAMS[k][1]:
                d[k] = float(v) if isinstance(v, int | float) else v
        return d

    def read(self, path: Path, cols: dict[str, str], min_samples: int = 2):
        """The columns ``cols`` (``{"u": "volts", "y": "2"}``) of ``path`` as a DataFrame.

        Through :func:`hystctl.files.datafile.read_table` (its ``attrs``: the column names,
        ``dt``, the first data row, how a text file was read); two roles that select the same
        column are refused (identifying a column against itself fits the identity).
        """
        from hystctl.files.datafile import read_table

        df = read_table(path, columns=cols, min_samples=min_samples, labels=LABELS,
                        **asdict(self))
        names = df.attrs["names"]
        seen: dict[str, str] = {}
        for key, option in (("t", "--time"), ("u", "--input"), ("F", "--load"),
                            ("y", "--output")):
            if key in names:
                if names[key] in seen:
                    raise InputError(
                        f"{seen[names[key]]} and {option}: both select column {names[key]!r} "
                        f"of {path}; they must be different columns (identifying a column "
                        "against itself fits the identity)"
                    )
                seen[names[key]] = option
        return df


def read_options(*, exclude: tuple[str, ...] = ()) -> Callable:
    """Decorator: the command's ``read: ReadOptions`` parameter becomes the read options.

    The options (all of :class:`ReadOptions`' fields but ``exclude``) take the place of the
    ``read`` parameter in the signature typer reads; the command is called with
    ``read=ReadOptions(...)`` (the excluded fields at their defaults).
    """
    names = [f.name for f in fields(ReadOptions) if f.name not in exclude]

    def decorate(func: Callable) -> Callable:
        sig = inspect.signature(func, eval_str=True)
        params = []
        for p in sig.parameters.values():
            if p.name != "read":
                params.append(p)
                continue
            params.extend(inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY,
                                            annotation=_READ_PARAMS[n][0],
                                            default=_READ_PARAMS[n][1]) for n in names)
        if "read" not in sig.parameters:
            raise TypeError(f"{func.__name__}: read_options needs a parameter 'read'")
        # typer passes every parameter by name; keyword-only, options with defaults may
        # stand before those without
        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in params]

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            values = {n: kwargs.pop(n) for n in names if n in kwargs}
            values = {n: v.value if isinstance(v, StrEnum) else v for n, v in values.items()}
            return func(*args, read=ReadOptions(**values), **kwargs)

        hints = get_type_hints(func, include_extras=True)
        hints.pop("read", None)
        hints.update({n: _READ_PARAMS[n][0] for n in names})
        wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
        wrapper.__annotations__ = hints
        return wrapper

    return decorate


# -- columns and the other shared options ------------------------------------------------------
DataFile = Annotated[
    Path,
    typer.Option("--data", help="Data file: CSV/TSV (with or without header) or MATLAB .mat.",
                 exists=True, dir_okay=False),
]
InputCol = Annotated[
    str, typer.Option("--input", help="Input column: header name, 0-based index or .mat variable.")
]
LoadCol = Annotated[
    str | None,
    typer.Option("--load", help="Load column (N): the second input of a model of voltage and "
                 "load (crpi, coupling: piezo eqs. 8, 9)."),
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


# -- checks of what the options name -----------------------------------------------------------
def check_out(path: Path, option: str = "--out", *, not_same_as: Path | None = None,
              inputs: dict[str, Path] | None = None, force: bool = False) -> Path:
    """Fail before any work when ``path`` cannot be written or would replace an input.

    Then :func:`hystctl.cli.app.guard_output`: an existing file only with ``--force``, never a
    device, FIFO or socket, an input never (hard links included), a folder that can really
    be written. Returns the file to write (a symlink's target: links are written through).
    """
    from hystctl.cli.app import guard_output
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


def parse_thresholds(text: str, option: str = "--thresholds") -> list[float]:
    """``"0,0.1,0.2"`` as checked operator thresholds (increasing, first >= 0)."""
    parts = [p for p in text.replace(",", " ").split() if p]
    if not parts:
        raise InputError(f"{option}: expected a comma-separated list such as 0,0.1,0.2")
    values = []
    for p in parts:
        try:
            values.append(float(p))
        except ValueError:
            raise InputError(f"{option}: {p!r} is not a number") from None
    from hystctl.operators import check_thresholds

    return [float(x) for x in check_thresholds(values, name=option)]


def warmup_samples(df, seconds: float | None, path: Path) -> int:
    """``--warmup SECONDS`` as a number of leading samples of ``df`` (its ``t`` column)."""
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


def sample_time(df, model_kind: str, needs_dt: bool, path: Path) -> float | None:
    """The sample time of ``df`` in s; a rate-dependent model needs one, and uniform."""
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
