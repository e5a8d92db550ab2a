"""Measured data files: text tables, MATLAB ``.mat`` (v5 and v7.3), HDF5 and ``.npz``, validated.

Text tables (CSV, TSV, scope and logger exports)
------------------------------------------------
*Lines.* Empty lines and lines whose first non-blank character is ``#`` are skipped
(comments); a ``#`` elsewhere is part of a field. A field in double quotes may hold the
delimiter or a line break (``"1,5"``, a two-line header name).

*Delimiter.* Taken from the first line that is not skipped, outside quotes: tab, then
semicolon, then comma, else runs of white space; ``delimiter=`` overrides it.

*Decimal separator.* ``decimal="auto"`` (the default) reads the first rows: fields such as
``1,5`` mean a decimal comma (a common European export: semicolon- or tab-separated), fields
such as ``1.5`` a decimal point, and both together are an error. A comma-separated file has a
decimal point unless its numbers are quoted (``"1,5","2,5"``). Whatever is chosen, a later
field written the other way is *not a number*: the message names its line and says which
separator was in use, so a file is never silently read with the wrong one (``1,5;2,5`` is
never the numbers 1 and 5).

*Header.* The first line is a header when any of its fields is not a number; otherwise the
file has no header and its columns are named ``"0"``, ``"1"``, ... A column is selected by
its header name or by its 0-based index (an integer, or a string of digits that is not itself
a header name).

*Strictness.* Every row must have a value in every column (a row cut short, e.g. by an
interrupted writer, is an error naming its line), every selected value must be a finite
number, and the file must be UTF-8 text (or the ``encoding=`` given).

*Speed.* The rows are parsed by pandas' C parser (about 0.1-0.15 s per million rows of three
columns on one core). What pandas does not check is checked around it without a per-line
Python loop: the first rows (split by Python) must have the header's width, a row cut short
shows as a missing value in the last column (pandas fills it; a longer row is pandas' own
error), and a memory-mapped search finds quotes, ``#`` and NUL bytes after the header. Files
with quoted fields or comment lines *after* the header take a slower path in which Python
splits the records first (about 1-2 s per million rows). Line numbers in messages are exact
on both paths (the error path re-reads the records to find them).

Binary files
------------
``.mat`` (MATLAB v4-v7.2, :func:`scipy.io.loadmat`; v7.3 and plain HDF5 ``.h5``/``.hdf5``
files, :mod:`h5py`) and ``.npz`` (:func:`numpy.load`, no pickles) are selected by variable
name; a field of a MATLAB struct is ``name.field`` (``rec.u``; HDF5 groups likewise). Each
selected variable must be a real numeric vector: shape ``(n,)``, ``(n, 1)`` or ``(1, n)`` as
MATLAB shows it.

*dSPACE ControlDesk captures* (a ``.mat`` struct with ``X`` the time axis and ``Y(i)`` with
``Name`` and ``Data``, :mod:`hystctl.files.dspace`): a signal is chosen by its block name with
control characters dropped (``Pdrag``), its full block path, or its position ``Y(3)``
(1-based, as in MATLAB); ``VAR.`` in front picks one of several captures. The table gets
``t`` from ``X`` (else ``Capture.SamplingPeriod``) unless ``sample_rate=`` is given; a
choice that matches no signal, or several, lists the capture's signals.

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
import csv
import io
import math
import os
import re
import shutil
import stat
import tempfile
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.errors import DataError, InputError

__all__ = ["read_table", "write_table", "MAT_SUFFIXES", "HDF5_SUFFIXES", "NPZ_SUFFIXES",
           "TIME_UNITS", "DELIMITERS"]

MAT_SUFFIXES = (".mat",)
HDF5_SUFFIXES = (".h5", ".hdf5")
NPZ_SUFFIXES = (".npz",)

#: time units a time column may be in -> seconds per unit
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "min": 60.0}
#: ``delimiter=`` choices -> the character (None: runs of white space)
DELIMITERS = {"auto": "auto", ",": ",", ";": ";", "tab": "\t", "\t": "\t", "space": None,
              "|": "|"}

Selector = str | int

#: bytes read per step when checking a file's encoding (error path)
_CHUNK = 8 << 20
#: bytes of the file start searched for the header and the first rows
_HEAD = 256 << 10
#: the most read to find the header and the first data row when those lines are longer than
#: ``_HEAD`` (100,000 columns); a longer first line is refused
_HEAD_MAX = 64 << 20
#: bytes per sample limit allowed for a table read from a pipe (it is saved to a temporary
#: file first): ``HYSTCTL_MAX_SAMPLES`` rows of about ten columns
_STREAM_BYTES_PER_SAMPLE = 128
#: rows looked at to detect the decimal separator
_SAMPLE_ROWS = 200
_NUMBER = re.compile(r"[+-]?(\d+[.,]?\d*|[.,]\d+)([eE][+-]?\d+)?")


# -- helpers shared by every format ------------------------------------------------------------
def _float(text: str, decimal: str) -> float | None:
    """``text`` as a number with the decimal separator ``decimal``, else None."""
    t = text.strip()
    if "_" in t:  # Python's digit grouping (float("0_1") is 1.0) is not a number in a table
        return None
    if decimal == ",":
        if "." in t:
            return None
        t = t.replace(",", ".")
    elif "," in t:
        return None
    try:
        return float(t)
    except ValueError:
        return None


def _kind_of(text: str) -> str:
    """``"int"``, ``"dot"`` (1.5), ``"comma"`` (1,5), ``"special"`` (inf/nan) or ``"text"``."""
    t = text.strip()
    if not _NUMBER.fullmatch(t):
        if "_" in t:
            return "text"
        try:
            float(t)
        except ValueError:
            return "text"
        return "special"
    if "," in t:
        return "comma"
    if "." in t or "e" in t.lower():
        return "dot"
    return "int"


def _open_error(exc: OSError, src: str, what: str) -> DataError:
    if isinstance(exc, FileNotFoundError):
        return DataError(f"{src}: no such file")
    if isinstance(exc, IsADirectoryError):
        return DataError(f"{src}: is a directory, expected {what}")
    return DataError(f"{src}: cannot read: {exc.strerror or exc}")


# -- text tables: structure --------------------------------------------------------------------
@dataclass
class _Layout:
    """What the first lines of a text table say about the rest."""

    names: list[str]
    header: bool
    delim: str | None  # None: runs of white space
    decimal: str
    encoding: str
    data_offset: int  # byte offset of the first data row
    data_line: int  # its 1-based line number
    header_line: int  # 1-based line of the header (or of the first row)
    sample: list[tuple[int, list[str]]]  # the first data rows, as split by Python
    decimal_given: bool = False  # --decimal given (else detected from the first rows)
    plain_preamble: bool = False  # no quotes, BOM or blank lines before the data


def _line_iter(text: str, first_line: int) -> Iterator[tuple[int, str]]:
    """Physical lines (ends kept) with their 1-based numbers: ``\\n``, ``\\r\\n`` or ``\\r``."""
    yield from enumerate(io.StringIO(text, newline=""), start=first_line)


def _is_skipped(line: str, delim: str | None) -> bool:
    """A blank or comment line (a line of white space holding the delimiter is a row)."""
    s = line.strip()
    if s:
        return s.startswith("#")
    return delim is None or delim not in line.rstrip("\r\n")


def _records(text: str, first_line: int, delim: str | None
             ) -> Iterator[tuple[int, str, list[str]]]:
    """The data records of ``text``: ``(line, record text, fields)``, skipping blank/comments.

    Blank and comment lines are skipped only *between* records, so that a quoted field may
    hold a line starting with ``#``; the csv module splits the fields (pandas' C parser
    follows the same quoting rules).
    """
    lines = _line_iter(text, first_line)
    state = {"start": True, "line": 0, "parts": []}

    def feed() -> Iterator[str]:
        for n, line in lines:
            if state["start"]:
                if _is_skipped(line, delim):
                    continue
                state["start"] = False
                state["line"] = n
            state["parts"].append(line)
            yield line

    if delim is None:
        for n, line in lines:
            if not _is_skipped(line, None):
                yield n, line, line.split()
        return
    reader = csv.reader(feed(), delimiter=delim, skipinitialspace=True, strict=False)
    while True:
        state["start"], state["parts"] = True, []
        try:
            row = next(reader)
        except StopIteration:
            return
        yield state["line"], "".join(state["parts"]), [f.strip() for f in row]


def _detect_delimiter(first: str) -> str | None:
    outside = re.sub(r'"[^"]*"', "", first)
    for d in ("\t", ";"):
        if d in outside:
            return d
    if "," in outside:
        # "1,5 2,5": numbers with decimal commas separated by white space, not commas
        tokens = outside.split()
        kinds = [_kind_of(t) for t in tokens]
        if len(tokens) >= 2 and "comma" in kinds and all(k in ("comma", "int") for k in kinds):
            return None
        return ","
    return None


def _head_text(raw: bytes, src: str, encoding: str, at_eof: bool) -> str:
    if b"\x00" in raw[:4096]:
        raise DataError(f"{src}: cannot read: binary content; expected a CSV/TSV text table "
                        "(or a .mat, .h5 or .npz file by its suffix)")
    dec = codecs.getincrementaldecoder(encoding)()
    try:
        text = dec.decode(raw, final=at_eof)
    except UnicodeDecodeError as exc:
        raise _decode_error(src, raw, exc, encoding, 0) from None
    return text


def _decode_error(src: str, raw: bytes, exc: UnicodeDecodeError, encoding: str,
                  base: int) -> DataError:
    pos = base + exc.start
    line = raw.count(b"\n", 0, exc.start) + 1 if base == 0 else None
    where = f"{src}:{line}" if line is not None else src
    hint = ("; if the file was written by a program using a Windows or Latin code page, give "
            "--encoding cp1252 (or latin-1)") if encoding.replace("-", "") in ("utf8",
                                                                            "utf8sig") else ""
    name = "UTF-8" if encoding.replace("-", "") in ("utf8", "utf8sig") else encoding
    return DataError(f"{where}: cannot read: not {name} text ({exc.reason} at byte {pos})"
                     f"{hint}")


def _read_head(path: Path, src: str) -> tuple[bytes, bool]:
    """The file's first ``_HEAD`` bytes, or more (up to ``_HEAD_MAX``) until they hold three
    line breaks: a header and a first row longer than ``_HEAD`` are read whole, never cut."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(_HEAD)
            at_eof = len(raw) < _HEAD or not (more := fh.read(1))
            while not at_eof and raw.count(b"\n") + raw.count(b"\r") < 3:
                if len(raw) >= _HEAD_MAX:
                    raise DataError(f"{src}: the first lines are longer than "
                                    f"{_HEAD_MAX >> 20} MiB together; is this a data table "
                                    "(one row of samples per line)?")
                chunk = fh.read(len(raw))
                raw += more + chunk
                at_eof = not (more := fh.read(1))
    except OSError as exc:
        raise _open_error(exc, src, "a data file (CSV, TSV, .mat, .h5 or .npz)") from None
    return raw, at_eof


def _layout(path: Path, src: str, delimiter: str, decimal: str, encoding: str) -> _Layout:
    raw, at_eof = _read_head(path, src)
    bom = len(codecs.BOM_UTF8) if encoding == "utf-8-sig" and raw.startswith(
        codecs.BOM_UTF8) else 0
    text = _head_text(raw[bom:], src, "utf-8" if encoding == "utf-8-sig" else encoding, at_eof)
    if not at_eof:  # the head may end inside a line: keep whole lines only
        cut = max(text.rfind("\n"), text.rfind("\r"))
        text = text[: cut + 1] if cut >= 0 else text
    first = next((line for _, line in _line_iter(text, 1) if not _is_skipped(line, None)), None)
    if first is None:
        if at_eof:
            raise DataError(f"{src}: the file has no data rows")
        raise DataError(f"{src}: no data in the first {_HEAD >> 10} KiB (only comments or "
                        "blank lines); is this a data table?")
    if delimiter == "auto":
        delim = _detect_delimiter(first)
        if delim == "," and decimal == ",":
            raise InputError(
                f"--decimal ,: {src}: the fields are separated by commas, so a decimal comma "
                "would be ambiguous; quote the numbers, or export with ';' or tab between fields"
            )
    else:
        delim = DELIMITERS[delimiter]
    recs = []
    for rec in _records(text, 1, delim):
        recs.append(rec)
        if len(recs) > _SAMPLE_ROWS:
            break
    if not at_eof and len(recs) <= _SAMPLE_ROWS and recs:
        recs = recs[:-1] or recs  # the last record of a cut head may be incomplete
    line1, _, fields1 = recs[0]
    kinds1 = [_kind_of(f) for f in fields1]
    header = any(k == "text" for k in kinds1)
    data = recs[1:] if header else recs
    given = decimal != "auto"
    if not given:
        decimal = _detect_decimal(src, data if data else recs, delim)
    if header:
        names = fields1
        dup = sorted(n for n, c in Counter(names).items() if c > 1)
        if dup:
            raise DataError(f"{src}:{line1}: duplicate column name(s) {dup} in the header"
                            + _header_hint(names, delim))
    else:
        names = [str(i) for i in range(len(fields1))]
    # byte offset of the first data row: encode the text before it
    if header and not data:
        raise DataError(f"{src}: the file has a header (line {line1}) but no data rows")
    data_line = data[0][0] if data else line1
    for i, (n, rec, fields) in enumerate(data[:_SAMPLE_ROWS]):  # pandas takes its width
        if len(fields) != len(names):                              # from the first rows
            last = at_eof and i == len(data) - 1
            raise _width_error(src, _Layout(names, header, delim, decimal, encoding, 0, 0,
                                            line1, []), n, len(fields), rec, last)
    pre = [line for _, (_, line) in zip(range(data_line - 1), _line_iter(text, 1),
                                        strict=False)]
    before = "".join(pre)
    offset = bom + len(before.encode("utf-8" if encoding == "utf-8-sig" else encoding))
    return _Layout(names=names, header=header, delim=delim, decimal=decimal, encoding=encoding,
                   data_offset=offset, data_line=data_line, header_line=line1,
                   sample=[(n, f) for n, _, f in data[:_SAMPLE_ROWS]], decimal_given=given,
                   plain_preamble=('"' not in before and not bom
                                   and all(line.strip() for line in pre)))


def _header_hint(names: list[str], delim: str | None) -> str:
    numeric = [n for n in names if _kind_of(n) != "text" or re.fullmatch(r"[-\d.,;\s+eE]+", n)]
    if numeric:
        return ("; the first line looks like numbers, not a header: if the file is "
                "semicolon-separated with decimal commas give --delimiter ';' --decimal ','")
    return ""


def _detect_decimal(src: str, rows: list, delim: str | None) -> str:
    comma = dot = None
    for n, _, fields in rows:
        for f in fields:
            k = _kind_of(f)
            if k == "comma" and comma is None:
                comma = (n, f)
            elif k == "dot" and "." in f and dot is None:
                dot = (n, f)
    if comma and dot:
        raise DataError(
            f"{src}: mixed decimal separators: line {dot[0]} has {dot[1]!r}, line {comma[0]} has "
            f"{comma[1]!r}; fix the file or give --decimal . or --decimal ,"
        )
    return "," if comma else "."


# -- text tables: the checking pass ------------------------------------------------------------
def _irregular(path: Path, src: str, lay: _Layout) -> bool:
    """Whether the data part holds quotes or ``#`` (then Python splits the records first).

    A memory-mapped search (memchr speed, no copy); a NUL byte is refused here too.
    """
    import mmap

    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size <= lay.data_offset:
            return False
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            nul = mm.find(b"\x00", lay.data_offset)
            if nul >= 0:
                raise DataError(f"{src}: cannot read: binary content (a NUL byte at byte "
                                f"{nul}); expected a text table")
            return mm.find(b'"', lay.data_offset) >= 0 or mm.find(b"#", lay.data_offset) >= 0


def _check_encoding(path: Path, src: str, lay: _Layout) -> DataError | None:
    """The first undecodable byte of the data part as a message (error path)."""
    dec = codecs.getincrementaldecoder("utf-8" if lay.encoding == "utf-8-sig"
                                       else lay.encoding)()
    pos = lay.data_offset
    with open(path, "rb") as fh:
        fh.seek(pos)
        while True:
            chunk = fh.read(_CHUNK)
            try:
                dec.decode(chunk, final=not chunk)
            except UnicodeDecodeError as exc:
                fh.seek(0)
                line = fh.read(pos + exc.start).count(b"\n") + 1
                err = _decode_error(src, b"", exc, lay.encoding, pos)
                return DataError(f"{src}:{line}:" + err.message[len(src) + 1:])
            if not chunk:
                return None
            pos += len(chunk)


def _data_text(path: Path, lay: _Layout) -> str:
    with open(path, "rb") as fh:
        fh.seek(lay.data_offset)
        raw = fh.read()
    return raw.decode("utf-8" if lay.encoding == "utf-8-sig" else lay.encoding,
                      errors="replace")


def _record_at(path: Path, lay: _Layout, index: int) -> tuple[int, list[str], str]:
    """Line, fields and text of data record ``index`` (0-based; error path only)."""
    for i, (n, rec, fields) in enumerate(_records(_data_text(path, lay), lay.data_line,
                                                  lay.delim)):
        if i == index:
            return n, fields, rec
    raise IndexError(index)  # pragma: no cover - callers pass an index pandas produced


def _width_error(src: str, lay: _Layout, n: int, found: int, rec: str, last: bool
                 ) -> DataError:
    cut = ""
    if last and not rec.endswith(("\n", "\r")) and found < len(lay.names):
        cut = " (the last line has no line end: was the file cut off while being written?)"
    return DataError(
        f"{src}:{n}: expected {len(lay.names)} fields (as the "
        f"{'header' if lay.header else 'first row'}), found {found}; every row needs a value "
        f"in every column{cut}"
    )


def _find_width_error(path: Path, src: str, lay: _Layout) -> DataError:
    recs = list(_records(_data_text(path, lay), lay.data_line, lay.delim))
    for i, (n, rec, fields) in enumerate(recs):
        if len(fields) != len(lay.names):
            return _width_error(src, lay, n, len(fields), rec, i == len(recs) - 1)
    return DataError(f"{src}: cannot parse: the rows do not all have {len(lay.names)} fields")


def _parse(path: Path, src: str, lay: _Layout) -> tuple[pd.DataFrame, list[int] | None]:
    """All columns of the data part, as pandas parsed them; line numbers on the slow path."""
    irregular = _irregular(path, src, lay)
    kw = dict(header=None, sep=lay.delim if lay.delim is not None else r"\s+",
              decimal=lay.decimal, engine="c", quotechar='"', skip_blank_lines=True,
              dtype=None)
    lines = None
    try:
        if irregular:
            recs = list(_records(_data_text(path, lay), lay.data_line, lay.delim))
            width = len(lay.names)
            for i, (n, rec, fields) in enumerate(recs):
                if len(fields) != width:
                    raise _width_error(src, lay, n, len(fields), rec, i == len(recs) - 1)
            lines = [n for n, _, _ in recs]
            body = "".join(rec if rec.endswith(("\n", "\r")) else rec + "\n"
                           for _, rec, _ in recs)
            # a quote after "field, " must open a quoted field (as the csv module split it);
            # on the fast path no quotes follow and leading blanks do not change a number,
            # so the (costly, about 30 %) option is left off there
            df = (pd.read_csv(io.StringIO(body), skipinitialspace=lay.delim is not None, **kw)
                  if body else pd.DataFrame())
        elif lay.plain_preamble and (lay.header and lay.data_line == lay.header_line + 1
                                     or not lay.header and lay.data_line == 1):
            # from the path, the header line read (and ignored) by pandas itself: about 30 %
            # faster than skipping lines, and eligible for pandas' parallel reader. The
            # first rows have the header's width (checked above), so pandas cannot take a
            # longer first row's extra fields for an index.
            kw["header"] = lay.header_line - 1 if lay.header else None
            df = pd.read_csv(path, encoding=lay.encoding, **kw)
        else:
            with open(path, "rb") as fh:
                fh.seek(lay.data_offset)
                df = pd.read_csv(fh, encoding="utf-8" if lay.encoding == "utf-8-sig"
                                 else lay.encoding, **kw)
    except pd.errors.EmptyDataError:
        df = pd.DataFrame()
    except pd.errors.ParserError:  # a row with more fields than the first
        raise _find_width_error(path, src, lay) from None
    except UnicodeDecodeError:
        raise (_check_encoding(path, src, lay)
               or DataError(f"{src}: cannot read: not {lay.encoding} text")) from None
    if df.shape[1] != len(lay.names) and len(df):
        raise _find_width_error(path, src, lay)
    if lines is not None and len(df) != len(lines):  # pragma: no cover - csv and pandas agree
        raise DataError(f"{src}: cannot parse consistently: {len(lines)} records found, "
                        f"pandas read {len(df)}; check the quotes in the file")
    if lines is None and len(df) and df.iloc[:, -1].isna().any():
        # pandas fills a row cut short with NaN from its last field on (a longer row is a
        # ParserError): a missing last value is either such a row or an empty field; the
        # records say which (a short row is an error; an empty field is judged by its column)
        recs = list(_records(_data_text(path, lay), lay.data_line, lay.delim))
        for i, (n, rec, fields) in enumerate(recs):
            if len(fields) != len(lay.names):
                raise _width_error(src, lay, n, len(fields), rec, i == len(recs) - 1)
    return df, lines


def _bad_value(path: Path, src: str, lay: _Layout, lines: list[int] | None, i: int, j: int,
               name: str) -> DataError:
    n, fields, _ = _record_at(path, lay, i)
    if lines is not None:
        n = lines[i]
    v = fields[j] if j < len(fields) else ""
    where = f"{src}:{n}: column {name!r}"
    if v == "":
        return DataError(f"{where}: an empty field is not a number")
    x = _float(v, lay.decimal)
    if x is not None and not math.isfinite(x):
        return DataError(f"{where}: value {v!r} is NaN or infinite; remove or fill the row")
    sep = "decimal comma" if lay.decimal == "," else "decimal point"
    why = f"--decimal {lay.decimal}" if lay.decimal_given else "from its first rows"
    k = _kind_of(v)
    if k == "comma" and lay.decimal == ".":
        hint = (f"; the file is read with a {sep} ({why}); if it uses decimal commas give "
                "--decimal ,")
    elif k == "dot" and lay.decimal == ",":
        hint = (f"; the file is read with a {sep} ({why}), but this field has a decimal point"
                + (": mixed separators" if not lay.decimal_given else "; give --decimal ."))
    elif lay.delim is not None and any(d in v for d in ";\t|" if d != lay.delim):
        other = next(d for d in ";\t|" if d != lay.delim and d in v)
        hint = (f"; it holds {'a tab' if other == chr(9) else repr(other)}: are the fields "
                "separated by that? (--delimiter)")
    else:
        hint = ""
    return DataError(f"{where}: {v!r} is not a number{hint}")


def _text_column(df: pd.DataFrame, j: int, path: Path, src: str, lay: _Layout,
                 lines: list[int] | None, name: str) -> np.ndarray:
    col = df.iloc[:, j]
    kind = col.dtype.kind if isinstance(col.dtype, np.dtype) else "O"
    if kind in "iu":
        return col.to_numpy(dtype=float)
    if kind == "f":
        arr = col.to_numpy()
        bad = ~np.isfinite(arr)
    else:  # text, bool or huge integers: a field pandas could not read as a number
        if kind == "b":
            raise _bad_value(path, src, lay, lines, 0, j, name)
        arr = np.array([_float(str(v), lay.decimal) if isinstance(v, str) else float(v)
                        for v in col], dtype=object)
        none = np.array([v is None for v in arr])
        if none.any():
            raise _bad_value(path, src, lay, lines, int(np.argmax(none)), j, name)
        arr = arr.astype(float)
        bad = ~np.isfinite(arr)
    if bad.any():
        raise _bad_value(path, src, lay, lines, int(np.argmax(bad)), j, name)
    return np.ascontiguousarray(arr, dtype=float)


# -- binary formats ----------------------------------------------------------------------------
def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            if not k.startswith("__"):
                _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def _check_declared(src: str, name: str, shape: tuple) -> None:
    """Refuse a variable whose declared shape holds more values than the sample limit,
    before any of it is read (a 2 kB compressed file can declare 1e9 samples)."""
    from hystctl.resources import limit

    n = math.prod(int(d) for d in shape)
    cap = limit("samples", error=DataError)
    if n > cap:
        raise DataError(f"{src}: variable {name!r} declares shape {tuple(shape)}, {n:,} values, "
                        f"beyond the limit of {int(cap):,} samples; select a shorter record, "
                        "or raise HYSTCTL_MAX_SAMPLES if this is intended")


def _read_mat(path: Path, src: str, names: Sequence[str] | None = None
              ) -> dict[str, np.ndarray]:
    return _read_mat_captures(path, src, names)[0]


def _read_mat_captures(path: Path, src: str, names: Sequence[str] | None = None
                       ) -> tuple[dict, dict]:
    """The flattened variables of a ``.mat`` file and its dSPACE captures (:mod:`.dspace`).

    With ``names`` (the selectors), only the variables they name are read, each sized first
    (:func:`_check_declared`); a selector that names no variable of the file (a dSPACE
    signal such as ``Pdrag`` or ``Y(3)``, inside a capture's struct) has every variable read,
    each still sized first.
    """
    import scipy.io

    from hystctl.files.dspace import find_captures

    if not path.exists():
        raise DataError(f"{src}: no such file")
    if path.is_dir():
        raise DataError(f"{src}: is a directory, expected a .mat file")
    try:
        tops, others = None, []
        if names is not None:  # only the selected variables are read, each sized first
            tops = sorted({str(n).split(".")[0] for n in names})
            found = scipy.io.whosmat(str(path))
            if not {name for name, _, _ in found} & set(tops):
                tops = None  # dSPACE signals live inside a capture's struct: read them all
            for name, shape, _ in found:
                if tops is None or name in tops:
                    _check_declared(src, name, shape)
                else:
                    others.append(name)
        data = scipy.io.loadmat(str(path), simplify_cells=True, variable_names=tops)
    except DataError:
        raise
    except NotImplementedError:  # MATLAB v7.3: an HDF5 file behind a 512-byte header
        return _read_hdf5(path, src), {}
    except OSError as exc:
        raise _open_error(exc, src, "a .mat file") from None
    except Exception as exc:  # scipy raises ValueError, MatReadError, TypeError ...
        raise DataError(f"{src}: cannot read as a MATLAB .mat file: {exc}") from None
    out: dict[str, np.ndarray] = {}
    _flatten("", data, out)
    for name in others:  # not read: named in a message listing the file's variables
        out.setdefault(name, _UNREAD)
    return out, find_captures(data)


# -- dSPACE ControlDesk captures (hystctl.files.dspace)
def _capture_of(caps: dict, sel, src: str, what: str):
    """``(capture, selector within it)``: the one capture, or the one its prefix names."""
    if isinstance(sel, str):
        var, dot, rest = sel.partition(".")
        if dot and var in caps and rest:
            return caps[var], rest
    if len(caps) == 1:
        return next(iter(caps.values())), sel
    raise DataError(f"{src}: {what} {sel!r}: the file holds {len(caps)} dSPACE captures "
                    f"({', '.join(sorted(caps))}); prefix the signal with one, e.g. "
                    f"{sorted(caps)[0]}.Y(1)")


def _is_capture_time(caps: dict, sel) -> bool:
    if not (caps and isinstance(sel, str)):
        return False
    var, dot, rest = sel.partition(".")
    return sel.strip() == "X" or (dot and var in caps and rest.strip() == "X")


#: a variable of a .mat file that was not selected, hence not read
_UNREAD = np.zeros(0)


class _H5Var:
    """A variable of an HDF5 / MATLAB v7.3 file: read only when selected."""

    def __init__(self, path: Path, name: str, shape: tuple, dtype, mclass: str, empty: bool):
        self.path, self.name, self.mclass, self.empty = path, name, mclass, empty
        # MATLAB writes column-major arrays, so h5py sees them transposed: report MATLAB's shape
        self.shape = tuple(reversed(shape)) if mclass else tuple(shape)
        self.dtype = dtype

    def read(self) -> np.ndarray:
        import h5py

        _check_declared(str(self.path), self.name, self.shape)
        if self.empty:
            return np.zeros((0,))
        with h5py.File(self.path, "r") as f:
            return np.asarray(f[self.name.replace(".", "/")][()])


def _read_hdf5(path: Path, src: str) -> dict[str, _H5Var]:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        if not path.exists():
            raise DataError(f"{src}: no such file") from None
        raise DataError(f"{src}: cannot read as a MATLAB v7.3 / HDF5 file: {exc}") from None
    out: dict[str, _H5Var] = {}
    with f:
        def visit(name, obj):
            if name.startswith("#") or "/#" in name:  # MATLAB's references and subsystem
                return
            if isinstance(obj, h5py.Dataset):
                mclass = obj.attrs.get("MATLAB_class", b"")
                mclass = mclass.decode() if isinstance(mclass, bytes) else str(mclass)
                empty = bool(obj.attrs.get("MATLAB_empty", 0))
                out[name.replace("/", ".")] = _H5Var(path, name.replace("/", "."), obj.shape,
                                                      obj.dtype, mclass, empty)

        f.visititems(visit)
    return out


class _NpzVar:
    """An array of a ``.npz`` file: its declared shape and dtype from the ``.npy`` header,
    decompressed only when selected (and only when its shape is within the limits)."""

    mclass, empty = "", False

    def __init__(self, path: Path, name: str, shape: tuple, dtype):
        self.path, self.name, self.shape, self.dtype = path, name, tuple(shape), dtype

    def read(self) -> np.ndarray:
        _check_declared(str(self.path), self.name, self.shape)
        try:
            with np.load(self.path, allow_pickle=False) as z:
                return z[self.name]
        except Exception as exc:  # BadZipFile, zlib.error, ValueError: a damaged member
            raise DataError(f"{self.path}: cannot read variable {self.name!r} of the .npz "
                            f"file: {exc}") from None


def _npz_header(z, name: str) -> tuple[tuple, np.dtype]:
    """The shape and dtype an ``.npz`` member declares, read from its header alone."""
    with z.zip.open(f"{name}.npy") as fh:
        version = np.lib.format.read_magic(fh)
        read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read(fh)
    return shape, dtype


def _read_npz(path: Path, src: str) -> dict[str, _NpzVar]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: _NpzVar(path, k, *_npz_header(z, k)) for k in z.files}
    except OSError as exc:
        if isinstance(exc, (FileNotFoundError, IsADirectoryError)):
            raise _open_error(exc, src, "a .npz file") from None
        raise DataError(f"{src}: cannot read as a NumPy .npz file: {exc}") from None
    except Exception as exc:  # BadZipFile, EOFError; ValueError: object arrays need pickles
        raise DataError(f"{src}: cannot read as a NumPy .npz file: {exc}") from None


def _var_column(data: dict, sel: Selector, src: str, what: str) -> np.ndarray:
    names = sorted(data)
    if not isinstance(sel, str) or sel not in data:
        shown = ", ".join(repr(n) for n in names[:40]) + (", ..." if len(names) > 40 else "")
        raise DataError(
            f"{src}: {what} variable {sel!r} not found; variables in the file: "
            f"{shown or '(none)'} (variables are chosen by name; a struct field as name.field)"
        )
    v = data[sel]
    if isinstance(v, _H5Var | _NpzVar):
        shape, mclass = v.shape, v.mclass
        if mclass in ("char", "cell", "struct", "function_handle") or v.dtype.names:
            what_is = "complex" if v.dtype.names and "imag" in v.dtype.names else (
                mclass or "compound")
            raise DataError(f"{src}: variable {sel!r} is {what_is}, expected real numbers")
        if len(shape) > 2 or (len(shape) == 2 and min(shape) != 1) or v.empty:
            raise DataError(f"{src}: variable {sel!r} has shape {shape if not v.empty else (0,)}"
                            "; expected a vector (n,), (n, 1) or (1, n)")
        v = v.read()
    v = np.asarray(v)
    if v.dtype == object:
        raise DataError(f"{src}: variable {sel!r} is a cell or struct array, expected real "
                        "numbers")
    if v.ndim > 2 or (v.ndim == 2 and min(v.shape) != 1) or v.size == 0:
        raise DataError(
            f"{src}: variable {sel!r} has shape {v.shape}; expected a vector (n,), (n, 1) or (1, n)"
        )
    if not (np.issubdtype(v.dtype, np.number) or v.dtype == bool) or np.iscomplexobj(v):
        raise DataError(f"{src}: variable {sel!r} is {v.dtype}, expected real numbers")
    v = v.astype(float).ravel()
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"{src}: variable {sel!r}: element {i} (0-based) is {v[i]!r}; NaN or infinite"
        )
    return v


# -- options -----------------------------------------------------------------------------------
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
        Decimal separator of a text table (module docstring).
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
    if _is_stream(path):
        with _spooled(path, src) as copy:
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

    out: dict[str, np.ndarray] = {}
    where: dict[str, str] = {}
    names_of: dict[str, str] = {}
    row_line = None  # text tables: sample index -> line, for the time message
    attrs: dict = {}
    suffix = path.suffix.lower()
    caps: dict = {}
    capture_time = None  # (capture, raster) whose X gives t
    if suffix in MAT_SUFFIXES + HDF5_SUFFIXES + NPZ_SUFFIXES:
        if suffix in MAT_SUFFIXES:
            data, caps = _read_mat_captures(path, src, [str(sel) for _, sel, _ in wanted])
        elif suffix in HDF5_SUFFIXES:
            data = _read_hdf5(path, src)
        else:
            data = _read_npz(path, src)
        for name, sel, what in wanted:
            key = name or str(sel)
            if name == "t" and _is_capture_time(caps, sel):
                capture_time = (_capture_of(caps, sel, src, what)[0], None)
                continue
            if caps and not (isinstance(sel, str) and sel in data):
                cap, inner = _capture_of(caps, sel, src, what)
                out[key], spath, raster = cap.column(inner, src, what)
                where[key] = f"signal {spath!r}"
                names_of[key] = spath.split("/")[-2] if spath.count("/") >= 1 else spath
                if capture_time is None or capture_time[1] is None:
                    capture_time = (capture_time[0] if capture_time else cap, raster)
                continue
            out[key] = _var_column(data, sel, src, what)
            where[key] = f"variable {sel!r}"
            names_of[key] = str(sel)
        lengths = {k: v.size for k, v in out.items()}
        if len(set(lengths.values())) > 1:
            desc = ", ".join(f"{where[k]} has {n}" for k, n in lengths.items())
            raise DataError(f"{src}: the selected variables have unequal lengths ({desc} samples)")
    else:
        lay = _layout(path, src, delimiter, decimal, enc)
        df, lines = _parse(path, src, lay)
        for name, sel, what in wanted:
            j = _resolve(sel, lay.names, src, what)
            key = name or lay.names[j]
            out[key] = _text_column(df, j, path, src, lay, lines, lay.names[j]) if len(df) \
                else np.zeros(0)
            where[key] = f"column {lay.names[j]!r}"
            names_of[key] = lay.names[j]
        del df

        def row_line(i: int, lay=lay, lines=lines) -> str:
            n = lines[i] if lines is not None else _record_at(path, lay, i)[0]
            return f"{src}:{n}"

        attrs.update(decimal=lay.decimal, delimiter={None: "space", "\t": "tab"}.get(
            lay.delim, lay.delim))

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


def _is_stream(path: Path) -> bool:
    """A pipe, FIFO, socket or character device (``/dev/stdin``): readable once only."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False  # missing or unreadable: the reader's own message
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


@contextmanager
def _spooled(path: Path, src: str) -> Iterator[Path]:
    """``path`` (a stream) copied once into a temporary file of the same suffix, removed
    after; refused beyond the sample limit's bytes (a stream may never end)."""
    from hystctl.resources import limit

    cap = int(limit("samples", error=DataError) * _STREAM_BYTES_PER_SAMPLE)
    folder = tempfile.mkdtemp(prefix="hystctl-stream-")
    copy = Path(folder) / f"stream{path.suffix}"
    try:
        try:
            with open(path, "rb") as src_fh, open(copy, "wb") as out:
                while chunk := src_fh.read(1 << 20):
                    out.write(chunk)
                    if out.tell() > cap:
                        raise DataError(
                            f"{src}: a stream of more than {cap >> 20} MiB; a table read from "
                            "a pipe may hold at most HYSTCTL_MAX_SAMPLES x "
                            f"{_STREAM_BYTES_PER_SAMPLE} bytes: save it to a file, or raise "
                            "HYSTCTL_MAX_SAMPLES")
        except OSError as exc:
            raise DataError(f"{src}: cannot read the stream: {exc.strerror or exc}") from None
        yield copy
    finally:
        shutil.rmtree(folder, ignore_errors=True)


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


# -- writing -----------------------------------------------------------------------------------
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
