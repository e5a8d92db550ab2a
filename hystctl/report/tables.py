"""Table writers: CSV (the data), Markdown (the index document) and LaTeX booktabs (papers).

The CSV keeps every digit a reviewer or CI may compare (long/tidy form, ``%.10g``); the
Markdown and LaTeX forms are for reading and take a *display* frame, usually wider and rounded.
Cells that are NaN render as a dash; strings pass through (escaped for LaTeX). A two-level
column :class:`pandas.MultiIndex` becomes a grouped header (``\\multicolumn`` + ``\\cmidrule``
in LaTeX, "group: column" in Markdown, which has no multi-row header).

No third-party formatter is needed (pandas' own ``to_markdown``/``Styler.to_latex`` pull in
tabulate/jinja2, which hystctl does not depend on).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["CSV_FLOAT_FORMAT", "format_cell", "to_markdown", "to_latex", "write_table"]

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


def _header_levels(df: pd.DataFrame) -> list[list[str]]:
    if isinstance(df.columns, pd.MultiIndex):
        return [[str(x) for x in df.columns.get_level_values(k)] for k in range(df.columns.nlevels)]
    return [[str(c) for c in df.columns]]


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
    levels = _header_levels(df)
    if len(levels) == 1:
        header = levels[0]
    else:
        header = []
        for k in range(df.shape[1]):
            parts = [levels[lv][k] for lv in range(len(levels)) if levels[lv][k]]
            header.append(": ".join(parts) if len(parts) > 1 else (parts[0] if parts else ""))
    numeric = _numeric_columns(df)
    rows = []
    for _, row in df.iterrows():
        cells = []
        for k, v in enumerate(row.tolist()):
            d = digits.get(header[k], 2) if isinstance(digits, dict) else digits
            cells.append(format_cell(v, digits=d, na=na).replace("|", "\\|"))
        rows.append(cells)
    align = ["---:" if n else ":---" for n in numeric]
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |",
             "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def to_latex(
    df: pd.DataFrame,
    *,
    caption: str = "",
    label: str = "",
    digits: int | dict[str, int] = 2,
    na: str = "--",
    escape: Callable[[str], str] = latex_escape,
) -> str:
    """LaTeX ``table`` with a booktabs ``tabular`` of ``df``.

    Needs ``\\usepackage{booktabs}``. Numeric columns are right-aligned, others left.

    Parameters
    ----------
    df : DataFrame
        Display frame (one- or two-level columns; the index is not written).
    caption, label : str
        ``\\caption`` and ``\\label`` (omitted when empty).
    digits : int or dict
        Decimals of float cells, or ``{column: decimals}`` keyed by the last header level.
    na : str
        Text of a missing value (``--`` renders as an en dash).
    escape : callable
        Escapes cell and header text.

    Returns
    -------
    str
    """
    levels = _header_levels(df)
    numeric = _numeric_columns(df)
    spec = "".join("r" if n else "l" for n in numeric)
    out = ["\\begin{table}[htbp]", "\\centering"]
    if caption:
        out.append(f"\\caption{{{escape(caption)}}}")
    if label:
        out.append(f"\\label{{{label}}}")
    out += [f"\\begin{{tabular}}{{{spec}}}", "\\toprule"]
    if len(levels) > 1:
        # group consecutive equal top-level names into \multicolumn spans
        top = levels[0]
        cells, rules, k = [], [], 0
        while k < len(top):
            j = k
            while j + 1 < len(top) and top[j + 1] == top[k]:
                j += 1
            span = j - k + 1
            if span > 1 and top[k]:
                cells.append(f"\\multicolumn{{{span}}}{{c}}{{{escape(top[k])}}}")
                rules.append(f"\\cmidrule(lr){{{k + 1}-{j + 1}}}")
            else:
                cells.extend(escape(x) for x in top[k : j + 1])
            k = j + 1
        out.append(" & ".join(cells) + " \\\\")
        if rules:
            out.append(" ".join(rules))
    out.append(" & ".join(escape(h) for h in levels[-1]) + " \\\\")
    out.append("\\midrule")
    last = levels[-1]
    for _, row in df.iterrows():
        cells = []
        for k, v in enumerate(row.tolist()):
            d = digits.get(last[k], 2) if isinstance(digits, dict) else digits
            text = format_cell(v, digits=d, na=na)
            cells.append(na if text == na else escape(text))
        out.append(" & ".join(cells) + " \\\\")
    out += ["\\bottomrule", "\\end{tabular}", "\\end{table}"]
    return "\n".join(out) + "\n"


def write_table(
    data: pd.DataFrame,
    directory: str | Path,
    stem: str,
    *,
    display: pd.DataFrame | None = None,
    caption: str = "",
    digits: int | dict[str, int] = 2,
) -> dict[str, Path]:
    """Write ``stem.csv`` (``data``), ``stem.md`` and ``stem.tex`` (``display``).

    Parameters
    ----------
    data : DataFrame
        The tidy table, written in full precision (``%.10g``) without the index.
    directory : path
        Existing folder.
    stem : str
        File name without suffix (e.g. ``"table2"``).
    display : DataFrame, optional
        The frame to render for reading (default ``data``).
    caption : str
        LaTeX caption (also the Markdown file's first line, in bold).
    digits : int or dict
        Decimals shown in Markdown/LaTeX.

    Returns
    -------
    dict
        ``{"csv": path, "md": path, "tex": path}``.
    """
    directory = Path(directory)
    display = data if display is None else display
    paths = {ext: directory / f"{stem}.{ext}" for ext in ("csv", "md", "tex")}
    # lineterminator fixed so the bytes do not depend on the platform
    data.to_csv(paths["csv"], index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
    md = (f"**{caption}**\n\n" if caption else "") + to_markdown(display, digits=digits)
    paths["md"].write_text(md, encoding="utf-8")
    tex = to_latex(display, caption=caption, label=f"tab:{stem}", digits=digits)
    paths["tex"].write_text(tex, encoding="utf-8")
    return paths
