"""Golden tables: compare a table with its committed reference, column by column.

A golden table is a CSV under ``tests/golden/`` written on purpose (``make golden``) and
reviewed in the diff. :func:`compare_tables` matches rows by key columns and checks each value
column with its own tolerance, ``|actual - expected| <= atol + rtol * |expected|`` (the
:func:`numpy.isclose` rule); text columns must be equal. :func:`format_diff` turns the
mismatches into a table a reviewer can read in a CI log::

    table2: 1 difference(s) from the golden table
      controller=combined frequency_hz=0.1
        e_rms_pct   expected 0.2512  got 0.312  diff +0.0608  (atol 0.001, rtol 0)

This is the same rule pytest-regressions' ``dataframe_regression`` applies; hystctl keeps its
own small version so a test can also assert that a perturbed table *fails* the check without
touching the reference file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["Tolerance", "Mismatch", "compare_tables", "format_diff", "check_golden"]


@dataclass(frozen=True)
class Tolerance:
    """Allowed difference of one column: ``atol + rtol * |expected|`` (column units)."""

    atol: float = 0.0
    rtol: float = 0.0


@dataclass(frozen=True)
class Mismatch:
    """One difference between a table and its golden reference.

    ``key`` names the row (``{"controller": "combined", ...}``) or is empty for a whole-table
    difference (missing/extra columns or rows); ``column`` is the column at fault.
    """

    key: tuple[tuple[str, object], ...]
    column: str
    expected: object
    actual: object
    message: str = ""
    tolerance: Tolerance | None = None


def _key_of(row: pd.Series, keys: Sequence[str]) -> tuple[tuple[str, object], ...]:
    return tuple((k, _plain(row[k])) for k in keys)


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def compare_tables(
    actual: pd.DataFrame,
    expected: pd.DataFrame,
    *,
    keys: Sequence[str],
    tolerances: Mapping[str, Tolerance] | None = None,
    default: Tolerance = Tolerance(),
    rows: str = "all",
) -> list[Mismatch]:
    """Differences between ``actual`` and ``expected`` beyond the per-column tolerances.

    Parameters
    ----------
    actual, expected : DataFrame
        The two tables (e.g. from a fresh run and from the golden CSV).
    keys : sequence of str
        Columns identifying a row (e.g. ``["controller", "frequency_hz"]``); key values are
        compared as text after rounding floats to 9 significant digits.
    tolerances : mapping, optional
        ``{column: Tolerance}`` for numeric columns.
    default : Tolerance
        Tolerance of numeric columns not in ``tolerances`` (exact by default).
    rows : {"all", "actual"}
        ``"all"``: every row of ``expected`` must be present; ``"actual"``: compare only the
        rows ``actual`` has (a partial re-run checked against the full golden table).

    Returns
    -------
    list of Mismatch
        Empty when the tables agree. NaN equals NaN; NaN against a number is a mismatch.
    """
    tolerances = dict(tolerances or {})
    out: list[Mismatch] = []
    a_cols, e_cols = list(actual.columns), list(expected.columns)
    for c in e_cols:
        if c not in a_cols:
            out.append(Mismatch((), c, "column present", "missing", "column missing"))
    for c in a_cols:
        if c not in e_cols:
            out.append(Mismatch((), c, "absent", "column present", "unexpected column"))
    missing_keys = [k for k in keys if k not in a_cols or k not in e_cols]
    if missing_keys:
        return out

    def index(df: pd.DataFrame) -> dict:
        idx = {}
        for _, row in df.iterrows():
            k = tuple(
                (c, f"{v:.9g}" if isinstance(v, float) else str(v))
                for c, v in ((c, _plain(row[c])) for c in keys)
            )
            idx[k] = row
        return idx

    ia, ie = index(actual), index(expected)
    if rows == "actual":
        ie = {k: v for k, v in ie.items() if k in ia}
    for k in ie:
        if k not in ia:
            out.append(Mismatch(k, "", "row present", "missing", "row missing"))
    for k in ia:
        if k not in ie:
            out.append(Mismatch(k, "", "absent", "row present", "unexpected row"))
    common = [c for c in e_cols if c in a_cols and c not in keys]
    for k, erow in ie.items():
        if k not in ia:
            continue
        arow = ia[k]
        for c in common:
            ev, av = _plain(erow[c]), _plain(arow[c])
            e_num = isinstance(ev, int | float) and not isinstance(ev, bool)
            a_num = isinstance(av, int | float) and not isinstance(av, bool)
            if e_num and a_num:
                en, an = float(ev), float(av)
                if np.isnan(en) and np.isnan(an):
                    continue
                tol = tolerances.get(c, default)
                bound = tol.atol + tol.rtol * abs(en)
                if np.isnan(en) or np.isnan(an) or not abs(an - en) <= bound:
                    out.append(Mismatch(k, c, ev, av, "outside tolerance", tol))
            elif _is_missing(ev) and _is_missing(av):
                continue
            elif str(ev) != str(av):
                out.append(Mismatch(k, c, ev, av, "differs"))
    return out


def _is_missing(v) -> bool:
    return v is None or (isinstance(v, float) and np.isnan(v))


def format_diff(mismatches: Sequence[Mismatch], *, name: str = "table") -> str:
    """A readable report of ``mismatches`` (one block per row), empty string when none."""
    if not mismatches:
        return ""
    lines = [f"{name}: {len(mismatches)} difference(s) from the golden table"]
    by_row: dict[tuple, list[Mismatch]] = {}
    for m in mismatches:
        by_row.setdefault(m.key, []).append(m)
    for key, ms in by_row.items():
        lines.append("  " + (" ".join(f"{k}={v}" for k, v in key) or "(whole table)"))
        for m in ms:
            if m.tolerance is not None:
                try:
                    d = float(m.actual) - float(m.expected)
                    diff = f"diff {d:+.6g}"
                except (TypeError, ValueError):
                    diff = ""
                lines.append(
                    f"    {m.column:<18} expected {_fmt(m.expected):>12}  got {_fmt(m.actual):>12}"
                    f"  {diff}  (atol {m.tolerance.atol:g}, rtol {m.tolerance.rtol:g})"
                )
            else:
                lines.append(
                    f"    {m.column or '(row)':<18} {m.message}: expected {_fmt(m.expected)}, "
                    f"got {_fmt(m.actual)}"
                )
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def check_golden(
    actual: pd.DataFrame,
    golden: str | Path,
    *,
    keys: Sequence[str],
    tolerances: Mapping[str, Tolerance] | None = None,
    regenerate: bool = False,
) -> list[Mismatch]:
    """Compare ``actual`` with the golden CSV ``golden``; rewrite it when ``regenerate``.

    Parameters
    ----------
    actual : DataFrame
        Fresh table.
    golden : path
        The committed reference CSV.
    keys, tolerances
        As in :func:`compare_tables`.
    regenerate : bool
        Write ``actual`` as the new reference (``make golden``) and return no mismatches.

    Returns
    -------
    list of Mismatch
        Empty when the table matches. A missing golden file is one mismatch telling how to
        create it.
    """
    from hystctl.report.tables import CSV_FLOAT_FORMAT

    golden = Path(golden)
    if regenerate:
        golden.parent.mkdir(parents=True, exist_ok=True)
        actual.to_csv(golden, index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
        return []
    if not golden.is_file():
        return [Mismatch((), "", f"{golden} exists", "missing",
                         "no golden table; create it on purpose with `make golden`")]
    expected = pd.read_csv(golden)
    actual = pd.read_csv(_roundtrip(actual))
    return compare_tables(actual, expected, keys=keys, tolerances=tolerances)


def _roundtrip(df: pd.DataFrame):
    """``df`` as the CSV text the report writes, so both sides parse the same way."""
    import io

    from hystctl.report.tables import CSV_FLOAT_FORMAT

    return io.StringIO(df.to_csv(index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n"))
