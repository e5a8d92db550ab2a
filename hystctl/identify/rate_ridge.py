"""RDPI rate terms over several recordings, shrunk as far as other recordings ask.

The rate-dependent PI (piezo eq. 6) multiplies each play ``p_i`` by ``k_i du/dt + a_i``. Its
rate columns ``du/dt p_i`` are functions of the input on each branch of one periodic drive,
so they can fit *any* branch-dependent misfit of the static part, rate dependence or not.
On the piezo twin (a Preisach stack whose loops no PI shape fits, with a 0.4 ms lag) the
static PI's shape misfit is 3.5 % at 2 and 5 Hz, the rate terms fitted over those two
recordings halve it in-sample, and at 25 Hz they are extrapolated five times: 24 % rms held
out. Fitted on the twin's output *without* its amplifier and mode (no rate dependence at all)
the same fit gives the same 24 %: the slopes fit shape, not rate.

What the recordings themselves can say is whether the slopes fitted on some recordings
predict the *others*, which run at other rates. The slopes are shrunk towards zero (the
static PI) by a ridge penalty chosen by **leave-one-recording-out** prediction:

.. math:: \\min_x \\sum_j \\|A_j x - b_j\\|^2 + \\lambda \\sum_i (s_i k_i)^2

``s_i`` the norm of rate column ``i`` over all recordings (so ``lambda`` is relative to the
scaled Gram matrix's largest eigenvalue, as in :mod:`hystctl.identify.ridge`); the offsets
and the bias are never penalized. For each ``lambda`` on a log grid, with ``0`` (plain least
squares) and ``inf`` (slopes zero: the static PI with these thresholds) among the
candidates, recording ``j`` is predicted by the fit on the others, and the score is the mean
over recordings of ``(rms_j / range_j)^2`` (every recording counts alike, whatever its
length). The smallest score wins (ties: the larger ``lambda``). The regressor is exactly
the model's prediction from each recording's own state, so the held-out errors are exact,
computed from each recording's compressed ``p x p`` problem
(:func:`hystctl.identify.streaming.compress`): ``||A_j x - b_j||^2 = ||R_j x - z_j||^2 +
c_j``.

This decides on training data only. The twin shows its limit: two recordings at 2 and 5 Hz
test an extrapolation of 2.5x in rate, not 5x (the slopes chosen there halve the error of
the plain fit at 25 Hz, 24 % -> 9.5 %, and stay twice the static PI's 4.2 %). Data that
run faster than :data:`RATE_REACH` times the training data are said so
(:func:`extrapolation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RateRidge", "Compressed", "compressed", "choose", "given", "penalty_rows",
           "extrapolation", "check_choice", "GRID", "RATE_REACH", "CHOICES"]

#: relative ridge strengths tried between 0 and inf
GRID = np.logspace(-10.0, 4.0, 29)
#: the named choices of ``rate_ridge`` (besides a ridge strength >= 0)
CHOICES = ("auto", "none")
#: rates beyond this multiple of the fastest training rate: the slopes are extrapolated
RATE_REACH = 1.5


@dataclass
class Compressed:
    """One recording's least-squares problem in ``p x p`` form.

    ``||A x - b||^2 = ||R x - z||^2 + rest`` over its ``n`` scored rows; ``span`` is the
    peak-to-peak range of its scored output (output units).
    """

    R: np.ndarray
    z: np.ndarray
    rest: float
    n: int
    span: float


@dataclass
class RateRidge:
    """The ridge strength chosen and what it was chosen on.

    Attributes
    ----------
    lam : float
        Relative to the largest eigenvalue of the column-scaled Gram matrix; 0 is plain
        least squares, ``inf`` the slopes fixed at zero.
    scores : dict
        Candidate ``lambda`` -> leave-one-recording-out score (mean of ``(rms / range)^2``).
    """

    lam: float
    scores: dict

    def pct(self, lam: float) -> float:
        """The score of ``lam`` as an rms % of range (root of the mean square)."""
        return 100.0 * float(np.sqrt(self.scores[lam]))

    def sentence(self) -> str:
        """One line for the fit's notes."""
        if not self.scores:  # given, not chosen
            return (f"rate slopes shrunk by the given ridge (rate_ridge {self.lam:.3g}, "
                    "relative to the scaled Gram matrix's largest eigenvalue)")
        plain, best = self.pct(0.0), self.pct(self.lam)
        if self.lam == np.inf:
            what = "slopes zero: the rate terms predicted no recording better than none"
        elif self.lam == 0.0:
            what = "unpenalized"
        else:
            what = f"lambda {self.lam:.3g}"
        return (f"rate slopes chosen by leave-one-recording-out prediction ({what}; held-out "
                f"{best:.3g} % of range, unpenalized {plain:.3g} %, slopes zero "
                f"{self.pct(np.inf):.3g} %)")


def compressed(design, b: np.ndarray) -> Compressed:
    """:class:`Compressed` of one recording's design (its scored rows) and output."""
    from hystctl.identify.streaming import compress

    R, z = compress(design, b)
    rest = max(float(b @ b) - float(z @ z), 0.0)
    return Compressed(R, z, rest, int(b.size), float(np.ptp(b)) if b.size else 0.0)


def _scales(parts: list[Compressed]) -> np.ndarray:
    G = sum(c.R.T @ c.R for c in parts)
    s = np.sqrt(np.clip(np.diag(G), 0.0, None))
    s[s == 0.0] = 1.0
    return s


def penalty_rows(lam: float, rate: slice, scales: np.ndarray, top: float) -> np.ndarray:
    """Rows ``sqrt(lam top) s_i e_i`` of the rate columns (target 0), shape (m, p)."""
    p = scales.size
    idx = np.arange(p)[rate]
    P = np.zeros((idx.size, p))
    P[np.arange(idx.size), idx] = np.sqrt(lam * top) * scales[idx]
    return P


def _solve(parts: list[Compressed], lam: float, rate: slice, scales: np.ndarray, top: float
           ) -> np.ndarray:
    A = np.vstack([c.R for c in parts])
    z = np.concatenate([c.z for c in parts])
    p = scales.size
    if lam == np.inf:  # slopes fixed at zero
        keep = np.ones(p, dtype=bool)
        keep[rate] = False
        x = np.zeros(p)
        x[keep] = np.linalg.lstsq(A[:, keep] / scales[keep], z, rcond=None)[0] / scales[keep]
        return x
    if lam > 0.0:
        P = penalty_rows(lam, rate, scales, top)
        A, z = np.vstack([A, P]), np.concatenate([z, np.zeros(P.shape[0])])
    return np.linalg.lstsq(A / scales, z, rcond=None)[0] / scales


def choose(parts: list[Compressed], rate: slice) -> tuple[RateRidge, np.ndarray, float]:
    """The ridge strength by leave-one-recording-out prediction (module docstring).

    Parameters
    ----------
    parts : list of Compressed
        Two or more recordings.
    rate : slice
        The rate columns (``k_i``).

    Returns
    -------
    RateRidge
    scales : ndarray, shape (p,)
        Column norms over all recordings.
    top : float
        Largest eigenvalue of the scaled Gram matrix (``lambda`` is relative to it).
    """
    scales = _scales(parts)
    Gs = sum(c.R.T @ c.R for c in parts) / np.outer(scales, scales)
    top = float(np.linalg.eigvalsh(Gs)[-1])
    scores = {}
    for lam in (0.0, *[float(g) for g in GRID], np.inf):
        total = 0.0
        for j, c in enumerate(parts):
            x = _solve(parts[:j] + parts[j + 1:], lam, rate, scales, top)
            sse = float(np.sum((c.R @ x - c.z) ** 2)) + c.rest
            total += sse / (max(c.n, 1) * max(c.span, np.finfo(float).tiny) ** 2)
        scores[lam] = total / len(parts)
    best = min(scores.values())
    # ties (to rounding) go to the stronger penalty: the simpler model
    lam = max(k for k, v in scores.items() if v <= best * (1.0 + 1e-9))
    return RateRidge(lam, scores), scales, top


def given(parts: list[Compressed], rate: slice, lam: float
          ) -> tuple[RateRidge, np.ndarray, float]:
    """As :func:`choose`, for a ridge strength ``lam`` given (one recording or more)."""
    scales = _scales(parts)
    Gs = sum(c.R.T @ c.R for c in parts) / np.outer(scales, scales)
    return RateRidge(float(lam), {}), scales, float(np.linalg.eigvalsh(Gs)[-1])


def check_choice(value, name: str = "rate_ridge") -> str | float:
    """``rate_ridge`` as given: ``"auto"``, ``"none"`` or a ridge strength ``lambda >= 0``
    (relative, module docstring; ``inf``: the slopes zero), a number or its text.

    Returns
    -------
    str or float
        The choice, a number as a float (``0`` is ``"none"``).

    Raises
    ------
    InputError
        Anything else, naming ``name`` and what is valid.
    """
    from hystctl.errors import InputError

    if isinstance(value, str) and value.strip().lower() in CHOICES:
        return value.strip().lower()
    lam = None
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool):
        lam = float(value)
    elif isinstance(value, str):
        try:
            lam = float(value)
        except ValueError:
            lam = None
    if lam is None or np.isnan(lam) or lam < 0.0:
        raise InputError(f"{name}: {value!r} is not valid; use auto (chosen by "
                         "leave-one-recording-out prediction), none (plain least squares) or "
                         "a ridge strength >= 0 relative to the scaled Gram matrix's largest "
                         "eigenvalue, e.g. 1e-3 (inf: slopes zero)")
    return "none" if lam == 0.0 else lam


def _fastest(parts, dt: float) -> float:
    """The 99th percentile of ``|du/dt|`` over the parts' samples (input units per s; a
    percentile, so that one noisy sample does not set it)."""
    rates = [np.abs(np.diff(np.asarray(p, dtype=float).ravel())) / dt for p in parts
             if np.size(p) > 1]
    return float(np.percentile(np.concatenate(rates), 99.0)) if rates else 0.0


def extrapolation(train_u, held_u, dt: float) -> str:
    """Why a rate-dependent PI's slopes are extrapolated on ``held_u``, or ``""``.

    Parameters
    ----------
    train_u, held_u : sequence of ndarray
        The fitted and the predicted input samples (e.g. V), one array per recording.
    dt : float
        Sample time in s.
    """
    fast_tr, fast_held = _fastest(train_u, dt), _fastest(held_u, dt)
    if not (fast_tr > 0.0 and fast_held > RATE_REACH * fast_tr):
        return ""
    return (f"the held-out input moves up to {fast_held / fast_tr:.3g}x as fast as the "
            f"training data ({fast_held:.4g} against {fast_tr:.4g} input units/s, 99th "
            "percentiles of |du/dt|): its rate terms k_i du/dt p_i (eq. 6) are extrapolated "
            "there; train on recordings that span the rates it must predict")
