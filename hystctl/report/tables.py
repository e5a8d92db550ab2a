"""Table writers: CSV (the data), Markdown (the index document) and LaTeX booktabs (papers).

The CSV keeps every digit a reviewer or CI may compare (long/tidy form, ``%.10g``); the
Markdown and LaTeX forms are for reading and take *display* frames, usually wider and already
rounded to text. Cells that are NaN render as a dash (``–`` in Markdown, ``--`` in LaTeX);
strings pass through (escaped for LaTeX). A two-level column :class:`pandas.MultiIndex`
becomes a grouped header: ``\\multicolumn`` + ``\\cmidrule`` in LaTeX, "group: column" in
Markdown, which has no multi-row header.

The layout is pandas' own: :meth:`pandas.DataFrame.to_markdown` (tabulate's ``pipe`` format)
and :meth:`pandas.io.formats.style.Styler.to_latex` (jinja2). Cells are formatted to text here
first, so neither library re-parses a number: the output depends only on the cell text and on
the pinned versions of tabulate and pandas (``requirements.lock``), byte for byte.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["CSV_FLOAT_FORMAT", "Block", "format_cell", "latex_escape", "to_markdown",
           "to_latex", "write_csv", "write_table"]

#: float format of every CSV table: enough digits for regression checks, stable text
CSV_FLOAT_FORMAT = "%.10g"

_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
}


@dataclass(frozen=True)
class Block:
    """One display table of a table file: its caption, LaTeX label and frame.

    Attributes
    ----------
    caption : str
        Plain text: the Markdown block's bold title (and the LaTeX caption by default).
    label : str
        LaTeX ``\\label`` (e.g. ``"tab:table2-erms"``).
    frame : DataFrame
        Display frame: one or two column levels, the index is not written.
    latex_caption : str
        LaTeX ``\\caption`` when it should differ (a paper numbers its own tables); plain
        text, escaped when written.
    """

    caption: str
    label: str
    frame: pd.DataFrame
    latex_caption: str = ""


def _is_nan(value) -> bool:
    return value is None or (isinstance(value, float | np.floating) and math.isnan(value))


def format_cell(value, *, digits: int = 2, na: str = "–") -> str:
    """One cell as text: floats with ``digits`` decimals, NaN/None as ``na``, else ``str``.

    Parameters
    ----------
    value : object
        Cell value.
    digits : int
        Decimals of a float.
    na : str
        Text of a missing value.
    """
    if _is_nan(value):
        return na
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return f"{float(value):.{digits}f}"
    return str(value)


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain ``text`` (no math passes through)."""
    return "".join(_LATEX_SPECIAL.get(c, c) for c in text)


def _numeric_columns(df: pd.DataFrame) -> list[bool]:
    out = []
    for k in range(df.shape[1]):
        col = df.iloc[:, k]
        if pd.api.types.is_numeric_dtype(col):
            out.append(True)
        else:
            # strings holding numbers (already formatted) align like numbers
            vals = [v for v in col if not _is_nan(v)]
            out.append(bool(vals) and all(_looks_numeric(str(v)) for v in vals))
    return out


def _looks_numeric(text: str) -> bool:
    t = text.strip().lstrip("<>≈~+-−").replace("−", "-")
    try:
        float(t)
    except ValueError:
        return t in ("–", "-", "")
    return True


def _digits(digits: int | dict[str, int], name: str) -> int:
    return digits.get(name, 2) if isinstance(digits, dict) else digits


def _text_frame(df: pd.DataFrame, names: Sequence[str], digits, na: str, escape=None
                ) -> pd.DataFrame:
    """``df`` with every cell formatted to text (``names``: the digits key of each column)."""
    cols = {}
    for k, name in enumerate(names):
        d = _digits(digits, name)
        cells = [format_cell(v, digits=d, na=na) for v in df.iloc[:, k].tolist()]
        cols[k] = [c if escape is None or c == na else escape(c) for c in cells]
    out = pd.DataFrame(cols, index=range(len(df)))
    out.columns = df.columns
    return out


def to_markdown(df: pd.DataFrame, *, digits: int | dict[str, int] = 2, na: str = "–") -> str:
    """GitHub-flavoured Markdown pipe table of ``df`` (numbers right-aligned).

    Parameters
    ----------
    df : DataFrame
        Display frame; the index is not written (reset it first if it matters).
    digits : int or dict
        Decimals of float cells, or ``{column: decimals}`` (flattened column names).
    na : str
        Text of a missing value.

    Returns
    -------
    str
        The table, one line per row, ending with a newline.
    """
    if isinstance(df.columns, pd.MultiIndex):
        header = [": ".join(str(p) for p in col if str(p)) for col in df.columns]
    else:
        header = [str(c) for c in df.columns]
    text = _text_frame(df, header, digits, na)
    # a pipe inside a cell would end it
    text = text.map(lambda s: s.replace("|", "\\|"))
    text.columns = [h.replace("|", "\\|") for h in header]
    align = tuple("right" if n else "left" for n in _numeric_columns(df))
    md = text.to_markdown(index=False, tablefmt="pipe", disable_numparse=True, colalign=align)
    return md + "\n"


def to_latex(
    df: pd.DataFrame,
    *,
    caption: str = "",
    label: str = "",
    digits: int | dict[str, int] = 2,
    na: str = "--",
) -> str:
    """LaTeX ``table`` with a booktabs ``tabular`` of ``df``.

    Needs ``\\usepackage{booktabs}``. Numeric columns are right-aligned, others left; a
    two-level header spans each group with ``\\multicolumn`` and rules it with ``\\cmidrule``.

    Parameters
    ----------
    df : DataFrame
        Display frame (one- or two-level columns; the index is not written).
    caption, label : str
        ``\\caption`` (plain text, escaped here) and ``\\label`` (omitted when empty).
    digits : int or dict
        Decimals of float cells, or ``{column: decimals}`` keyed by the last header level.
    na : str
        Text of a missing value (``--`` renders as an en dash).

    Returns
    -------
    str
    """
    multi = isinstance(df.columns, pd.MultiIndex)
    last = [str(c[-1]) if multi else str(c) for c in df.columns]
    text = _text_frame(df, last, digits, na, escape=latex_escape)
    spec = "".join("r" if n else "l" for n in _numeric_columns(df))
    styler = (
        text.style.hide(axis="index")
        .format_index(latex_escape, axis="columns", escape=None)
    )
    tex = styler.to_latex(
        column_format=spec, position="htbp", position_float="centering", hrules=True,
        label=label or None, caption=latex_escape(caption) if caption else None,
        multicol_align="c",
    )
    if multi:
        tex = _add_cmidrules(tex, [str(c[0]) for c in df.columns])
    return tex


def _add_cmidrules(tex: str, top: list[str]) -> str:
    """A ``\\cmidrule`` under every spanned group of the top header row (booktabs style).

    Styler writes ``\\multicolumn`` spans but no rules under them; the spans are the runs of
    equal, non-empty top-level names.
    """
    rules, k = [], 0
    while k < len(top):
        j = k
        while j + 1 < len(top) and top[j + 1] == top[k]:
            j += 1
        if j > k and top[k]:
            rules.append(f"\\cmidrule(lr){{{k + 1}-{j + 1}}}")
        k = j + 1
    if not rules:
        return tex
    lines = tex.split("\n")
    i = lines.index("\\toprule")
    lines.insert(i + 2, " ".join(rules))
    return "\n".join(lines)


def write_csv(data: pd.DataFrame, path: str | Path) -> Path:
    """``data`` as CSV in full precision (``%.10g``), no index, ``\\n`` line ends."""
    path = Path(path)
    # lineterminator fixed so the bytes do not depend on the platform
    data.to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
    return path


def write_table(data: pd.DataFrame, directory: str | Path, stem: str,
                blocks: Sequence[Block]) -> dict[str, Path]:
    """Write ``stem.csv`` (``data``), ``stem.md`` and ``stem.tex`` (the display ``blocks``).

    Parameters
    ----------
    data : DataFrame
        The tidy table, written in full precision (``%.10g``) without the index.
    directory : path
        Existing folder.
    stem : str
        File name without suffix (e.g. ``"table2"``).
    blocks : sequence of Block
        The display tables, in order: Markdown blocks titled by their caption in bold, LaTeX
        ``table`` environments with caption and label.

    Returns
    -------
    dict
        ``{"csv": path, "md": path, "tex": path}``.
    """
    directory = Path(directory)
    paths = {ext: directory / f"{stem}.{ext}" for ext in ("csv", "md", "tex")}
    write_csv(data, paths["csv"])
    md = "\n".join(f"**{b.caption}**\n\n{to_markdown(b.frame)}" for b in blocks)
    paths["md"].write_text(md, encoding="utf-8")
    tex = "\n".join(to_latex(b.frame, caption=b.latex_caption or b.caption, label=b.label)
                    for b in blocks)
    paths["tex"].write_text(tex, encoding="utf-8")
    return paths
