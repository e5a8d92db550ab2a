"""Iterative learning control (ILC) for periodic references (``docs/learning.md``).

=================================  ==============================================================
:class:`LearningLaw`               the update ``u_{j+1} = Q(u_j + gain L0 e_j)`` (:mod:`.law`)
:func:`gain_bound`                 the convergence bound on the gain, frequency domain
                                   (:mod:`.convergence`; :func:`lifted_norm` checks it in time)
:class:`LinearPlant`               the learning plant's small-signal model (:mod:`.plantmodel`)
:func:`design`                     the law for a plant and a controller, checked (:mod:`.design`)
:func:`learn`                      the iterations in the compiled loop (:mod:`.iterate`)
:class:`LearningResult`            e_rms per iteration, the tables, the final loop state
:func:`read_table`                 the table file ``ilc_table.csv``; :func:`one_period`,
                                   :func:`check_run` (spec-time checks) (:mod:`.table`)
=================================  ==============================================================

The controller kind is :class:`hystctl.controllers.ilc.IterativeLearning` (``kind: ilc``);
the run-folder stage that learns before a tracking run and writes its files is
:mod:`hystctl.engine.learn`.
"""

from hystctl.learning.convergence import (
    ConvergenceBound,
    contraction,
    gain_bound,
    lifted_matrix,
    lifted_norm,
)
from hystctl.learning.design import Design, design
from hystctl.learning.iterate import LearningResult, learn, noise_floor_pct, period_samples
from hystctl.learning.law import LEARNING_FILTERS, LearningLaw
from hystctl.learning.plantmodel import LinearPlant, feedback_tf, learning_plant, linear_plant
from hystctl.learning.table import LEARNING_FILE, TABLE_FILE, check_run, one_period, read_table

__all__ = ["LearningLaw", "LEARNING_FILTERS", "ConvergenceBound", "gain_bound", "contraction",
           "lifted_matrix", "lifted_norm", "LinearPlant", "linear_plant", "feedback_tf",
           "learning_plant", "Design", "design", "LearningResult", "learn", "period_samples",
           "noise_floor_pct", "read_table", "one_period", "check_run", "TABLE_FILE",
           "LEARNING_FILE"]
