"""Which samples of a recording an identification fits, and which it only runs the model over.

An identification stage selects a region of its record (all of it, some cycles, or the stable
region of a repeated excitation) and may be given a warm-up (the first samples, where the
operators' memory settles). With the fixed-threshold least squares (``method="lsq"``) a
contiguous region is fitted *after* everything before it: the model runs from the record's
first sample, so its operators carry the true history into the region, and nothing before the
region is fitted or scored (:func:`hystctl.identify.fit`'s ``warmup``). The other methods fit
the region's samples alone, from the papers' zero state, and take no warm-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.errors import InputError

__all__ = ["FitWindow", "fit_window"]


@dataclass(frozen=True)
class FitWindow:
    """The samples an identification is given and the ones it fits.

    Attributes
    ----------
    selection : slice or ndarray of bool
        Index into the record of the samples passed to the fit.
    warmup : int
        Leading samples of the selection the model runs over but that are not fitted.
    fitted : ndarray of bool, shape (n,)
        The record's samples that are fitted and scored.
    first, last : int
        First and last fitted sample (record indices).
    """

    selection: slice | np.ndarray
    warmup: int
    fitted: np.ndarray
    first: int
    last: int

    @property
    def n(self) -> int:
        """Number of fitted samples."""
        return int(self.fitted.sum())


def fit_window(region: np.ndarray, *, warmup: int = 0, lsq: bool = True) -> FitWindow:
    """The fit window of a region after a warm-up (module docstring).

    Parameters
    ----------
    region : ndarray of bool, shape (n,)
        The record's samples the identification selects.
    warmup : int
        Leading samples of the record that must not be fitted (a user's warm-up).
    lsq : bool
        The method takes a warm-up (fixed-threshold least squares).

    Returns
    -------
    FitWindow

    Raises
    ------
    InputError
        The warm-up leaves no sample of the region, a warm-up with a method that takes none,
        or a warm-up with a region in several pieces (the model could not run over the gaps).
    """
    region = np.asarray(region, dtype=bool)
    warmup = int(warmup)
    if warmup < 0:
        raise InputError(f"warmup: expected a number of samples >= 0, got {warmup}")
    if warmup and not lsq:
        raise InputError("warmup: only the fixed-threshold least squares (method: lsq) fits "
                         "after a warm-up; the other methods start from the papers' zero state")
    fitted = region.copy()
    fitted[:warmup] = False
    idx = np.flatnonzero(fitted)
    if idx.size == 0:
        raise InputError(f"warmup: {warmup} warm-up sample(s) leave none of the "
                         f"{int(region.sum())} selected sample(s) to fit (the record has "
                         f"{region.size})")
    contiguous = bool(idx[-1] - idx[0] + 1 == idx.size)
    if warmup and not contiguous:
        raise InputError("warmup: the selected cycles are not one contiguous stretch; a warm-up "
                         "needs the model to run through every sample before the fitted ones "
                         "(select cycles as a slice such as '2:')")
    first, last = int(idx[0]), int(idx[-1])
    if lsq and contiguous and first > 0:
        return FitWindow(slice(0, last + 1), first, fitted, first, last)
    return FitWindow(fitted if not (contiguous and first == 0) else slice(0, last + 1), 0,
                     fitted, first, last)
