"""Controllers: per-sample blocks for a paced loop, with parameters for the compiled loop.

==============================  ======================================================
``none``        :class:`OpenLoop`      linear map reference -> voltage (baseline)
``feedforward`` :class:`Feedforward`   DIHC: identified model on the reference (Fig. 9)
``pi``          :class:`PIController`  PI feedback ``0.4 + 4/s`` (eq. 8)
``combined``    :class:`Combined`      DIHC + PI, the two-level controller (Fig. 11)
==============================  ======================================================

All share :class:`Controller`: ``reset()``, ``step(r, y) -> u`` (mm in, kV out) and
``loop_params()``.
"""

from __future__ import annotations

import importlib

from hystctl.controllers.base import Controller, ControllerParams
from hystctl.controllers.combined import Combined
from hystctl.controllers.feedforward import Feedforward
from hystctl.controllers.open_loop import OPEN_LOOP_MAPS, OpenLoop
from hystctl.controllers.pi import PIController
from hystctl.errors import InputError

__all__ = [
    "Controller",
    "ControllerParams",
    "OpenLoop",
    "Feedforward",
    "PIController",
    "Combined",
    "CONTROLLER_KINDS",
    "OPEN_LOOP_MAPS",
    "make_controller",
]

#: registry: a spec's controller ``kind`` -> class
CONTROLLER_KINDS: dict[str, type[Controller]] = {
    "none": OpenLoop,
    "feedforward": Feedforward,
    "pi": PIController,
    "combined": Combined,
}


def _resolve(kind: str) -> type[Controller]:
    if kind in CONTROLLER_KINDS:
        return CONTROLLER_KINDS[kind]
    if ":" in kind:
        # a user's own controller, "package.module:Class"
        mod, _, name = kind.partition(":")
        try:
            cls = getattr(importlib.import_module(mod), name)
        except (ImportError, AttributeError) as exc:
            raise InputError(f"controller.kind: cannot import {kind!r}: {exc}") from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise InputError(f"controller.kind: {kind!r} is not a hystctl Controller subclass")
        return cls
    raise InputError(
        f"controller.kind: unknown controller {kind!r}; valid kinds: "
        f"{', '.join(CONTROLLER_KINDS)} (or 'package.module:Class')"
    )


def make_controller(kind: str, *, model=None, **params) -> Controller:
    """Build a controller from its ``kind``.

    Parameters
    ----------
    kind : {"none", "feedforward", "pi", "combined"} or "module:Class"
    model : HysteresisModel, optional
        Required by ``feedforward`` and ``combined`` (the identified MPIM, normalized units).
    **params
        The kind's parameters: ``dt`` (s), ``limits`` (kV), ``normalization``, ``kp``,
        ``ki`` (``pi``/``combined``), ``map`` (``none``).

    Returns
    -------
    Controller
    """
    import dataclasses

    cls = _resolve(kind)
    # the structure's internals are fixed by each kind, not user parameters
    names = {f.name for f in dataclasses.fields(cls)} - {"lin_gain", "lin_offset", "use_pi"}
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
