"""Convergence of the learning law: the gain bound, computed two ways.

With every operator of (ILC-1) circulant on one period (:mod:`.law`), iteration ``j -> j+1``
multiplies harmonic ``k`` of the table's deviation from its fixed point by

    rho_k(gamma) = Q_k (1 - gamma z_k),     z_k = L0_k P_k                     (ILC-4)

and the table converges monotonically in the 2-norm iff ``max_k |rho_k| < 1`` (the lifted
iteration matrix is normal, its 2-norm is its largest eigenvalue modulus). Solving
``|rho_k(gamma)| < 1`` for ``gamma > 0`` at each harmonic gives an interval; for ``Q_k > 0``
and ``z_k != 0``

    gamma < ( Re z_k + sqrt( (Re z_k)^2 + |z_k|^2 (1 / Q_k^2 - 1) ) ) / |z_k|^2     (ILC-5)

(the positive root of ``gamma^2 |z|^2 - 2 gamma Re z + 1 - 1/Q^2 = 0``). The *bound* is the
smallest right-hand side over the harmonics and over every plant of the uncertainty set (a
hysteretic plant's slopes, :mod:`.plantmodel`). A harmonic the table cannot reach
(``L0_k = 0``) only keeps its value (``|rho_k| = Q_k <= 1``): it never grows.

:func:`gain_bound` evaluates (ILC-5) in the frequency domain; :func:`lifted_norm` builds the
lifted ``N x N`` matrix ``Q (I - gamma L0 P)`` in the time domain (the zero-phase filter and the
learning filter applied to unit vectors, the plant as the circulant matrix of its periodic
impulse response by :func:`scipy.signal.sosfilt`) and takes its spectral norm: an independent
check of the bound (tests: the norm crosses 1 at the bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.learning.law import LearningLaw, unreachable

__all__ = ["ConvergenceBound", "gain_bound", "contraction", "lifted_matrix", "lifted_norm"]


@dataclass(frozen=True)
class ConvergenceBound:
    """The gains for which (ILC-1) converges on every plant of a set.

    Attributes
    ----------
    upper : float
        Largest admissible gain (exclusive); ``inf`` when every gain converges.
    lower : float
        Smallest admissible gain (exclusive, 0 unless a harmonic with ``Q_k = 1`` has
        ``Re z_k <= 0``, when no gain converges and ``upper`` is 0).
    worst_hz : float
        The harmonic that sets ``upper``, in Hz.
    worst_slope : float
        The plant slope at which it is set.
    """

    upper: float
    lower: float
    worst_hz: float
    worst_slope: float

    def admits(self, gain: float) -> bool:
        """Whether ``gain`` lies strictly inside the bound."""
        return self.lower < gain < self.upper

    def to_dict(self) -> dict:
        """Plain data (``meta.json``)."""
        return {"gain_upper": float(self.upper), "gain_lower": float(self.lower),
                "worst_hz": float(self.worst_hz), "worst_slope": float(self.worst_slope),
                "condition": "max_k |Q_k (1 - gain L0_k P_k)| < 1 (ILC-4/5)"}


def _roots(q: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper root of (ILC-5) per harmonic (``inf`` upper where ``Q_k = 0``)."""
    re, mag2 = z.real, np.abs(z) ** 2
    upper = np.full(z.shape, np.inf)
    lower = np.zeros(z.shape)
    live = (q > 0) & (mag2 > 0)
    with np.errstate(divide="ignore"):
        extra = mag2[live] * (1.0 / q[live] ** 2 - 1.0)
    disc = np.sqrt(np.maximum(re[live] ** 2 + np.maximum(extra, 0.0), 0.0))
    upper[live] = (re[live] + disc) / mag2[live]
    lower[live] = (re[live] - disc) / mag2[live]
    return lower, upper


def gain_bound(law: LearningLaw, plants: dict[float, np.ndarray]) -> ConvergenceBound:
    """(ILC-5): the admissible gains of ``law`` for every plant response in ``plants``.

    Parameters
    ----------
    law : LearningLaw
    plants : dict
        ``{slope: P_k}``, the learning plant at the period's harmonics for each slope of the
        uncertainty set (:func:`hystctl.learning.plantmodel.response`).
    """
    q = law.q_response()
    f = law.harmonics_hz
    best = (np.inf, 0.0, float("nan"), float("nan"))
    lo_all = 0.0
    for slope, p in plants.items():
        z = law.l0 * np.asarray(p)
        reach = ~(unreachable(law.l0) | unreachable(p))
        lower, upper = _roots(q, np.where(reach, z, 0.0))
        upper = np.where(reach, upper, np.inf)
        lower = np.where(reach, lower, 0.0)
        lo_all = max(lo_all, float(lower.max()))
        i = int(np.argmin(upper))
        if upper[i] < best[0]:
            best = (float(upper[i]), 0.0, float(f[i]), float(slope))
    return ConvergenceBound(best[0], max(lo_all, 0.0), best[2], best[3])


def contraction(law: LearningLaw, p: np.ndarray, gain: float | None = None) -> float:
    """``max_k |rho_k|`` of (ILC-4) over the reachable harmonics (< 1: converges)."""
    g = law.gain if gain is None else float(gain)
    reach = ~(unreachable(law.l0) | unreachable(p))
    rho = np.abs(law.q_response() * (1.0 - g * law.l0 * np.asarray(p)))
    return float(rho[reach].max()) if reach.any() else 0.0


def _periodic_impulse(b, a, n: int) -> np.ndarray:
    """The plant's response to a unit impulse every ``n`` samples, in periodic steady state."""
    from scipy.signal import sosfilt, tf2sos

    poles = np.roots(np.asarray(a, dtype=float))
    r = float(np.max(np.abs(poles))) if poles.size else 0.0
    decay = 1 if r <= 0 else int(np.ceil(np.log(1e-15) / np.log(min(r, 1 - 1e-12))))
    periods = max(2, int(np.ceil(decay / n)) + 1)
    x = np.zeros(periods * n)
    x[::n] = 1.0
    # second-order sections: the direct form's round-off grows with poles clustered near 1
    return sosfilt(tf2sos(b, a), x)[-n:]


def lifted_matrix(law: LearningLaw, b, a, gain: float | None = None) -> np.ndarray:
    """The lifted iteration matrix ``Q (I - gain L0 P)``, ``N x N``, built in the time domain.

    ``P`` is the circulant matrix of the periodic impulse response of ``b / a``
    (:func:`scipy.linalg.circulant`), ``Q`` and ``L0`` the law's operators applied to the
    columns of the identity; harmonics the table cannot reach are removed from ``P`` the way
    the law removes them from ``L0``.
    """
    from scipy.linalg import circulant

    g = law.gain if gain is None else float(gain)
    n = law.n
    eye = np.eye(n)
    pm = circulant(_periodic_impulse(b, a, n))
    lm = law.learning_filter(eye)
    qm = law.q(eye)
    return qm @ (eye - g * (lm @ pm))


def lifted_norm(law: LearningLaw, b, a, gain: float | None = None) -> float:
    """Spectral norm of :func:`lifted_matrix`, restricted to the harmonics the law learns.

    The unreachable harmonics (``L0_k = 0``) are projected out, as (ILC-4)'s maximum skips
    them: their factor is ``Q_k <= 1`` and does not decide convergence.
    """
    m = lifted_matrix(law, b, a, gain)
    n = law.n
    keep = ~unreachable(law.l0)
    # projector onto the learned harmonics (real: a harmonic and its mirror together)
    spec = np.fft.rfft(np.eye(n), axis=0) * keep.reshape(-1, 1)
    proj = np.fft.irfft(spec, n=n, axis=0)
    return float(np.linalg.norm(proj @ m @ proj, 2))
