"""The DEA paper's report section: MPIM inverse compensation (DIHC) and PI feedback.

=================================  ==========================================================
``hystctl.report.dea.experiments``  the spec files of ``experiments/dea/`` and how each runs
``hystctl.report.dea.paper``        the paper's published numbers (Tables I, II, the text)
``hystctl.report.dea.tables``       Table I and Table II from the run folders
``hystctl.report.dea.figures``      Figs. 4, 5, 6, 8, 10, 12, 13, 14 from the run folders
``hystctl.report.dea.facts``        the numbers the index text states, computed
``hystctl.report.dea.index``        the section's part of ``reports/README.md``
=================================  ==========================================================

:data:`SECTION` is what :data:`hystctl.report.SECTIONS` registers as ``dea``.
"""

from __future__ import annotations

from pathlib import Path

from hystctl.report.dea.experiments import EXPERIMENTS
from hystctl.report.dea.figures import FIGURES
from hystctl.report.dea.tables import TABLES
from hystctl.report.section import Section, SectionResult

__all__ = ["DeaSection", "SECTION"]


class DeaSection(Section):
    """The DEA paper: Tables I-II and Figs. 4-14 on the simulated twin."""

    name = "dea"
    title = "DEA paper: tracking control with MPIM inverse compensation (DIHC) and PI feedback"
    experiments = EXPERIMENTS
    tables = TABLES
    figures = FIGURES

    def _index(self, result: SectionResult, *, base: Path) -> str:
        from hystctl.report.dea.index import index_part

        return index_part(result, base=base)


#: the registered instance
SECTION = DeaSection()
