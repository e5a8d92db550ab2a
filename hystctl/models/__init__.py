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

A family's compiled per-sample maps (``model.compiled()``, :mod:`hystctl.models.compiled`)
are what the twin, the family feedforward and the exact inverse run; a new family is its model
class, its fitter and one registry line (``docs/parts.md``).

The kinds are listed once, in :data:`hystctl.models.catalog.MODELS`; the inverse of a model is
:class:`hystctl.inverse.InverseModel` (model-file kind ``inverse``). Model files are read and
written by :mod:`hystctl.files.modelfile` (I/O sits at the edge, not here).
"""

import importlib

#: where each name lives; imported on first use, so that reading the model kinds
#: (:mod:`hystctl.models.catalog`, ``hystctl --help``) imports no numba kernel
_WHERE = {
    "HysteresisModel": "base", "Signal": "base", "PIModel": "pi", "MPIM": "mpim",
    "TABLE_I": "mpim", "RDPIModel": "rdpi", "CouplingNetwork": "network", "CRPIModel": "crpi",
    "GPIModel": "gpi", "PreisachModel": "preisach", "BoucWenModel": "bouc_wen",
    "BoucWenOscillator": "bouc_wen_oscillator",
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"hystctl.models.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'hystctl.models' has no attribute {name!r}")
