"""The DEA section's experiments: which spec files run, how, and what each is for.

Every spec lives in ``experiments/dea/``. The identification comes first: the tracking specs
identify their own MPIM from the twin's staircase the same way, and Table I shows it.
"""

from __future__ import annotations

from hystctl.report.section import ExperimentDef

__all__ = ["EXPERIMENTS", "TABLE_EXPERIMENTS"]

#: in the order they run
EXPERIMENTS: tuple[ExperimentDef, ...] = (
    # Table I, Fig. 8: the MPIM identified from the 0.1 Hz staircase
    ExperimentDef("identify", "identify.yaml", "identify", tables=True),
    # Fig. 4: open-loop log sweep 0.01-10 Hz
    ExperimentDef("sweep", "sweep.yaml"),
    # Fig. 5: open-loop staircase (eq. 1) at several frequencies
    ExperimentDef("staircase", "staircase.yaml"),
    # Table II, Figs. 10, 12: none / DIHC / DIHC + PI at 0.1-1 Hz
    ExperimentDef("tracking", "tracking.yaml", tables=True),
    # Fig. 14 and Table II's PI-only row
    ExperimentDef("pi_only", "pi_only.yaml", tables=True),
    # Fig. 13: creep at 1 Hz from rest
    ExperimentDef("creep", "creep.yaml"),
    # the index: "Without" under the other reading (map normalized), and PI alone at every
    # Table II frequency (from where its e_m exceeds the paper's bound)
    ExperimentDef("baseline", "baseline.yaml"),
    ExperimentDef("pi_sweep", "pi_sweep.yaml"),
    # the PI's units: PI alone at 0.1 Hz with the gains of each reading of eq. 8
    ExperimentDef("pi_units", "pi_units.yaml"),
)

#: the experiments the two tables need (the golden check runs only these)
TABLE_EXPERIMENTS: tuple[str, ...] = tuple(e.name for e in EXPERIMENTS if e.tables)
