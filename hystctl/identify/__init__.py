"""Parameter identification: PI, MPIM, rate-dependent PI, generalized PI, Preisach, Bouc–Wen.

==========================  ================================================================
:func:`fit`                 identify a model from input/output data (any method, constraint;
                            warm-up and initial state with ``"lsq"``)
:class:`FitResult`          the identified ``model_`` and its fit errors, condition, time,
                            scored samples and initial state
:func:`predict`             a model's output on a recording after a warm-up, from an initial
                            state, with its errors on the scored samples
:class:`Prediction`         what :func:`predict` returns
:func:`evaluate`            fit errors of a model on data (% of the output's range)
:func:`initial_state`       the state before the first sample: zero, input, estimate
:func:`uniform_thresholds`  evenly spaced thresholds over the input's range
:func:`fit_crpi`            the CRPI model (piezo eq. 9) from one recording of u, F and y
:func:`fit_coupling`        the coupling network (eq. 8) alone
:data:`MAX_OPERATORS`       the most operators a fit accepts (1000)
:func:`compare`             several families fitted on the same data, ranked by held-out error
:func:`fit_recording`       a model from recordings and its held-out errors (split, other
                            recordings, dynamics): what ``identify --data`` and ``hystctl.fit`` call
:func:`fit_recordings`      one pi/mpim/rdpi model over several recordings, each from its own
                            initial state and warm-up
:func:`fit_several`         one model of any one-input family over several recordings,
                            each from its own initial state, warm-up and sample time
:class:`Recording`          one recording of such a fit
:func:`fit_crpi_separate`   the CRPI model by the paper's procedure (three recordings)
:func:`crpi_diagnostics`    what one recording of u and F can determine (confounding)
==========================  ================================================================

Modules: :mod:`~hystctl.identify.regressors` (regressor matrices, whole or by blocks),
:mod:`~.linear` (column-scaled least squares in memory), :mod:`~.streaming` (the same, block
by block in O(p^2) memory), :mod:`~.constraints` (non-negative and invertible fits),
:mod:`~.varpro` (free thresholds, variable projection), :mod:`~.multistart` (the DEA paper's
procedure, for comparison), :mod:`~.initial` (initial operator states), :mod:`~.crpi`
(two inputs: voltage and load), :mod:`~.confounding` (principal angles of regressor blocks),
:mod:`~.ridge` (ridge towards a prior by generalized cross-validation), :mod:`~.recordings`
(several recordings, one model), :mod:`~.fitrecording` (a model and its held-out errors
from recordings), :mod:`~.network` (training the coupling network),
:mod:`~.prediction`, :mod:`~.thresholds`, :mod:`~.result`, :mod:`~.window` (which samples an
identification stage fits after its warm-up); the families beyond PI: :mod:`~.families` (the
lookup), :mod:`~.gpi`, :mod:`~.preisach`, :mod:`~.bouc_wen`, :mod:`~.lugre`,
:mod:`~.multirec` (what their fits over several recordings share); :mod:`~.compare`
(held-out ranking).
"""

from hystctl.identify.compare import compare
from hystctl.identify.crpi import crpi_diagnostics, fit_coupling, fit_crpi, fit_crpi_separate
from hystctl.identify.families import fit_several
from hystctl.identify.fitrecording import RecordingFit, fit_recording
from hystctl.identify.fitting import MAX_OPERATORS, fit
from hystctl.identify.initial import initial_state
from hystctl.identify.prediction import Prediction, evaluate, predict
from hystctl.identify.recordings import Recording, fit_recordings
from hystctl.identify.result import FitResult
from hystctl.identify.streaming import SampleError
from hystctl.identify.thresholds import uniform_thresholds

__all__ = ["fit", "FitResult", "predict", "Prediction", "evaluate", "initial_state",
           "uniform_thresholds", "MAX_OPERATORS", "SampleError", "compare", "fit_crpi",
           "fit_coupling", "fit_crpi_separate", "crpi_diagnostics", "fit_recordings", "fit_several",
           "Recording", "fit_recording", "RecordingFit"]
