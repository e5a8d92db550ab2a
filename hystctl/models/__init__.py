"""Hysteresis models: forward maps with explicit state.

=================  ===============================================================
:class:`PIModel`   classical Prandtl–Ishlinskii (piezo eq. 5), symmetric plays
:class:`MPIM`      modified PI: cubic + one-sided plays (DEA eq. 4)
:class:`RDPIModel` rate-dependent PI, ``w_i = k_i du/dt + a_i`` (piezo eq. 6)
=================  ===============================================================

:class:`InverseModel` wraps one of them as its inverse (model-file kind ``inverse``).
"""

from hystctl.models.base import HysteresisModel, Signal
from hystctl.models.inverse_model import InverseModel
from hystctl.models.io import MODEL_KINDS, load_model, model_from_dict, save_model
from hystctl.models.mpim import MPIM, TABLE_I
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel

__all__ = [
    "HysteresisModel",
    "Signal",
    "PIModel",
    "MPIM",
    "RDPIModel",
    "InverseModel",
    "TABLE_I",
    "MODEL_KINDS",
    "load_model",
    "save_model",
    "model_from_dict",
]
