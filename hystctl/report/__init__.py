"""Paper reproductions: one section per paper, tables (CSV + Markdown + LaTeX), figures (PNG + PDF).

=================================  ==========================================================
``hystctl.report.build``           the builder: validate, run, render, stage, move into place
``hystctl.report.section``         :class:`~hystctl.report.section.Section`, the base of a
                                   section (experiments, tables, figures, its index part)
``hystctl.report.render``          a section's tables and figures from finished run folders
``hystctl.report.rundata``         reading run folders (summary, data, meta, identification)
``hystctl.report.tables``          CSV / Markdown / LaTeX (booktabs) table writers
``hystctl.report.figure``          what every figure shares (``Drawn``, axes, thinning, saving)
``hystctl.report.cycles``          per-cycle selections on the metrics' cycle counter
``hystctl.report.golden``          golden-table comparison with per-column tolerances
``hystctl.report.index``           ``reports/README.md``, composed from the sections' parts
``hystctl.report.dea``             the DEA paper's section
=================================  ==========================================================

The sections are registered in :data:`hystctl.report.SECTIONS`. ``import hystctl.report``
is light; pandas, matplotlib and the runner are imported when used.
"""

from __future__ import annotations

from hystctl.registry import Registry

__all__ = ["SECTIONS", "build_report"]


def build_report(out_dir="reports", **kw):
    """Build the report sections into ``out_dir`` (see :func:`hystctl.report.build.build`).

    Returns the ``{section: folder}`` mapping of the sections built.
    """
    from hystctl.report.build import build

    return build(out_dir, **kw)

#: report sections, one per paper, in the order ``hystctl report`` builds them
SECTIONS = Registry("report section", "hystctl.report.section:Section")
SECTIONS.add("dea", "hystctl.report.dea:SECTION",
             "DEA paper: MPIM inverse compensation (DIHC) and PI feedback, Tables I-II, Figs. 4-14")
SECTIONS.add("piezo", "hystctl.report.piezo:SECTION",
             "piezo paper: CRPI model, inverse compensation of voltage and load, Tables 2-3, "
             "Figs. 4-8")
