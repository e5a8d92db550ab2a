"""Exact numerical inverses of the generalized PI, Preisach and Bouc–Wen families.

============  =================================  ====================================
kind          per-sample solve (compiled)        invertible when
============  =================================  ====================================
``gpi``       :func:`.gpi.solve_step`            :func:`.gpi.check_gpi`
``preisach``  :func:`.preisach.solve_step`       :func:`.preisach.check_preisach`
``bouc_wen``  :func:`.bouc_wen.solve_step`       :func:`.bouc_wen.check_bouc_wen`
============  =================================  ====================================

(modules of :mod:`hystctl.inverse`; every solve takes and returns its state explicitly)

The state of each inverse is the forward model's own state (play states, hysteron states,
``[u_prev, w]``), so a forward run's state can be handed to the inverse and back. The
``"input"`` convention relaxes the model at the input whose relaxed output is the first
target (found by bisection on the model's own relaxed output).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel
from hystctl.models.bouc_wen import BoucWenModel
from hystctl.models.gpi import GPIModel
from hystctl.models.preisach import PreisachModel

__all__ = ["FAMILY_KINDS", "family_inverse", "family_state", "check_family"]

#: the kinds this module inverts
FAMILY_KINDS = ("gpi", "preisach", "bouc_wen")


def check_family(model: HysteresisModel, input_range=None) -> None:
    """:class:`NotInvertibleError` unless ``model`` (a family kind) is strictly increasing."""
    if isinstance(model, GPIModel):
        from hystctl.inverse.gpi import check_gpi

        check_gpi(model, input_range)
    elif isinstance(model, PreisachModel):
        from hystctl.inverse.preisach import check_preisach

        check_preisach(model)
    elif isinstance(model, BoucWenModel):
        from hystctl.inverse.bouc_wen import check_bouc_wen

        check_bouc_wen(model)
    else:
        raise InputError(f"check_family: not a family kind: {model.kind!r}")


def _scale(model: HysteresisModel) -> float:
    rng = getattr(model, "input_range", None)
    if rng is not None:
        return float(rng[1] - rng[0])
    if isinstance(model, GPIModel) and model.thresholds[-1] > 0:
        return 2.0 * float(model.thresholds[-1])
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
    """The input that makes ``model`` (gpi, preisach, bouc_wen) produce ``z``, sample by sample.

    Parameters
    ----------
    model : GPIModel, PreisachModel or BoucWenModel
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
        A sample no input reaches (gpi, bouc_wen: beyond a fold; names the sample).
    """
    st = np.ascontiguousarray(family_state(model, float(z[0]), state))
    if isinstance(model, PreisachModel):
        from hystctl.inverse.preisach import solve_sequence

        if model.transition != 1.0:
            from hystctl.inverse.preisach import check_preisach

            check_preisach(model)
        lo, _ = model.input_range
        return solve_sequence(z, lo, model.step, model.weights, model.bias, st, model.n_levels)
    if isinstance(model, GPIModel):
        from hystctl.inverse.gpi import solve_sequence

        v0 = float(st[0])
        u, st, bad = solve_sequence(z, model.thresholds, model.weights, model.poly, model.bias,
                                    st, _scale(model), v0)
    elif isinstance(model, BoucWenModel):
        from hystctl.inverse.bouc_wen import solve_sequence

        u, st, bad = solve_sequence(z, st, *model.params(), _scale(model))
    else:
        raise InputError(f"family_inverse: unsupported model kind {model.kind!r}; valid: "
                         f"{', '.join(FAMILY_KINDS)}")
    if bad >= 0:
        raise NotInvertibleError(
            f"{model.kind} numerical inverse: no input reaches the target z[{bad}] = "
            f"{z[bad]:.6g} from the state at that sample (the model folds back or saturates "
            "before it); the target is outside the model's reach"
        )
    return u, st
