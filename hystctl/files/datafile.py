"""Measured data files in, one validated table out: ``read_table`` and ``write_table``.

A file is read by its suffix: MATLAB ``.mat`` (v5 and v7.3), HDF5 and ``.npz`` by
:mod:`hystctl.files.binary` (variables by name, dSPACE captures by signal), anything else as
a text table by :mod:`hystctl.files.text` (CSV, TSV, decimal commas, line numbers in every
message); a pipe is first spooled to a temporary file (:mod:`hystctl.files.source`). This
module checks what every format shares: the options, the time axis, the window, the number
of samples, and builds the table.

Time
----
``time=`` selects a column (strictly increasing; ``time_unit=`` ``"s"``, ``"ms"``, ``"us"``,
``"ns"`` or ``"min"`` converts it to s); ``sample_rate=`` (Hz) builds ``t = k /
sample_rate`` instead. With neither, the table has no time column. ``start=``/``stop=`` (s,
on that time axis) keep the samples with ``start <= t < stop``.

Every problem is one :class:`~hystctl.errors.DataError` (the file) or
:class:`~hystctl.errors.InputError` (an option) naming the file, the column and, in a text
file, the line.
"""

from __future__ import annotations

import codecs
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.errors import DataError, InputError
from hystctl.files import binary, text
from hystctl.files.binary import HDF5_SUFFIXES, MAT_SUFFIXES, NPZ_SUFFIXES
from hystctl.files.source import is_stream, spooled
from hystctl.files.text import DELIMITERS

__all__ = ["read_table", "write_table", "MAT_SUFFIXES", "HDF5_SUFFIXES", "NPZ_SUFFIXES",
           "TIME_UNITS", "DELIMITERS"]

#: time units a time column may be in -> seconds per unit
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "min": 60.0}

Selector = str | int


# -- options and the time window -------------------------------------------------------------------
def _check_options(sample_rate, time, decimal, delimiter, encoding, time_unit, start, stop):
    if sample_rate is not None and time is not None:
        raise InputError("--sample-rate and --time: give one of them, not both")
    if sample_rate is not None:
        sample_rate = float(sample_rate)
        if not math.isfinite(sample_rate) or sample_rate <= 0:
            raise InputError(f"--sample-rate: must be a number of samples per second > 0, got "
                             f"{sample_rate!r}")
    if decimal not in ("auto", ".", ","):
        raise InputError(f"--decimal: {decimal!r} is not valid; use auto, . or ,")
    if delimiter not in DELIMITERS:
        raise InputError(f"--delimiter: {delimiter!r} is not valid; use "
                         f"{', '.join(repr(k) for k in DELIMITERS if k != chr(9))}")
    try:
        info = codecs.lookup(encoding)
    except LookupError:
        raise InputError(f"--encoding: unknown encoding {encoding!r}") from None
    if "\n,;\t#\" ".encode(info.name, errors="replace") != b"\n,;\t#\" ":
        raise InputError(f"--encoding: {encoding!r} is not ASCII-compatible; save the file as "
                         "UTF-8")
    enc = "utf-8-sig" if info.name in ("utf-8", "utf-8-sig") else info.name
    if time_unit not in TIME_UNITS:
        raise InputError(f"--time-unit: {time_unit!r} is not valid; use "
                         f"{', '.join(TIME_UNITS)}")
    for name, v in (("--start", start), ("--stop", stop)):
        if v is not None and not math.isfinite(float(v)):
            raise InputError(f"{name}: must be a finite time in s, got {v!r}")
    if start is not None and stop is not None and not float(start) < float(stop):
        raise InputError(f"--start/--stop: the window must have start < stop, got {start!r} "
                         f"and {stop!r} s")
    if (start is not None or stop is not None) and sample_rate is None and time is None:
        raise InputError("--start/--stop: a time window needs the time axis; give --time "
                         "COLUMN or --sample-rate HZ")
    return sample_rate, enc


def _window(out: dict[str, np.ndarray], src: str, start, stop, min_samples: int,
            ) -> tuple[dict[str, np.ndarray], int]:
    t = out["t"]
    lo = 0 if start is None else int(np.searchsorted(t, float(start), side="left"))
    hi = t.size if stop is None else int(np.searchsorted(t, float(stop), side="left"))
    if hi - lo < min_samples:
        desc = f"[{'start' if start is None else f'{float(start):g}'}, " \
               f"{'end' if stop is None else f'{float(stop):g}'}) s"
        raise InputError(
            f"--start/--stop: the window {desc} holds {max(hi - lo, 0)} sample(s) of {src} "
            f"(its time runs from {t[0]:g} to {t[-1]:g} s); at least {min_samples} are needed"
        )
    return {k: v[lo:hi] for k, v in out.items()}, lo


def read_table(
    path: str | Path,
    *,
    columns: Mapping[str, Selector] | Sequence[Selector],
    sample_rate: float | None = None,
    time: Selector | None = None,
    min_samples: int = 2,
    labels: Mapping[str, str] | None = None,
    decimal: str = "auto",
    delimiter: str = "auto",
    encoding: str = "utf-8",
    time_unit: str = "s",
    start: float | None = None,
    stop: float | None = None,
    source: str | None = None,
) -> pd.DataFrame:
    """Read selected numeric columns of a data file, validated.

    A pipe (``<(...)``, ``/dev/stdin``, a FIFO) is read once, whole, into a temporary file
    that is then read as any file (a pipe cannot be read twice: the layout is sniffed from
    the head first), at most ``HYSTCTL_MAX_SAMPLES`` x 128 bytes.

    Parameters
    ----------
    path : str or Path
        Text table (CSV/TSV/...), MATLAB ``.mat`` (v5 or v7.3), HDF5 ``.h5``/``.hdf5`` or
        ``.npz`` file (by suffix; anything else is read as text).
    columns : mapping or sequence
        ``{"u": "voltage", "y": 2}`` (output name -> column name or 0-based index) or a list of
        selectors (the output columns keep the file's names).
    sample_rate : float, optional
        Samples per second (Hz); adds ``t = k / sample_rate`` in s.
    time : str or int, optional
        Column holding the sample times (must increase strictly); becomes ``t`` in s.
    min_samples : int
        Fewest rows accepted (after the time window).
    labels : mapping, optional
        How messages call each selection, e.g. ``{"u": "--input", "t": "--time"}``
        (default ``"data"`` and ``"time"``).
    decimal : {"auto", ".", ","}
        Decimal separator of a text table (:mod:`hystctl.files.text`).
    delimiter : {"auto", ",", ";", "tab", "space", "|"}
        Field separator of a text table (``"space"``: runs of white space).
    encoding : str
        Text encoding (ASCII-compatible, e.g. ``"utf-8"``, ``"cp1252"``, ``"latin-1"``).
    time_unit : {"s", "ms", "us", "ns", "min"}
        Unit of the ``time`` column; ``t`` is returned in s.
    start, stop : float, optional
        Time window in s: keep the samples with ``start <= t < stop`` (needs ``time`` or
        ``sample_rate``).
    source : str, optional
        How messages and ``attrs["source"]`` name the file (default ``path``).

    Returns
    -------
    pandas.DataFrame
        ``t`` first (when known, s) and the selected columns, float64. ``attrs`` holds
        ``source`` (the path), ``names`` (output column -> the file's column or variable
        name), ``dt`` (the median sample time in s, when ``t`` is known), ``first_row`` (the
        0-based data row of the first returned sample: non-zero after ``start``) and, for
        text tables, ``decimal`` and ``delimiter`` as read.

    Raises
    ------
    DataError
        One message naming the file, the column and (text files) the line.
    InputError
        A bad option: ``sample_rate`` not > 0, both ``sample_rate`` and ``time``, an unknown
        ``decimal``/``delimiter``/``encoding``/``time_unit``, a window without a time axis or
        one that holds too few samples.
    """
    path = Path(path)
    src = source or str(path)
    sample_rate, enc = _check_options(sample_rate, time, decimal, delimiter, encoding,
                                      time_unit, start, stop)
    if is_stream(path):
        with spooled(path, src) as copy:
            return read_table(copy, columns=columns, sample_rate=sample_rate, time=time,
                              min_samples=min_samples, labels=labels, decimal=decimal,
                              delimiter=delimiter, encoding=encoding, time_unit=time_unit,
                              start=start, stop=stop, source=src)
    labels = dict(labels or {})
    if isinstance(columns, Mapping):
        wanted = [(k, s, labels.get(k, "data")) for k, s in columns.items()]
    else:
        wanted = [(None, s, "data") for s in columns]
    if time is not None:
        wanted = [("t", time, labels.get("t", "time")), *wanted]

    row_line = None  # text tables: sample index -> line, for the time message
    attrs: dict = {}
    capture_time = None  # (capture, raster) whose X gives t
    if path.suffix.lower() in binary.SUFFIXES:
        out, where, names_of, capture_time = binary.read_variables(path, src, wanted)
    else:
        out, where, names_of, row_line, attrs = text.read_columns(
            path, src, wanted, delimiter=delimiter, decimal=decimal, encoding=enc)

    n = next(iter(out.values())).size if out else 0
    if n < min_samples:
        raise DataError(f"{src}: {n} sample(s); at least {min_samples} are needed")
    if capture_time is not None and sample_rate is None and (time is not None or "t" not in out):
        # a capture carries its time axis: X of the chosen signals' raster (s)
        t, how = capture_time[0].time(capture_time[1] or 1, n, src)
        out = {"t": t, **out}
        where["t"] = how
        names_of["t"] = how
        time = time if time is not None else "X"
        time_unit = "s"
    d = None
    if "t" in out and time is not None:
        if time_unit != "s":
            out["t"] = out["t"] * TIME_UNITS[time_unit]
        d = np.diff(out["t"])
        if not d.min() > 0:
            i = int(np.argmax(d <= 0)) + 1
            at = row_line(i) if row_line is not None else f"{src}: element {i}"
            raise DataError(
                f"{at}: time {where['t']}: t = {float(out['t'][i])!r} s does not increase after "
                f"t = {float(out['t'][i - 1])!r} s; time must increase strictly"
            )
    elif sample_rate is not None:
        out = {"t": np.arange(n, dtype=float) / sample_rate, **out}
    first_row = 0
    if start is not None or stop is not None:
        out, first_row = _window(out, src, start, stop, min_samples)
        d = None
    if "t" in out:
        out = {"t": out["t"], **{k: v for k, v in out.items() if k != "t"}}
        if d is None:
            d = np.diff(out["t"])
        # the median sample time; partition in place (d is not needed after this)
        k = (d.size - 1) // 2
        d.partition((k, d.size // 2))
        dt = float(0.5 * (d[k] + d[d.size // 2]))
    df = pd.DataFrame(out, copy=False)
    if "t" in df:
        df.attrs["dt"] = dt
    df.attrs["source"] = src
    df.attrs["names"] = names_of
    df.attrs["first_row"] = first_row
    df.attrs.update(attrs)
    return df


def write_table(df: pd.DataFrame, path: str | Path) -> None:
    """Write a table atomically: a temporary file in the same folder, then a rename.

    ``.csv`` is comma separated, ``.tsv``/``.txt`` tab separated, ``.mat`` one variable per
    column (MAT 5 with a fixed header text, so equal data give equal bytes). Floats are written
    at full precision (they read back bit for bit).

    Raises
    ------
    DataError
        The folder does not exist or is not writable, or the suffix is not supported.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".tsv", ".txt", *binary.MAT_SUFFIXES):
        raise DataError(f"{path}: unsupported file type {suffix!r}; use .csv, .tsv, .txt or .mat")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{path}: folder {str(folder)!r} does not exist")
    # same folder, so the rename is atomic; the pid keeps parallel writers apart
    tmp = str(folder / f".{path.name}.{os.getpid()}.tmp")
    try:
        if suffix in binary.MAT_SUFFIXES:
            binary.write_mat(tmp, {c: df[c].to_numpy(dtype=float) for c in df.columns})
        else:
            df.to_csv(tmp, sep="," if suffix == ".csv" else "\t", index=False, lineterminator="\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise DataError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
