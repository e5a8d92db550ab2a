"""Does a model have an inverse?  Checks that name the operator or the range at fault.

* PI (piezo eq. 5): after a reversal the output moves with slope ``W_i = sum_{j<=i} w_j`` on
  the ``i``-th branch segment (the slopes eq. 18 divides by). The model is strictly increasing
  -- invertible, with the analytic inverse of eqs. 16–18 -- iff ``r_0 = 0`` and every
  ``W_i > 0``. A ``W_i <= 0`` means the loop's branch folds back (or goes flat) once the input
  has moved ``2 r_i`` past a reversal.
* Rate-dependent PI (eq. 6): the same test on the dynamic weights ``k_i d + a_i``. Their
  cumulative sums are linear in the rate ``d``, so they are positive on a rate interval iff
  they are positive at both ends. The default checks zero rate (the quasi-static model); pass
  ``rates=(d_min, d_max)`` to check the rates a reference will produce.
* MPIM (DEA eq. 4): the worst-case slope over every operator history
  (:meth:`hystctl.models.MPIM.min_slope`) must be positive on the input range (default
  ``[0, max(1, r_max)]``, the DEA paper's normalized range).
* Generalized PI, Preisach, Bouc–Wen (any family): the model's own ``check_inverse`` (the
  worst-case slope on the input range; every level's reversible weight; ``kx`` and the slope
  after a reversal).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel
from hystctl.models.mpim import MPIM
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel

__all__ = ["check_invertible", "check_pi_weights"]


def check_pi_weights(r, w, *, what: str = "pi") -> np.ndarray:
    """Cumulative weight sums ``W_i``, or raise naming the first operator with ``W_i <= 0``.

    Parameters
    ----------
    r, w : array_like, shape (m,)
        Thresholds (input units) and weights.
    what : str
        Model description used in the message.

    Returns
    -------
    W : ndarray, shape (m,)
    """
    r = np.asarray(r, dtype=float)
    w = np.asarray(w, dtype=float)
    if r[0] != 0.0:
        raise NotInvertibleError(
            f"{what}: operator 1 has threshold r = {r[0]:g} > 0, so after every reversal the "
            f"output stays constant while the input moves by 2*{r[0]:g}; an invertible PI model "
            "needs thresholds[0] = 0 with a positive weight"
        )
    cw = np.cumsum(w)
    bad = np.flatnonzero(cw <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise NotInvertibleError(
            f"{what}: operator {i + 1} (r = {r[i]:g}): cumulative weight sum "
            f"w_1 + ... + w_{i + 1} = {cw[i]:.6g} <= 0; the model folds back (its loop branch "
            f"stops rising) once the input moves 2*{r[i]:g} past a reversal, so no inverse "
            "exists; every cumulative weight sum must be > 0 (identify with "
            "constraint='invertible')"
        )
    return cw


def _mpim_check(model: MPIM, input_range) -> None:
    if input_range is None:
        lo, hi = 0.0, max(1.0, float(model.thresholds[-1]))
    else:
        lo, hi = (float(x) for x in input_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"input_range: expected (lo, hi) with lo < hi, got {input_range!r}")
    slope = model.min_slope(lo, hi)
    if slope > 0.0:
        return
    g1 = float(model.poly[0])
    c = model.min_slope(0.0, 0.0) if g1 != 0.0 else slope  # worst slope without the cubic part
    # worst-case slope c + 3 g1 y^2 <= 0 where:
    if g1 < 0.0 and c > 0.0:
        ys = float(np.sqrt(c / (-3.0 * g1)))
        parts = [(lo, min(hi, -ys)), (max(lo, ys), hi)]
    elif g1 > 0.0 and c < 0.0:
        ys = float(np.sqrt(-c / (3.0 * g1)))
        parts = [(max(lo, -ys), min(hi, ys))]
    else:
        parts = [(lo, hi)]
    parts = [f"[{a:.6g}, {b:.6g}]" for a, b in parts if a <= b]
    raise NotInvertibleError(
        f"mpim: not invertible on the input range [{lo:g}, {hi:g}]: the worst-case slope "
        f"dV/dy (every negative-weight operator pushed) is {slope:.6g} <= 0, so the model "
        f"folds back on {' and '.join(parts)}; an inverse exists only where it is strictly "
        "increasing for any history"
    )


def check_invertible(model: HysteresisModel, input_range=None, *, rates=None) -> None:
    """Raise :class:`NotInvertibleError` unless ``model`` is strictly increasing (invertible).

    Parameters
    ----------
    model : PIModel, RDPIModel, MPIM, GPIModel, PreisachModel, BoucWenModel or InverseModel
        An ``InverseModel`` is checked through the model it wraps.
    input_range : (float, float), optional
        MPIM: input interval to check (input units), default ``[0, max(1, r_max)]``; GPI:
        default the model's ``input_range``.
    rates : (float, float), optional
        RDPI only: interval of input rates ``du/dt`` (input units / s) to check; default
        zero rate only.

    Raises
    ------
    NotInvertibleError
        Names the operator (index from 1, threshold, cumulative sum) or the input range and
        where the model folds.
    """
    if model.kind == "inverse":
        # an InverseModel (hystctl.inverse.model) exists when the model it wraps is invertible
        check_invertible(model.of, input_range, rates=rates)
        return
    if model.kind == "bouc_wen_oscillator":
        # the dynamics have relative degree two: no static inverse of the input
        raise NotInvertibleError(
            "bouc_wen_oscillator: a dynamic model (hysteresis inside a mass-spring-damper) has "
            "no static inverse; its feedforward is the per-sample inverse of the discretized "
            "model with a preview (controller kind oscillator_ff), or the flat inversion of a "
            "planned reference (hystctl.inverse.bouc_wen_oscillator.flat_feedforward)")
    if model.kind == "hammerstein":
        # linear dynamics of unit gain after the hysteresis: invertible with it (preview)
        check_invertible(model.static, input_range, rates=rates)
        return
    if model.kind == "lugre":
        raise NotInvertibleError(
            "lugre: a friction model maps displacement to force and has no inverse here; "
            "friction is compensated by adding the model's predicted force to the command")
    if isinstance(model, PIModel):
        check_pi_weights(model.thresholds, model.weights, what="pi")
    elif isinstance(model, RDPIModel):
        check_pi_weights(model.thresholds, model.weights, what="rdpi (at zero rate)")
        if rates is not None:
            for d in (float(rates[0]), float(rates[1])):
                check_pi_weights(
                    model.thresholds, model.weights_at(d), what=f"rdpi (at du/dt = {d:g}/s)"
                )
    elif isinstance(model, MPIM):
        _mpim_check(model, input_range)
    elif model.inverse_methods:
        model.check_inverse(input_range)  # the family's own test
    else:
        raise InputError(
            f"check_invertible: no invertibility test for model kind {model.kind!r}; "
            "valid: pi, rdpi, mpim, inverse and the families with an inverse (gpi, preisach, "
            "bouc_wen, ...)"
        )
