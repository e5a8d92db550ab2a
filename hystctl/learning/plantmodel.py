"""The learning plant: how the learned table reaches the output, linearized.

The ILC table is added to the wrapped controller's command, so what it acts on is the plant
with that controller's feedback closed around it. Linearized about the periodic motion
(``docs/learning.md``)::

    P(z) = G_u(z) / (1 + G_u(z) C(z))                                     (ILC-3)

``G_u`` [output units per command unit, mm/kV] is the plant's small-signal response from its
first input to its first output, ``C`` [kV/mm] the wrapped controller's linear feedback (none
for a feedforward: ``P = G_u``). A hysteretic plant has no single ``G_u``: its incremental
gain depends on the branch it is on. :class:`LinearPlant` therefore carries the linear
dynamics with unit static gain and a *range of slopes*; the nominal slope builds the learning
filter, the convergence check (:mod:`.convergence`) covers every slope of the range.

Transfer functions are ``(b, a)`` in descending powers of ``z`` (:func:`scipy.signal.ss2tf`,
:func:`scipy.signal.freqz`), sample time ``Ts``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.errors import InputError

__all__ = ["LinearPlant", "linear_plant", "feedback_tf", "learning_plant", "response"]


@dataclass(frozen=True)
class LinearPlant:
    """Small-signal model of a plant's first input -> first output.

    Attributes
    ----------
    b, a : ndarray
        The linear dynamics with unit static gain, descending powers of ``z``.
    gain : float
        Output units per command unit at slope 1 (the DEA twin: ``y_range / u_span`` mm/kV).
    slopes : (float, float, float)
        Smallest, nominal and largest incremental slope of the static part (hysteresis) over
        the admissible range, dimensionless (1 for a linear plant).
    dt : float
        Sample time in s.
    source : str
        Where the model came from, for the record.
    """

    b: np.ndarray
    a: np.ndarray
    gain: float
    slopes: tuple[float, float, float]
    dt: float
    source: str = ""

    def to_dict(self) -> dict:
        """Plain data for ``meta.json``."""
        return {"b": [float(x) for x in self.b], "a": [float(x) for x in self.a],
                "gain": float(self.gain), "slopes": [float(s) for s in self.slopes],
                "dt": float(self.dt), "source": self.source}


def linear_plant(plant, dt: float, output_range=None) -> LinearPlant:
    """The plant's :class:`LinearPlant` (its ``linearization(dt, output_range)``).

    ``output_range`` ``(lo, hi)`` in output units (mm) limits the slope range to the outputs
    the reference visits (default: the plant's whole range).

    Raises
    ------
    InputError
        The plant has no linearization (give the ILC a model: a Hammerstein model file).
    """
    from scipy.signal import ss2tf

    lin = getattr(plant, "linearization", None)
    if lin is None:
        raise InputError(
            f"ilc: plant {getattr(plant, 'kind', type(plant).__name__)} gives no linear model "
            "for the learning filter and the convergence check; give the controller "
            "plant_model: FILE (a Hammerstein model, hystctl identify --dynamics)")
    d = lin(dt, output_range)
    ad, bd, c = (np.asarray(d[k], dtype=float) for k in ("ad", "bd", "c"))
    b, a = ss2tf(ad, bd.reshape(-1, 1), c.reshape(1, -1), np.zeros((1, 1)))
    b = np.trim_zeros(np.atleast_1d(b[0]), "f") if np.any(b[0]) else np.zeros(1)
    # unit static gain (the gain and slopes carry the rest)
    dc = np.polyval(b, 1.0) / np.polyval(a, 1.0)
    return LinearPlant(b / dc, a, float(d["gain"]) * float(dc), tuple(d["slopes"]), float(dt),
                       d.get("source", getattr(plant, "kind", "")))


def feedback_tf(controller, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The linear feedback ``C(z)`` [command units per output unit] of a controller, or None.

    Knows the DEA two-level structure (:mod:`hystctl.controllers.two_level`): the PI
    ``kp + ki Ts z / (z - 1)`` (backward Euler) on the normalized error, scaled by
    ``u_span / y_range``. A controller without ``use_pi`` is taken as feedforward only.
    """
    if not getattr(controller, "use_pi", False):
        return None
    nz = controller.normalization
    kp, ki = float(controller.kp), float(controller.ki)
    scale = nz.u_span / nz.y_range
    return scale * np.array([kp + ki * dt, -kp]), np.array([1.0, -1.0])


def learning_plant(lin: LinearPlant, feedback, slope: float) -> tuple[np.ndarray, np.ndarray]:
    """(ILC-3) at one slope: ``G_u = slope gain b / a`` closed with ``C = bc / ac``."""
    bg = slope * lin.gain * np.asarray(lin.b, dtype=float)
    ag = np.asarray(lin.a, dtype=float)
    if feedback is None:
        return bg, ag
    bc, ac = feedback
    return np.polymul(bg, ac), np.polyadd(np.polymul(ag, ac), np.polymul(bg, bc))


def response(b, a, n: int) -> np.ndarray:
    """``b(z) / a(z)`` at the harmonics ``z = exp(2 pi j k / n)``, ``k = 0 .. n // 2``."""
    from scipy.signal import freqz

    w = 2.0 * np.pi * np.arange(n // 2 + 1) / n
    _, h = freqz(b, a, worN=w)
    if not np.all(np.isfinite(h)):
        raise InputError("ilc: the learning plant has a pole on the unit circle at a harmonic "
                         "of the period (a pure integrator without feedback)")
    return h
