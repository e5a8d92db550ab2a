"""The committed ``reports/`` is what a fresh ``make report`` writes: its tables, cell by cell.

The fresh tables come from the session fixtures of ``conftest.py`` (the same experiments and
the same render as ``hystctl report``, built once per session and shared with the golden
tests). Each table CSV must equal the committed one within the table's golden tolerances (the
precision its numbers are published at, ``TableDef.golden_tolerances``); the Markdown and
LaTeX files, which show rounded numbers, must be equal byte for byte, since that is what
``git status`` would show after ``make report``. On a difference the message names the file,
the row and the column (CSV) or the line and the cell (Markdown, LaTeX).

When the code changes a published number on purpose, ``make report`` and commit ``reports/``
with the change, as for the goldens (``tests/golden/README.md``).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from hystctl.report import golden

ROOT = Path(__file__).resolve().parents[2]
REPORTS = ROOT / "reports"

#: report section -> the conftest fixture that builds its tables
FIXTURES = {"dea": "real_report", "piezo": "piezo_report"}


def _cell_of(line: str, sep: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split(sep)]


def text_difference(expected: str, actual: str, *, name: str, sep: str) -> str:
    """Where two table files first differ: line, cell (with its header for Markdown), texts.

    Empty string when they are equal.
    """
    if expected == actual:
        return ""
    e_lines, a_lines = expected.splitlines(), actual.splitlines()
    header = None
    for i in range(max(len(e_lines), len(a_lines))):
        e = e_lines[i] if i < len(e_lines) else "(end of file)"
        a = a_lines[i] if i < len(a_lines) else "(end of file)"
        starts_table = sep == "|" and e.startswith("|") and (
            i == 0 or not e_lines[i - 1].startswith("|"))
        if starts_table:
            header = _cell_of(e, sep)
        if e == a:
            continue
        where = f"{name}:{i + 1}"
        ec, ac = _cell_of(e, sep), _cell_of(a, sep)
        for j in range(max(len(ec), len(ac))):
            ej = ec[j] if j < len(ec) else "(none)"
            aj = ac[j] if j < len(ac) else "(none)"
            if ej != aj:
                col = f" column {header[j]!r}" if header and j < len(header) else ""
                row = f" row {ec[0]!r}" if ec and ec[0] else ""
                where += f",{row}{col} (cell {j + 1})"
                break
        return (f"{where}: the committed file has\n    {e}\na fresh build writes\n    {a}\n"
                f"If the change is intended: `make report` and commit reports/.")
    return f"{name}: differs in line endings or trailing whitespace only"


def _params():
    for section, fixture in FIXTURES.items():
        from hystctl.report import SECTIONS
        for table in SECTIONS.get(section).tables:
            # on the worker that builds the section for the golden tests (conftest.py)
            yield pytest.param(section, fixture, table.stem, id=f"{section}-{table.stem}",
                               marks=[pytest.mark.golden,
                                      pytest.mark.xdist_group(f"report-{section}")])


def test_every_section_is_checked():
    """A report section with tables but without a fixture here would go unchecked."""
    from hystctl.report import SECTIONS
    with_tables = {name for name in SECTIONS if SECTIONS.get(name).tables}
    assert with_tables <= set(FIXTURES), sorted(with_tables - set(FIXTURES))


@pytest.mark.parametrize("section, fixture, stem", list(_params()))
def test_committed_table_equals_a_fresh_build(request, section, fixture, stem):
    result = request.getfixturevalue(fixture)
    table_def = result.section.table(stem)
    assert table_def.golden_keys, f"{section}/{stem}: no golden_keys to match rows by"
    committed = REPORTS / section
    problems = []
    csv = committed / f"{stem}.csv"
    if not csv.is_file():
        pytest.fail(f"{csv.relative_to(ROOT)} is missing: run `make report` and commit it",
                    pytrace=False)
    tol = {c: golden.Tolerance(*v) for c, v in table_def.golden_tolerances.items()}
    mm = golden.compare_tables(pd.read_csv(result.files[stem]["csv"]), pd.read_csv(csv),
                               keys=list(table_def.golden_keys), tolerances=tol)
    if mm:
        problems.append(golden.format_diff(mm, name=str(csv.relative_to(ROOT)))
                        .replace("from the golden table", "from a fresh build"))
    for ext, sep in (("md", "|"), ("tex", "&")):
        path = committed / f"{stem}.{ext}"
        if not path.is_file():
            problems.append(f"{path.relative_to(ROOT)} is missing")
            continue
        diff = text_difference(path.read_text(encoding="utf-8"),
                               result.files[stem][ext].read_text(encoding="utf-8"),
                               name=str(path.relative_to(ROOT)), sep=sep)
        if diff:
            problems.append(diff)
    if problems:
        pytest.fail("\n\n".join(problems), pytrace=False)


def test_text_difference_names_the_line_and_the_cell():
    committed = "**T**\n\n| f [Hz] | ours |\n|---:|---:|\n| 0.1 | 1.80 |\n| 0.2 | 1.53 |\n"
    fresh = committed.replace("1.53", "1.54")
    msg = text_difference(committed, fresh, name="reports/x/t.md", sep="|")
    assert msg.startswith("reports/x/t.md:6, row '0.2' column 'ours' (cell 2):")
    assert "| 0.2 | 1.53 |" in msg and "| 0.2 | 1.54 |" in msg
    assert text_difference(committed, committed, name="t.md", sep="|") == ""
    msg = text_difference(committed, committed + "| 0.3 | 1.59 |\n", name="t.md", sep="|")
    assert "t.md:7" in msg and "(end of file)" in msg
