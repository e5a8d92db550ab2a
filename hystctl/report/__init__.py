"""Paper reproductions: tables (CSV + Markdown + LaTeX) and figures (PNG + PDF).

=============================  ==============================================================
``hystctl.report.dea``         the DEA paper's report: :func:`build_report`, :func:`render`
``hystctl.report.paper``       the DEA paper's published numbers (Tables I, II, the text)
``hystctl.report.tables``      CSV / Markdown / LaTeX (booktabs) table writers
``hystctl.report.figures``     the paper's figures from run data (matplotlib, ``ax=``)
``hystctl.report.golden``      golden-table comparison with per-column tolerances
``hystctl.report.index``       ``reports/README.md``, the index document
=============================  ==============================================================

``import hystctl.report`` is light; matplotlib and the runner are imported when used.
"""

from __future__ import annotations

__all__ = ["build_report"]


def build_report(out_dir="reports", *, quiet: bool = True, **kw):
    """Run the DEA experiments and write ``out_dir/dea/`` and ``out_dir/README.md``.

    See :func:`hystctl.report.dea.build_report` (same parameters); returns the ``dea`` folder.
    """
    from hystctl.report.dea import build_report as _build

    return _build(out_dir, quiet=quiet, **kw)
