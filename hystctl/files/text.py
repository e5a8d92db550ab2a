"""Text tables (CSV, TSV, scope and logger exports): sniffed, parsed by pandas, checked.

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

:func:`read_columns` is this module's entry point; :func:`hystctl.files.datafile.read_table`
calls it and does the checks common to every format (time axis, window, sample count).
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import mmap
import os
import re
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from hystctl.errors import DataError, InputError
from hystctl.files.source import open_error

__all__ = ["read_columns", "TextColumns", "DELIMITERS"]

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
#: rows looked at to detect the decimal separator
_SAMPLE_ROWS = 200
_NUMBER = re.compile(r"[+-]?(\d+[.,]?\d*|[.,]\d+)([eE][+-]?\d+)?")


class TextColumns(NamedTuple):
    """The selected columns of a text table, as :func:`read_columns` returns them."""

    #: output name -> the column's values, float64
    values: dict[str, np.ndarray]
    #: output name -> how messages call it (``"column 'u'"``)
    where: dict[str, str]
    #: output name -> the file's column name
    names: dict[str, str]
    #: 0-based sample index -> ``"FILE:LINE"`` (for the time axis' message)
    line_of: Callable[[int], str]
    #: ``decimal`` and ``delimiter`` as read, for the table's ``attrs``
    attrs: dict[str, str | None]


def read_columns(path: Path, src: str, wanted: Sequence[tuple[str | None, Selector, str]], *,
                 delimiter: str, decimal: str, encoding: str) -> TextColumns:
    """The selected columns of a text table, each checked to be finite numbers.

    Parameters
    ----------
    path : Path
        A regular file (a stream is spooled first, :mod:`hystctl.files.source`).
    src : str
        How messages name the file.
    wanted : sequence of (name, selector, label)
        Output name (None: the file's column name), header name or 0-based index, and how
        messages call the selection (``"--input"``).
    delimiter, decimal : str
        As :func:`hystctl.files.datafile.read_table` takes them (checked there).
    encoding : str
        A codec name; ``"utf-8-sig"`` for UTF-8 with an optional byte-order mark.

    Raises
    ------
    DataError
        One message naming the file, the column and the line.
    InputError
        A decimal comma asked for in a comma-separated file.
    """
    lay = _layout(path, src, delimiter, decimal, encoding)
    df, lines = _parse(path, src, lay)
    out: dict[str, np.ndarray] = {}
    where: dict[str, str] = {}
    names_of: dict[str, str] = {}
    for name, sel, what in wanted:
        j = _resolve(sel, lay.names, src, what)
        key = name or lay.names[j]
        out[key] = _text_column(df, j, path, src, lay, lines, lay.names[j]) if len(df) \
            else np.zeros(0)
        where[key] = f"column {lay.names[j]!r}"
        names_of[key] = lay.names[j]
    del df

    def line_of(i: int) -> str:
        n = lines[i] if lines is not None else _record_at(path, lay, i)[0]
        return f"{src}:{n}"

    attrs = dict(decimal=lay.decimal, delimiter={None: "space", "\t": "tab"}.get(
        lay.delim, lay.delim))
    return TextColumns(out, where, names_of, line_of, attrs)


# -- numbers as written in a field ------------------------------------------------------------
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
        raise open_error(exc, src, "a data file (CSV, TSV, .mat, .h5 or .npz)") from None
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




# -- selecting a column ------------------------------------------------------------------------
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
