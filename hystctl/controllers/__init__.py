"""Controllers: per-sample blocks with a plain Python step and a compiled one.

==============================  ======================================================
``none``        :class:`OpenLoop`      linear map reference -> voltage (baseline)
``feedforward`` :class:`Feedforward`   DIHC: identified model on the reference (Fig. 9)
``pi``          :class:`PIController`  PI feedback ``0.4 + 4/s`` (eq. 8)
``combined``    :class:`Combined`      DIHC + PI, the two-level controller (Fig. 11)
==============================  ======================================================

Beyond the papers (``docs/learning.md``): ``ilc``
(:class:`~hystctl.controllers.ilc.IterativeLearning`, a learned periodic table added to any
base controller's command) and ``hammerstein_ff``
(:class:`~hystctl.controllers.hammerstein_ff.HammersteinFeedforward`, the inverse of a
Hammerstein model as feedforward) and ``oscillator_ff``
(:class:`~hystctl.controllers.oscillator_ff.OscillatorFF`, the per-sample inverse of a Bouc–Wen
oscillator as feedforward).

The kinds are registered once, in :data:`hystctl.controllers.CONTROLLERS`. Every controller
derives from :class:`Controller` (``initial_state()``, ``step(r, y, state) -> (u, state)``,
``compiled(plant, dt)``);
the four DEA kinds share the two-level structure of :mod:`hystctl.controllers.two_level`.
"""

from __future__ import annotations

import dataclasses

from hystctl.controllers.base import Controller
from hystctl.controllers.combined import Combined
from hystctl.controllers.feedforward import Feedforward
from hystctl.controllers.open_loop import OPEN_LOOP_MAPS, OpenLoop
from hystctl.controllers.pi import PIController
from hystctl.controllers.two_level import ControllerParams, TwoLevel
from hystctl.errors import InputError
from hystctl.registry import Registry

__all__ = ["CONTROLLERS",
    "Controller",
    "TwoLevel",
    "ControllerParams",
    "OpenLoop",
    "Feedforward",
    "PIController",
    "Combined",
    "OPEN_LOOP_MAPS",
    "make_controller",
]

#: fields of the two-level structure that each kind fixes (not user parameters)
_FIXED = {"lin_gain", "lin_offset", "use_pi"}


def make_controller(kind: str, *, model=None, **params) -> Controller:
    """Build a controller from its ``kind`` (:data:`hystctl.controllers.CONTROLLERS`).

    Parameters
    ----------
    kind : str
        ``"none"``, ``"feedforward"``, ``"pi"``, ``"combined"`` (or another registered kind),
        or ``"package.module:Class"``.
    model : HysteresisModel, optional
        Required by ``feedforward`` and ``combined`` (the identified MPIM, normalized units).
    **params
        The kind's parameters: ``dt`` (s), ``limits`` (kV), ``normalization``, ``kp``,
        ``ki`` (``pi``/``combined``), ``map`` (``none``).

    Returns
    -------
    Controller
    """
    # a user's own class may be named as "package.module:Class"
    cls = CONTROLLERS.resolve("python", kind) if ":" in kind else CONTROLLERS.cls(kind)
    names = {f.name for f in dataclasses.fields(cls)} - _FIXED
    bad = sorted(set(params) - names)
    if bad:
        raise InputError(
            f"controller ({kind}): unknown parameter(s) {', '.join(bad)}; valid: "
            f"{', '.join(sorted(names))}"
        )
    if model is not None:
        if "model" not in names:
            raise InputError(f"controller ({kind}): takes no model (it uses no feedforward)")
        params["model"] = model
    return cls(**params)

#: controllers (a spec's ``controller:``)
CONTROLLERS = Registry("controller", "hystctl.controllers.base:Controller", python=True)
CONTROLLERS.add("none", "hystctl.controllers.open_loop:OpenLoop",
                "no compensation: a documented linear map reference -> voltage")
CONTROLLERS.add("feedforward", "hystctl.controllers.feedforward:Feedforward",
                "DIHC: the identified model applied to (or inverted on) the reference", "model")
CONTROLLERS.add("pi", "hystctl.controllers.pi:PIController", "PI feedback kp + ki/s (DEA eq. 8)")
CONTROLLERS.add("combined", "hystctl.controllers.combined:Combined",
                "DIHC feedforward + PI feedback (DEA Fig. 11)", "model")
CONTROLLERS.add("crpi_ff", "hystctl.controllers.crpi_ff:CRPICompensator",
                "inverse CRPI feedforward, voltage only, measured load (piezo eqs. 14, 19-21)",
                "model")
CONTROLLERS.add("crpi_split", "hystctl.controllers.crpi_ff:CRPISplit",
                "inverse CRPI feedforward of voltage and load, a load share (piezo eqs. 14-15)",
                "model")
CONTROLLERS.add("ilc", "hystctl.controllers.ilc:IterativeLearning",
                "iterative learning control: a learned periodic table added to a base controller",
                "model")
CONTROLLERS.add("hammerstein_ff", "hystctl.controllers.hammerstein_ff:HammersteinFeedforward",
                "inverse Hammerstein feedforward: dynamics inverted with preview, then the "
                "hysteresis (+ optional PI)", "model")
CONTROLLERS.add("oscillator_ff", "hystctl.controllers.oscillator_ff:OscillatorFF",
                "inverse Bouc-Wen oscillator feedforward: the discretized model solved per sample "
                "for the next reference (preview 1; + optional PI)", "model")
