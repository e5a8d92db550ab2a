"""The learning law of iterative learning control (ILC) for a periodic reference.

One *iteration* is a stretch of whole periods of the reference run with a fixed learned
feedforward; between iterations the feedforward table (one period of ``N`` samples) is
updated from the error of the iteration::

    u_{j+1} = Q ( u_j + gamma L0 e_j )                                      (ILC-1)

``u_j`` [command units, kV] is the table added to the wrapped controller's command, ``e_j =
r - y`` [output units, mm] the error of iteration ``j`` (averaged over the periods after the
first, which lets the loop settle after the update), ``gamma`` the learning gain and

* ``L0`` the *learning filter*, one of
  - ``"inverse"``: the inverse of the nominal learning plant ``P0`` (the map from the table
    to the output with the wrapped controller's feedback closed, :mod:`.plantmodel`),
    ``L0 = P0^-1``, applied per harmonic of the period (the plant-inversion ILC of
    Bristow, Tharayil & Alleyne, IEEE Control Syst. Mag. 26(3), 2006, eq. 14);
  - ``"lead"``: the inverse of ``P0``'s static gain with a phase lead of ``lead`` samples,
    ``L0 = z^lead / P0(1)`` (the P-type ILC with a time shift, ibid. eq. 12);
* ``Q`` a *zero-phase* low-pass: a Butterworth filter of order ``q_order`` and cut-off
  ``q_hz`` run forwards and backwards (:func:`scipy.signal.sosfiltfilt`) over the period
  extended periodically on both sides, so ``Q(e^{jw}) = |H(e^{jw})|^2`` exactly, real and in
  [0, 1] (no phase, no edge transient of a finite record).

All three operators are *circulant* on one period (they commute with a shift by a sample,
wrapping around), so they are diagonal in the period's discrete Fourier basis: harmonic
``k`` (``f_k = k / (N Ts)``) of the table is multiplied by ``Q_k (1 - gamma L0_k P_k)`` per
iteration when the plant acts as ``P``. That gives the convergence condition
(:mod:`.convergence`)::

    | Q_k (1 - gamma L0_k P_k) | < 1   for every harmonic k                   (ILC-2)

(monotone convergence of the table in the 2-norm; ibid. eq. 27 with the lifted matrices).
The fixed point leaves the error ``(1 - Q_k) / (1 - Q_k (1 - gamma L0_k P_k))`` of
harmonic ``k`` of the initial one: nothing below the Q cut-off, everything far above it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import InputError

__all__ = ["LearningLaw", "LEARNING_FILTERS", "periodic_zero_phase", "unreachable"]

#: the learning filters ``L0`` (module docstring)
LEARNING_FILTERS = ("inverse", "lead")


def unreachable(p: np.ndarray, rel: float = 1e-9) -> np.ndarray:
    """Harmonics a plant response ``p`` does not pass (``|p_k| <= rel max |p|``), bool."""
    mag = np.abs(np.asarray(p))
    return mag <= rel * float(mag.max()) if mag.size else mag.astype(bool)


def periodic_zero_phase(x: np.ndarray, sos: np.ndarray, pad: int) -> np.ndarray:
    """Zero-phase filter ``sos`` applied to periodic signals (one period per column).

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, m)
        One period of each signal (samples along axis 0).
    sos : ndarray, shape (n_sections, 6)
        Second-order sections (:func:`scipy.signal.butter` with ``output="sos"``).
    pad : int
        Samples of periodic extension on each side (longer than the filter's transient).

    Returns
    -------
    ndarray, same shape as ``x``
        ``sosfiltfilt`` of the periodic extension, the middle period.
    """
    from scipy.signal import sosfiltfilt

    n = x.shape[0]
    width = [(pad, pad)] + [(0, 0)] * (x.ndim - 1)
    ext = np.pad(x, width, mode="wrap")
    return sosfiltfilt(sos, ext, axis=0)[pad:pad + n]


@dataclass
class LearningLaw:
    """The update (ILC-1) for a reference of ``n`` samples per period at ``dt`` s.

    Parameters
    ----------
    n : int
        Samples per period of the reference.
    dt : float
        Sample time ``Ts`` in s.
    gain : float
        Learning gain ``gamma`` (> 0).
    q_hz : float
        Cut-off (-3 dB) of one pass of the Butterworth filter in Hz; ``Q = |H|^2`` is 0.5
        there. Must lie below the Nyquist frequency ``1 / (2 Ts)``.
    q_order : int
        Butterworth order of one pass (``Q`` falls as ``f^(-4 q_order)`` far above ``q_hz``).
    l0 : ndarray, complex, shape (n // 2 + 1,)
        The learning filter's response at the period's harmonics ``0 .. n // 2``
        (:meth:`from_plant`), command units per output unit (kV/mm).
    filter : str
        Which ``L0`` it is (``"inverse"`` or ``"lead"``), for the record.
    """

    n: int
    dt: float
    gain: float
    q_hz: float
    q_order: int
    l0: np.ndarray
    filter: str = "inverse"
    lead: int = 0
    _sos: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        from scipy.signal import butter

        if not (isinstance(self.n, int | np.integer) and self.n >= 4):
            raise InputError(f"ilc: a period needs at least 4 samples, got {self.n!r}")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise InputError(f"ilc.gain: must be > 0, got {self.gain!r}")
        nyq = 0.5 / self.dt
        if not (np.isfinite(self.q_hz) and 0 < self.q_hz < nyq):
            raise InputError(f"ilc.q_hz: must lie between 0 and the Nyquist frequency "
                             f"{nyq:g} Hz, got {self.q_hz!r}")
        self.l0 = np.asarray(self.l0, dtype=complex)
        if self.l0.shape != (self.n // 2 + 1,) or not np.all(np.isfinite(self.l0)):
            raise InputError(f"ilc: the learning filter needs {self.n // 2 + 1} finite "
                             f"harmonics, got shape {self.l0.shape}")
        self._sos = butter(int(self.q_order), self.q_hz, btype="low", output="sos",
                           fs=1.0 / self.dt)

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_plant(cls, p0: np.ndarray, *, n: int, dt: float, gain: float, q_hz: float,
                   q_order: int = 2, filter: str = "inverse", lead: int = 0,
                   static_gain: float | None = None) -> LearningLaw:
        """The law whose ``L0`` is built from the nominal learning plant.

        Parameters
        ----------
        p0 : ndarray, complex, shape (n // 2 + 1,)
            ``P0`` at the period's harmonics (output units per command unit, mm/kV).
        filter : {"inverse", "lead"}
            ``L0 = 1 / P0`` per harmonic, or ``z^lead / static_gain`` (``lead`` samples of
            phase lead).
        static_gain : float, optional
            The open-loop plant's static gain (mm/kV) for ``"lead"``; default ``P0(1)``.

        Notes
        -----
        A harmonic the table cannot reach (``P0_k = 0``: the DC of a table under an
        integrating feedback, which rejects a constant offset) is not learned: ``L0_k = 0``.
        """
        if filter not in LEARNING_FILTERS:
            raise InputError(f"ilc.learn: unknown learning filter {filter!r}; valid: "
                             f"{', '.join(LEARNING_FILTERS)}")
        p0 = np.asarray(p0, dtype=complex)
        reach = unreachable(p0)
        k = np.arange(n // 2 + 1)
        l0 = np.zeros(n // 2 + 1, dtype=complex)
        if filter == "inverse":
            l0[~reach] = 1.0 / p0[~reach]
        else:
            g = float(static_gain) if static_gain is not None else float(p0[0].real)
            if not (np.isfinite(g) and g > 0):
                raise InputError(f"ilc.learn: lead needs a positive static gain, got {g!r}")
            l0[~reach] = np.exp(2j * np.pi * k[~reach] * int(lead) / n) / g
        return cls(n=int(n), dt=float(dt), gain=float(gain), q_hz=float(q_hz),
                   q_order=int(q_order), l0=l0, filter=filter, lead=int(lead))

    # -- the operators -------------------------------------------------------------------------
    @property
    def pad(self) -> int:
        """Samples of periodic extension for ``Q``: ten time constants of the cut-off."""
        return int(max(self.n, np.ceil(10.0 / (self.q_hz * self.dt))))

    @property
    def harmonics_hz(self) -> np.ndarray:
        """Frequencies of the period's harmonics ``0 .. n // 2`` in Hz."""
        return np.arange(self.n // 2 + 1) / (self.n * self.dt)

    def q_response(self) -> np.ndarray:
        """``Q_k = |H(e^{j w_k})|^2`` at the harmonics (real, in [0, 1])."""
        from scipy.signal import sosfreqz

        w = 2.0 * np.pi * np.arange(self.n // 2 + 1) / self.n
        _, h = sosfreqz(self._sos, worN=w)
        return np.abs(h) ** 2

    def q(self, x: np.ndarray) -> np.ndarray:
        """``Q x`` for one period ``x`` (or one period per column), zero phase."""
        return periodic_zero_phase(np.asarray(x, dtype=float), self._sos, self.pad)

    def learning_filter(self, e: np.ndarray) -> np.ndarray:
        """``L0 e`` for one period ``e`` (or one per column), per harmonic."""
        e = np.asarray(e, dtype=float)
        spec = np.fft.rfft(e, axis=0)
        shape = (-1,) + (1,) * (e.ndim - 1)
        return np.fft.irfft(spec * self.l0.reshape(shape), n=self.n, axis=0)

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        """(ILC-1): the next table from the table ``u`` [kV] and the error ``e`` [mm]."""
        u = np.asarray(u, dtype=float)
        e = np.asarray(e, dtype=float)
        if u.shape != (self.n,) or e.shape != (self.n,):
            raise InputError(f"ilc: table and error must have one period ({self.n} samples), "
                             f"got {u.shape} and {e.shape}")
        return self.q(u + self.gain * self.learning_filter(e))

    def to_dict(self) -> dict:
        """Plain data for ``meta.json``."""
        return {"law": "u_{j+1} = Q(u_j + gain L0 e_j)", "filter": self.filter,
                "gain": float(self.gain), "q_hz": float(self.q_hz),
                "q_order": int(self.q_order), "lead_samples": int(self.lead),
                "period_samples": int(self.n), "dt": float(self.dt)}
