"""Inverses of hysteresis models: analytical (piezo eqs. 16–21) and exact numerical.

=================================  =============================================================
:func:`pi_inverse`                 PI -> PI, piezo eqs. 16–18 (exact)
:func:`pi_inverse_state`           forward state -> consistent inverse state
:func:`rdpi_inverse`               RDPI -> InverseModel, eqs. 19–21 at a causal rate
:func:`numerical_inverse`          exact per-sample solve on the model's state (every kind)
:func:`check_invertible`           raise NotInvertibleError naming the operator or the range
:func:`invert`                     check, then the natural inverse of each kind
:mod:`hystctl.inverse.kernels`     compiled per-sample solver ``solve_step`` (closed loop);
                                   ``solve_step_near``, continued from the previous sample
                                   (a plant's per-sample solve)
:mod:`hystctl.inverse.families`    every family with a compiled solve (generalized PI,
                                   Preisach, Bouc–Wen, ...): its model's own maps
=================================  =============================================================

The Bouc–Wen oscillator, a dynamic model, has no static inverse:
:mod:`hystctl.inverse.bouc_wen_oscillator` inverts it along a planned record
(``flat_feedforward``) or one sample at a time (``osc_inverse_step``, the controller
``oscillator_ff``).
"""

from __future__ import annotations

from hystctl.errors import InputError
from hystctl.inverse.analytic import pi_inverse, pi_inverse_params, pi_inverse_state
from hystctl.inverse.check import check_invertible
from hystctl.inverse.model import InverseModel, inverse_methods
from hystctl.inverse.numerical import numerical_inverse
from hystctl.models.base import HysteresisModel
from hystctl.models.rdpi import RDPIModel

__all__ = [
    "pi_inverse",
    "pi_inverse_params",
    "pi_inverse_state",
    "rdpi_inverse",
    "numerical_inverse",
    "check_invertible",
    "invert",
    "InverseModel",
    "inverse_methods",
]


def rdpi_inverse(model: RDPIModel) -> InverseModel:
    """The analytic, causal inverse of a rate-dependent PI model (piezo eqs. 19–21).

    Parameters
    ----------
    model : RDPIModel

    Returns
    -------
    InverseModel
        ``method="analytic"``; its ``predict(z, dt=..., state=...)`` gives the input. See
        :mod:`hystctl.inverse.analytic` for the causal rate and the error it leaves.
    """
    if not isinstance(model, RDPIModel):
        raise InputError(f"rdpi_inverse: expected an RDPIModel, got {type(model).__name__}")
    check_invertible(model)
    return InverseModel(of=model, method="analytic")


def invert(model: HysteresisModel, *, method: str = "auto", input_range=None) -> HysteresisModel:
    """The inverse of ``model``, after :func:`check_invertible`.

    Parameters
    ----------
    model : PIModel, MPIM, RDPIModel, GPIModel, PreisachModel, BoucWenModel or InverseModel
    method : {"auto", "analytic", "numerical"}
        ``auto``: PI -> PIModel (eqs. 16–18), RDPI -> InverseModel analytic (eqs. 19–21),
        MPIM, GPI, Preisach, Bouc–Wen -> InverseModel numerical. ``analytic`` on a PI model
        also returns the PIModel. An InverseModel's inverse is the model it wraps.
    input_range : (float, float), optional
        Passed to :func:`check_invertible` (MPIM, GPI input range).

    Returns
    -------
    HysteresisModel

    Raises
    ------
    NotInvertibleError
        From :func:`check_invertible`.
    InputError
        A method the kind does not offer.
    """
    if method not in ("auto", "analytic", "numerical"):
        raise InputError(f"invert: method {method!r} is not valid; use auto, analytic or numerical")
    if isinstance(model, InverseModel):
        return model.of
    check_invertible(model, input_range)
    kind = model.kind
    methods = inverse_methods(model)
    if not methods:
        raise InputError(f"invert: kind {kind!r} cannot be inverted (its model declares no "
                         "inverse method)")
    if method == "auto":
        method = "analytic" if "analytic" in methods else "numerical"
    if method not in methods:
        raise InputError(
            f"invert: method {method!r} is not available for a {kind} model; valid: "
            f"{', '.join(methods)}"
        )
    if kind == "pi" and method == "analytic":
        return pi_inverse(model)
    return InverseModel(of=model, method=method)
