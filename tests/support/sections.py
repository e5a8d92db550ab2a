"""A second, tiny report section, registered by the tests that compose two sections."""

from __future__ import annotations

from pathlib import Path

from hystctl.report.section import Block, ExperimentDef, Section, SectionResult, TableDef


def _tiny_table(rs):
    e = rs.require("tiny", "the tiny table")
    return e.summary[["controller", "frequency_hz", "e_rms_pct"]]


class TinySection(Section):
    """A section with one experiment and one table, to test composing the index."""

    name = "tiny"
    title = "Tiny paper"
    experiments = (ExperimentDef("tiny", "tiny.yaml"),)
    tables = (TableDef("tinytable", _tiny_table,
                       lambda t: [Block("Tiny table", "tab:tiny", t)]),)
    figures = ()

    def _index(self, result: SectionResult, *, base: Path) -> str:
        v = float(result.tables["tinytable"]["e_rms_pct"].iloc[0])
        return f"## {self.title}\n\nFirst e_rms: {v:.3f} %.\n"


TINY = TinySection()
