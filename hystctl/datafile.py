"""Measured data files: CSV/TSV text tables and MATLAB ``.mat`` files, validated on reading.

Text tables
-----------
The delimiter is taken from the first data line: tab, then comma, then semicolon, else runs
of white space. Lines that are empty or start with ``#`` are skipped (comments). The first line
is a header when any of its fields is not a number; otherwise the file has no header and its
columns are named ``"0"``, ``"1"``, ... A column is selected by its header name or by its
0-based index (an integer, or a string of digits that is not itself a header name).

MATLAB files
------------
``.mat`` files (MATLAB v4-v7.2, read with :func:`scipy.io.loadmat`) are selected by variable
name; each selected variable must be a vector: shape ``(n,)``, ``(n, 1)`` or ``(1, n)``.

Time
----
``time=`` selects a column (s, strictly increasing); ``sample_rate=`` (Hz) builds
``t = k / sample_rate`` instead. With neither, the table has no time column.

Every problem is one :class:`~hystctl.errors.DataError` naming the file, the column and, in a
text file, the line: a missing or unreadable file, an unknown column (the message lists the
available ones), a value that is not a number or is NaN/infinite, too few samples, a time
column that does not increase, or columns of unequal length.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.errors import DataError, InputError

__all__ = ["read_table", "write_table", "MAT_SUFFIXES"]

MAT_SUFFIXES = (".mat",)

Selector = str | int


def _delimiter(line: str) -> str | None:
    for d in ("\t", ",", ";"):
        if d in line:
            return d
    return None  # white space


def _split(lines: list[tuple[int, str]], delim: str | None) -> list[tuple[int, list[str]]]:
    if delim is None:
        return [(n, line.split()) for n, line in lines]
    rows = csv.reader((line for _, line in lines), delimiter=delim, skipinitialspace=True)
    return [(n, [f.strip() for f in row]) for (n, _), row in zip(lines, rows, strict=True)]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_text(path: Path, src: str) -> tuple[list[str], list[int], list[list[str]]]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{src}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{src}: is a directory, expected a data file (CSV, TSV or .mat)") from None
    except OSError as exc:
        raise DataError(f"{src}: cannot read: {exc.strerror or exc}") from None
    if b"\x00" in raw[:4096]:
        raise DataError(f"{src}: cannot read: binary content; expected a CSV/TSV text table")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{src}: cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    lines = [
        (i + 1, line)
        for i, line in enumerate(text.splitlines())
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise DataError(f"{src}: the file has no data rows")
    delim = _delimiter(lines[0][1])
    try:
        rows = _split(lines, delim)
    except csv.Error as exc:
        raise DataError(f"{src}: cannot parse: {exc}") from None
    first = rows[0][1]
    header = not all(_is_number(f) for f in first)
    if header:
        names = first
        rows = rows[1:]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise DataError(f"{src}:{lines[0][0]}: duplicate column name(s) {dup} in the header")
    else:
        names = [str(i) for i in range(len(first))]
    width = len(names)
    for n, row in rows:
        if len(row) != width:
            raise DataError(
                f"{src}:{n}: expected {width} fields (as the {'header' if header else 'first row'})"
                f", found {len(row)}; every row needs a value in every column"
            )
    return names, [n for n, _ in rows], [r for _, r in rows]


def _resolve(sel: Selector, names: list[str], src: str, what: str) -> int:
    if isinstance(sel, str) and sel.strip() in names:
        return names.index(sel.strip())
    idx: int | None = None
    if isinstance(sel, (int, np.integer)) and not isinstance(sel, bool):
        idx = int(sel)
    elif isinstance(sel, str) and sel.strip().isdigit():
        idx = int(sel.strip())
    avail = ", ".join(repr(n) for n in names)
    if idx is None:
        raise DataError(
            f"{src}: {what} column {sel!r} not found; available columns: {avail} "
            f"(or a 0-based index 0..{len(names) - 1})"
        )
    if not 0 <= idx < len(names):
        raise DataError(
            f"{src}: {what} column index {idx} out of range; the file has {len(names)} columns "
            f"(0..{len(names) - 1}): {avail}"
        )
    return idx


def _to_float(values: list[str], lines: list[int], src: str, name: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except ValueError:
        for v, n in zip(values, lines, strict=True):
            if not _is_number(v):
                shown = "an empty field" if v == "" else repr(v)
                raise DataError(f"{src}:{n}: column {name!r}: {shown} is not a number") from None
        raise  # pragma: no cover - np.array and float() agree on what a number is
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"{src}:{lines[i]}: column {name!r}: value {values[i]!r} is NaN or infinite; "
            "remove or fill the row"
        )
    return arr


def _read_mat(path: Path, src: str) -> dict[str, np.ndarray]:
    import scipy.io

    if not path.exists():
        raise DataError(f"{src}: no such file")
    if path.is_dir():
        raise DataError(f"{src}: is a directory, expected a .mat file")
    try:
        data = scipy.io.loadmat(str(path))
    except NotImplementedError:
        raise DataError(
            f"{src}: MATLAB v7.3 (HDF5) files are not supported; save with save(..., '-v7')"
        ) from None
    except Exception as exc:  # scipy raises ValueError, MatReadError, TypeError, OSError ...
        raise DataError(f"{src}: cannot read as a MATLAB .mat file: {exc}") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def _mat_column(data: dict[str, np.ndarray], sel: Selector, src: str, what: str) -> np.ndarray:
    names = sorted(data)
    if not isinstance(sel, str) or sel not in data:
        raise DataError(
            f"{src}: {what} variable {sel!r} not found; variables in the file: "
            f"{', '.join(repr(n) for n in names) or '(none)'} (.mat columns are chosen by name)"
        )
    v = np.asarray(data[sel])
    if v.ndim > 2 or (v.ndim == 2 and min(v.shape) != 1) or v.size == 0:
        raise DataError(
            f"{src}: variable {sel!r} has shape {v.shape}; expected a vector (n,), (n, 1) or (1, n)"
        )
    if not np.issubdtype(v.dtype, np.number) or np.iscomplexobj(v):
        raise DataError(f"{src}: variable {sel!r} is {v.dtype}, expected real numbers")
    v = v.astype(float).ravel()
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"{src}: variable {sel!r}: element {i} (0-based) is {v[i]!r}; NaN or infinite"
        )
    return v


def read_table(
    path: str | Path,
    *,
    columns: Mapping[str, Selector] | Sequence[Selector],
    sample_rate: float | None = None,
    time: Selector | None = None,
    min_samples: int = 2,
    labels: Mapping[str, str] | None = None,
) -> pd.DataFrame:
    """Read selected numeric columns of a data file, validated.

    Parameters
    ----------
    path : str or Path
        CSV/TSV/text table or MATLAB ``.mat`` file.
    columns : mapping or sequence
        ``{"u": "voltage", "y": 2}`` (output name -> column name or 0-based index) or a list of
        selectors (the output columns keep the file's names).
    sample_rate : float, optional
        Samples per second (Hz); adds ``t = k / sample_rate`` in s.
    time : str or int, optional
        Column holding the sample times in s (must increase strictly); becomes ``t``.
    min_samples : int
        Fewest rows accepted.
    labels : mapping, optional
        How messages call each selection, e.g. ``{"u": "--input", "t": "--time"}``
        (default ``"data"`` and ``"time"``).

    Returns
    -------
    pandas.DataFrame
        ``t`` first (when known) and the selected columns, float64. ``attrs`` holds
        ``source`` (the path), ``names`` (output column -> the file's column or variable
        name) and ``dt`` (the median sample time in s, when ``t`` is known).

    Raises
    ------
    DataError
        One message naming the file, the column and (text files) the line.
    InputError
        ``sample_rate`` not > 0, or both ``sample_rate`` and ``time`` given.
    """
    path = Path(path)
    src = str(path)
    if sample_rate is not None and time is not None:
        raise InputError("--sample-rate and --time: give one of them, not both")
    if sample_rate is not None:
        sample_rate = float(sample_rate)
        if not math.isfinite(sample_rate) or sample_rate <= 0:
            raise InputError(f"--sample-rate: must be a number of samples per second > 0, got "
                             f"{sample_rate!r}")
    labels = dict(labels or {})
    if isinstance(columns, Mapping):
        wanted = [(k, s, labels.get(k, "data")) for k, s in columns.items()]
    else:
        wanted = [(None, s, "data") for s in columns]
    if time is not None:
        wanted = [("t", time, labels.get("t", "time")), *wanted]

    out: dict[str, np.ndarray] = {}
    where: dict[str, str] = {}
    names_of: dict[str, str] = {}
    lines: list[int] | None = None
    if path.suffix.lower() in MAT_SUFFIXES:
        data = _read_mat(path, src)
        for name, sel, what in wanted:
            key = name or str(sel)
            out[key] = _mat_column(data, sel, src, what)
            where[key] = f"variable {sel!r}"
            names_of[key] = str(sel)
        lengths = {k: v.size for k, v in out.items()}
        if len(set(lengths.values())) > 1:
            desc = ", ".join(f"{where[k]} has {n}" for k, n in lengths.items())
            raise DataError(f"{src}: the selected variables have unequal lengths ({desc} samples)")
    else:
        names, lines, rows = _read_text(path, src)
        for name, sel, what in wanted:
            j = _resolve(sel, names, src, what)
            key = name or names[j]
            out[key] = _to_float([r[j] for r in rows], lines, src, names[j])
            where[key] = f"column {names[j]!r}"
            names_of[key] = names[j]

    n = next(iter(out.values())).size if out else 0
    if n < min_samples:
        raise DataError(f"{src}: {n} sample(s); at least {min_samples} are needed")
    if "t" in out and time is not None:
        d = np.diff(out["t"])
        if np.any(d <= 0):
            i = int(np.argmax(d <= 0)) + 1
            at = f"{src}:{lines[i]}" if lines is not None else f"{src}: element {i}"
            raise DataError(
                f"{at}: time {where['t']}: t = {float(out['t'][i])!r} s does not increase after "
                f"t = {float(out['t'][i - 1])!r} s; time must increase strictly"
            )
    elif sample_rate is not None:
        out = {"t": np.arange(n, dtype=float) / sample_rate, **out}
    df = pd.DataFrame(out)
    if "t" in df:
        df = df[["t"] + [c for c in df.columns if c != "t"]]
        df.attrs["dt"] = float(np.median(np.diff(df["t"].to_numpy())))
    df.attrs["source"] = src
    df.attrs["names"] = names_of
    return df


def _fixed_mat_header(path: str) -> None:
    # MAT 5 files start with 116 bytes of free text that scipy fills with the creation time;
    # a fixed text makes the same data give the same bytes (reproducible data/ files).
    text = b"MATLAB 5.0 MAT-file, written by hystctl"
    with open(path, "r+b") as fh:
        fh.write(text.ljust(116, b" "))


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
    if suffix not in (".csv", ".tsv", ".txt", *MAT_SUFFIXES):
        raise DataError(f"{path}: unsupported file type {suffix!r}; use .csv, .tsv, .txt or .mat")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{path}: folder {str(folder)!r} does not exist")
    # same folder, so the rename is atomic; the pid keeps parallel writers apart
    tmp = str(folder / f".{path.name}.{os.getpid()}.tmp")
    try:
        if suffix in MAT_SUFFIXES:
            import scipy.io

            scipy.io.savemat(
                tmp, {c: df[c].to_numpy(dtype=float) for c in df.columns}, oned_as="column"
            )
            _fixed_mat_header(tmp)
        else:
            df.to_csv(tmp, sep="," if suffix == ".csv" else "\t", index=False, lineterminator="\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise DataError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
