"""The piezo paper's report section: CRPI model, its inverse and the compensation experiments.

==================================  =========================================================
``hystctl.report.piezo.experiments``  the spec files of ``experiments/piezo/`` and how each runs
``hystctl.report.piezo.paper``        the paper's published numbers (Tables 2, 3, the text)
``hystctl.report.piezo.tables``       Table 2, Table 3 (with the held-out ordering), compensation
``hystctl.report.piezo.figures``      Figs. 4-8 from the run folders
``hystctl.report.piezo.index``        the section's part of ``reports/README.md``
==================================  =========================================================

:data:`SECTION` is what :data:`hystctl.report.SECTIONS` registers as ``piezo``.
"""

from __future__ import annotations

from pathlib import Path

from hystctl.report.piezo.experiments import EXPERIMENTS
from hystctl.report.piezo.figures import FIGURES
from hystctl.report.piezo.tables import TABLES
from hystctl.report.section import Section, SectionResult

__all__ = ["PiezoSection", "SECTION"]


class PiezoSection(Section):
    """The piezo paper: Tables 2-3, the compensation errors and Figs. 4-8 on the piezo twin."""

    name = "piezo"
    title = "Piezo paper: cross-coupling rate-dependent PI (CRPI) model and inverse compensation"
    experiments = EXPERIMENTS
    tables = TABLES
    figures = FIGURES

    def _index(self, result: SectionResult, *, base: Path) -> str:
        from hystctl.report.piezo.index import index_part

        return index_part(result, base=base)


#: the registered instance
SECTION = PiezoSection()
