"""What one recording can tell apart: conditioning and collinearity of regressor blocks.

A two-input model (CRPI, piezo eq. 9) adds the voltage part ``H1[u]`` and the load part
``H2[F]``. When ``u`` and ``F`` move together (same frequency and phase), the plays of ``F``
are nearly plays of ``u`` at other thresholds: the columns of ``H2``'s regressor lie (almost)
in the span of ``H1``'s, and least squares trades one against the other. The fit then looks
excellent on its own data and fails on any other phase relation.

The measure is the **principal angles** between the two blocks' column spaces (Björck and
Golub 1973): with the columns centered (the constant column is shared) and scaled to unit
norm, ``B1 = Q1 R1`` and ``B2 = Q2 R2`` (thin QR), the singular values of ``Q1^T Q2`` are the
cosines of the angles, the **canonical correlations** ``rho_1 >= rho_2 >= ...`` of the two
blocks. ``rho = 1``: a combination of ``H2``'s columns that a combination of ``H1``'s
reproduces exactly, so its coefficient is not determined by the data. The right singular
vectors give those combinations in ``H2``'s coefficients (:func:`principal_angles`), so a
fit can leave them out (:func:`separable_directions`).

The same test between an RDPI's offset columns ``p_i`` and its rate columns ``du/dt p_i``
(eq. 6) says whether its rate terms are identifiable: on one rate profile the rate is a
function of the input on each branch and ``rho_1`` is close to 1.

:data:`CONFOUNDED` is the canonical correlation above which a direction counts as
confounded: ``rho > 0.99`` is an angle below 8.1 degrees, i.e. at most 14 % of that
combination's variation is seen apart from the other block. Once a recording is confounded,
the directions above :data:`GUARD` (0.9, angles below 26 degrees) are suspect too: the
coefficient of a direction seen apart only by ``sin(angle)`` picks up the model's misfit
amplified by ``1 / sin(angle)``, and on the piezo twin's confounded recording the directions
at 0.965 and 0.986 were what made a fit worse than the voltage-only PI held out (the gap in
that spectrum lies between 0.29 and 0.96: any guard from 0.8 to 0.95 gives the same fit).
A recording that is not confounded keeps every direction (noise-free data then give the
planted parameters exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BlockReport", "principal_angles", "separable_directions", "block_report",
           "rate_explained", "CONFOUNDED", "GUARD", "RATE_BINS"]

#: canonical correlation above which a direction of a block is confounded with the other
CONFOUNDED = 0.99
#: on a confounded recording, the directions above this are left out of a fit too
GUARD = 0.9


def _orth(B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centered, unit-norm columns of ``B``: ``(Q, R, scale)`` with ``(B - mean) / scale = Q R``."""
    C = B - B.mean(axis=0)
    s = np.linalg.norm(C, axis=0)
    s[s == 0.0] = 1.0
    Q, R = np.linalg.qr(C / s)
    return Q, R, s


def principal_angles(B1: np.ndarray, B2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Canonical correlations of two column blocks and ``B2``'s canonical coefficients.

    Parameters
    ----------
    B1 : ndarray, shape (n, p1)
    B2 : ndarray, shape (n, p2)
        Regressor blocks on the same samples (columns are centered and scaled here).

    Returns
    -------
    rho : ndarray, shape (p2,)
        Cosines of the principal angles, descending (the ones beyond ``p1`` are 0).
    W : ndarray, shape (p2, p2)
        Column ``k``: the coefficients of ``B2``'s original columns whose combination
        (centered) makes angle ``arccos(rho[k])`` with ``B1``'s span.
    """
    Q1, _, _ = _orth(B1)
    Q2, R2, s2 = _orth(B2)
    U, rho, Vt = np.linalg.svd(Q1.T @ Q2, full_matrices=True)
    p2 = B2.shape[1]
    full = np.zeros(p2)
    full[: rho.size] = np.clip(rho, 0.0, 1.0)
    # Q2 v = (B2c / s2) R2^-1 v: coefficients of B2's columns
    W = np.linalg.lstsq(R2, Vt.T, rcond=None)[0] / s2[:, None]
    return full, W


def separable_directions(B1: np.ndarray, B2: np.ndarray, threshold: float | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """A basis of ``B2``'s coefficients whose combinations ``B1`` cannot mimic.

    ``threshold`` defaults to :data:`GUARD` when some direction is above :data:`CONFOUNDED`
    (the recording is confounded), else to 1 (every direction is kept).

    Returns
    -------
    W : ndarray, shape (p2, k)
        The canonical coefficient vectors with ``rho <= threshold`` (``k`` of them, possibly
        0): restricting ``B2``'s coefficients to ``W z`` drops the confounded directions.
    rho : ndarray, shape (p2,)
        Every canonical correlation (:func:`principal_angles`).
    """
    rho, W = principal_angles(B1, B2)
    if threshold is None:
        threshold = GUARD if rho.size and rho[0] > CONFOUNDED else 1.0
    keep = rho <= threshold
    return W[:, keep], rho


#: bands of the input in :func:`rate_explained`
RATE_BINS = 40
#: :func:`rate_explained` averages the rate over this fraction (1 / RATE_SMOOTH) of the record
RATE_SMOOTH = 200


def _scaled_cond(B: np.ndarray) -> float:
    s = np.linalg.norm(B, axis=0)
    s[s == 0.0] = 1.0
    sv = np.linalg.svd(B / s, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


@dataclass
class BlockReport:
    """Conditioning and collinearity of two regressor blocks (module docstring).

    Attributes
    ----------
    names : tuple of str
        The blocks, e.g. ``("H1", "H2")``.
    cond : tuple of float
        Condition number of each block (columns scaled to unit norm).
    rho : ndarray
        Canonical correlations between the blocks, descending.
    n_confounded : int
        Directions of the second block with ``rho > threshold``.
    threshold : float
    """

    names: tuple[str, str]
    cond: tuple[float, float]
    rho: np.ndarray
    n_confounded: int
    threshold: float = CONFOUNDED

    @property
    def confounded(self) -> bool:
        """Whether some combination of the second block is confounded with the first."""
        return self.n_confounded > 0

    @property
    def angle_deg(self) -> float:
        """The smallest principal angle in degrees."""
        return float(np.degrees(np.arccos(min(1.0, float(self.rho[0]))))) if self.rho.size \
            else 90.0

    def to_dict(self) -> dict:
        """Plain data for a ``fit:`` block."""
        a, b = self.names
        return {"blocks": f"{a} vs {b}", f"cond_{a}": float(self.cond[0]),
                f"cond_{b}": float(self.cond[1]),
                "canonical_correlations": [float(x) for x in self.rho],
                "smallest_angle_deg": self.angle_deg,
                "confounded_directions": int(self.n_confounded),
                "threshold": float(self.threshold), "confounded": self.confounded}

    def sentence(self) -> str:
        """One line for the user."""
        a, b = self.names
        head = (f"{a} vs {b}: largest canonical correlation {float(self.rho[0]):.6f} "
                f"(smallest angle {self.angle_deg:.3g} deg), {self.n_confounded} of "
                f"{self.rho.size} {b} direction(s) confounded (> {self.threshold:g}); "
                f"condition numbers {self.cond[0]:.3g} ({a}), {self.cond[1]:.3g} ({b})")
        return head


def block_report(B1: np.ndarray, B2: np.ndarray, names: tuple[str, str],
                 threshold: float = CONFOUNDED) -> BlockReport:
    """:class:`BlockReport` of two regressor blocks on the same samples."""
    rho, _ = principal_angles(B1, B2)
    return BlockReport(names, (_scaled_cond(B1), _scaled_cond(B2)), rho,
                       int(np.sum(rho > threshold)), threshold)


def rate_explained(u: np.ndarray, rate: np.ndarray, bins: int = RATE_BINS) -> float:
    """How much of the rate ``du/dt`` the input's value and direction alone determine.

    The fraction of the rate's variance explained by its mean over each cell of ``bins``
    equal bands of ``u`` times the direction of motion (rising, falling, at rest):

    .. math:: R^2 = 1 - \\sum_k (\\dot u_k - \\bar{\\dot u}_{c(k)})^2 /
              \\sum_k (\\dot u_k - \\bar{\\dot u})^2

    The rate is first averaged over ``n / RATE_SMOOTH`` samples (sensor noise on ``u``).
    Near 1 (a periodic input at one frequency: one rate profile) every rate term
    ``k_i du/dt p_i`` of eq. 6 is a function of the branch and the position on it, as the
    static hysteresis is, so the fit cannot say whether what they model depends on the rate
    or is rate-independent shape the PI class misses; predictions at other rates are not
    determined by the data.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Input (V).
    rate : ndarray, shape (n,)
        Its rate estimate (V/s), e.g. :func:`hystctl.identify.regressors.rate_sequence`.
    bins : int
        Bands of ``u`` over its range.

    Returns
    -------
    float
        ``R^2`` in [0, 1] (1 when the rate does not vary).
    """
    u, rate = np.asarray(u, dtype=float), np.asarray(rate, dtype=float)
    # a centred moving average over 1/200 of the record: sensor noise on u, amplified by
    # the difference, would otherwise pass for rates of its own
    w = max(1, u.size // RATE_SMOOTH)
    if w > 1:
        k = np.ones(w)
        rate = np.convolve(rate, k, "same") / np.convolve(np.ones(u.size), k, "same")
    tot = float(np.sum((rate - rate.mean()) ** 2))
    if tot == 0.0 or u.size < 2:
        return 1.0
    lo, span = float(u.min()), float(np.ptp(u)) or 1.0
    band = np.minimum(((u - lo) / span * bins).astype(int), bins - 1)
    cell = band * 3 + (np.sign(rate).astype(int) + 1)
    n = np.bincount(cell, minlength=3 * bins)
    mean = np.bincount(cell, weights=rate, minlength=3 * bins) / np.maximum(n, 1)
    res = float(np.sum((rate - mean[cell]) ** 2))
    return max(0.0, 1.0 - res / tot)
