"""Uniformly spaced operator thresholds over the input's range."""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError

__all__ = ["uniform_thresholds", "operator_kind", "KINDS"]

#: model kind -> play operator family it uses
KINDS: dict[str, str] = {"pi": "symmetric", "mpim": "one_sided", "rdpi": "symmetric"}


def operator_kind(kind: str) -> str:
    """``"symmetric"`` or ``"one_sided"`` for a model kind; raise listing the valid kinds."""
    if kind not in KINDS:
        raise InputError(f"kind: unknown model kind {kind!r}; valid kinds: {', '.join(KINDS)}")
    return KINDS[kind]


def uniform_thresholds(kind: str, u, n: int) -> np.ndarray:
    """``n`` uniformly spaced thresholds that cover the range of the input ``u``.

    The rule (``R = max(u) - min(u)``, ``i = 0 .. n-1``):

    * one-sided plays (``kind="mpim"``, DEA eq. 3): ``r_i = i R / n``. A one-sided play of
      threshold ``r`` moves only after the input has risen ``r`` above its last minimum, so
      thresholds must stay below the full range ``R``.
    * symmetric plays (``kind="pi"`` or ``"rdpi"``, piezo eq. 4): ``r_i = i R / (2 n)``.
      A play of threshold ``r`` has a dead band of width ``2 r``, so it moves only when the
      input swings more than ``2 r``: thresholds stay below ``R / 2``.

    The first threshold is always 0 (the operator equal to its input: the linear term).

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi"}
        Model kind; it fixes the operator family.
    u : array_like, shape (n_samples,)
        Input samples, in the model's input units.
    n : int
        Number of operators, ``>= 1``.

    Returns
    -------
    r : ndarray, shape (n,)
        Thresholds in input units, ascending, ``r[0] = 0``.

    Raises
    ------
    InputError
        Unknown kind, ``n < 1``, empty or non-finite ``u``, or ``u`` constant.
    """
    family = operator_kind(kind)
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"n_operators: expected an integer >= 1, got {n!r}")
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or u.size == 0:
        raise InputError(f"input: expected a non-empty 1-D signal, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise InputError("input: contains NaN or infinite values")
    span = float(u.max() - u.min())
    if span <= 0.0:
        raise InputError("input: the signal is constant; thresholds need an input that moves")
    step = span / n if family == "one_sided" else span / (2 * n)
    return np.arange(int(n)) * step
