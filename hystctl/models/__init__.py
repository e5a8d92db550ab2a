"""Hysteresis models: forward maps with explicit state.

========================  ========================================================
:class:`PIModel`          classical Prandtl–Ishlinskii (piezo eq. 5), symmetric plays
:class:`MPIM`             modified PI: cubic + one-sided plays (DEA eq. 4)
:class:`RDPIModel`        rate-dependent PI, ``w_i = k_i du/dt + a_i`` (piezo eq. 6);
                          also the load hysteresis H2 (eq. 7) with the load ``F`` as input
:class:`CouplingNetwork`  the voltage/load coupling ``lambda(u, F)`` (eq. 8)
:class:`CRPIModel`        cross-coupling rate-dependent PI ``H1 + H2 + lambda`` (eq. 9)
:class:`GPIModel`         generalized (asymmetric) PI: plays + polynomial input term
:class:`PreisachModel`    discrete Preisach: relay hysterons on a triangular grid
:class:`BoucWenModel`     Bouc–Wen, rate-independent normalized (or classical) form
:class:`BoucWenOscillator` Bouc–Wen hysteresis inside a mass-spring-damper (dynamic)
========================  ========================================================

The kinds are listed once, in :data:`hystctl.registry.MODELS`; the inverse of a model is
:class:`hystctl.inverse.InverseModel` (model-file kind ``inverse``). Model files are read and
written by :mod:`hystctl.modelfile` (I/O sits at the edge, not here).
"""

from hystctl.models.base import HysteresisModel, Signal
from hystctl.models.bouc_wen import BoucWenModel
from hystctl.models.bouc_wen_oscillator import BoucWenOscillator
from hystctl.models.crpi import CRPIModel
from hystctl.models.gpi import GPIModel
from hystctl.models.mpim import MPIM, TABLE_I
from hystctl.models.network import CouplingNetwork
from hystctl.models.pi import PIModel
from hystctl.models.preisach import PreisachModel
from hystctl.models.rdpi import RDPIModel

__all__ = [
    "HysteresisModel",
    "Signal",
    "PIModel",
    "MPIM",
    "RDPIModel",
    "CouplingNetwork",
    "CRPIModel",
    "GPIModel",
    "PreisachModel",
    "BoucWenModel",
    "BoucWenOscillator",
    "TABLE_I",
]
