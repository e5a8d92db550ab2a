"""Exact numerical inverses of the model families that bring their own compiled solve.

A family's :meth:`~hystctl.models.base.HysteresisModel.compiled` returns its per-sample
``solve`` (:mod:`hystctl.models.compiled`); :func:`family_inverse` runs it over the targets in
the family's generated sequence module, the same for every family (generalized PI, Preisach,
Bouc–Wen, and any family registered later). Whether the inverse exists is the family's own
:meth:`~hystctl.models.base.HysteresisModel.check_inverse`.

The state of each inverse is the forward model's own state (play states, hysteron states,
``[u_prev, w]``), so a forward run's state can be handed to the inverse and back. The
``"input"`` convention relaxes the model at the input whose relaxed output is the first
target (found by bisection on the model's own relaxed output).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel
from hystctl.models.compiled import CompiledModel

__all__ = ["family_inverse", "family_state", "check_family", "family_solver"]


def check_family(model: HysteresisModel, input_range=None) -> None:
    """:class:`NotInvertibleError` unless ``model`` is strictly increasing (its own check)."""
    model.check_inverse(input_range)


def family_solver(model: HysteresisModel) -> CompiledModel:
    """The model's compiled maps, with a solve.

    Raises
    ------
    NotInvertibleError
        The family offers no exact solve for this model (the reason, from its own check).
    """
    cm = model.compiled()
    if cm.solve is None:
        model.check_inverse()
        raise NotInvertibleError(f"{model.kind}: the model has no exact per-sample inverse")
    return cm


def _scale(model: HysteresisModel) -> float:
    rng = getattr(model, "input_range", None)
    if rng is not None:
        return float(rng[1] - rng[0])
    r = np.asarray(model.thresholds)
    if r.size and r[-1] > 0:
        return 2.0 * float(r[-1])
    return 1.0


def _relaxed_input(model: HysteresisModel, z0: float) -> float:
    """Input ``u0`` whose output from the state relaxed at ``u0`` is ``z0`` (bisection)."""

    def g(u0: float) -> float:
        return float(model.predict(np.array([u0]), state="input")[0][0]) - z0

    span = _scale(model)
    lo_in, hi_in = (getattr(model, "input_range", None) or (-span, span))
    lo, hi = float(lo_in), float(hi_in)
    for _ in range(60):  # expand until the target is bracketed
        if g(lo) <= 0.0 <= g(hi):
            break
        lo, hi = lo - span, hi + span
        span *= 2.0
    else:
        raise NotInvertibleError(f"{model.kind} inverse: initial state 'input': the first target "
                                 f"{z0:.6g} is not on the model's relaxed curve")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if g(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def family_state(model: HysteresisModel, z0: float, state) -> np.ndarray:
    """The forward state the inverse starts from: a convention or a given forward state."""
    if state is None or isinstance(state, str):
        conv = state or "zero"
        u0 = _relaxed_input(model, z0) if conv == "input" else 0.0
        return model.initial_state(u0, conv)
    st = np.array(state, dtype=float).ravel()
    n_fwd = model.initial_state(0.0, "zero").size
    if st.size != n_fwd:
        raise InputError(f"numerical_inverse: state has {st.size} values, expected {n_fwd} (the "
                         f"{model.kind} model's state)")
    return st


def family_inverse(model: HysteresisModel, z: np.ndarray, state=None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The input that makes ``model`` produce ``z``, sample by sample (its compiled solve).

    Parameters
    ----------
    model : HysteresisModel
        A model whose :meth:`~hystctl.models.base.HysteresisModel.compiled` has a solve.
    z : ndarray, shape (n,)
        Desired output, output units (validated by the caller).
    state : {"zero", "input"} or ndarray, optional
        Initial state (:func:`family_state`).

    Returns
    -------
    u : ndarray, shape (n,)
        Input units; ``model.predict(u, state=s0)[0] == z`` to rounding.
    state : ndarray
        The forward model's final state.

    Raises
    ------
    NotInvertibleError
        A sample no input reaches (beyond a fold; names the sample), or a model without an
        exact inverse.
    """
    cm = family_solver(model)
    st0 = np.ascontiguousarray(family_state(model, float(z[0]), state))
    u, st, bad = cm.sequences().inverse(z, cm.state(st0), cm.params)
    if bad >= 0:
        raise NotInvertibleError(
            f"{model.kind} numerical inverse: no input reaches the target z[{bad}] = "
            f"{z[bad]:.6g} from the state at that sample (the model folds back or saturates "
            "before it); the target is outside the model's reach"
        )
    return u, st[: st0.size]
