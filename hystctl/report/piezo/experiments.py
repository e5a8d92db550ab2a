"""The piezo section's experiments (``experiments/piezo/``): which spec files run, and how."""

from __future__ import annotations

from hystctl.report.section import ExperimentDef

__all__ = ["EXPERIMENTS"]

#: in the order they run
EXPERIMENTS: tuple[ExperimentDef, ...] = (
    # Table 2, Fig. 5: PI, RDPI, H2, lambda, CRPI identified on the twin
    ExperimentDef("identify", "identify.yaml", "identify", tables=True),
    # Table 2's acceptance column: the classical identification on the Table-2-PI twin mode
    ExperimentDef("table2_pi", "table2_pi.yaml", "identify", tables=True),
    # Fig. 4a, 4b: open-loop loops
    ExperimentDef("fig4a", "fig4a.yaml"),
    ExperimentDef("fig4b", "fig4b.yaml"),
    # Table 3, Fig. 6: held-out Case 1 and Case 2 runs
    ExperimentDef("case1", "case1.yaml", tables=True),
    ExperimentDef("case2", "case2.yaml", tables=True),
    # Fig. 7: compensation of Case 1; Fig. 8 and the compensation table: the triangle as
    # printed (one, entered at speed) and repeated (the second scored: beyond the paper)
    ExperimentDef("fig7", "fig7.yaml"),
    ExperimentDef("fig8", "fig8.yaml", tables=True),
    ExperimentDef("fig8_repeated", "fig8_repeated.yaml", tables=True),
)
