"""Parameter identification: PI, MPIM, rate-dependent PI, generalized PI, Preisach, Bouc–Wen.

==========================  ================================================================
:func:`fit`                 identify a model from input/output data (any method, constraint)
:class:`FitResult`          the identified ``model_`` and its fit errors, condition, time
:func:`evaluate`            fit errors of a model on data (% of the output's range)
:func:`uniform_thresholds`  evenly spaced thresholds over the input's range
:func:`compare`             several families fitted on the same data, ranked by held-out error
==========================  ================================================================

Modules: :mod:`~hystctl.identify.regressors` (regressor matrices), :mod:`~.linear` (column-
scaled least squares), :mod:`~.constraints` (non-negative and invertible fits),
:mod:`~.varpro` (free thresholds, variable projection), :mod:`~.multistart` (the DEA paper's
procedure, for comparison), :mod:`~.thresholds`, :mod:`~.result`; the families beyond PI:
:mod:`~.families` (the lookup), :mod:`~.gpi`, :mod:`~.preisach`, :mod:`~.bouc_wen`;
:mod:`~.compare` (held-out ranking).
"""

from hystctl.identify.compare import compare
from hystctl.identify.fitting import fit
from hystctl.identify.result import FitResult, evaluate
from hystctl.identify.thresholds import uniform_thresholds

__all__ = ["fit", "FitResult", "evaluate", "uniform_thresholds", "compare"]
