"""Design the learning law for one plant, controller and reference, and check it converges.

:func:`design` takes the plant's linearization (:mod:`.plantmodel`), closes the base
controller's feedback around it (ILC-3) at the nominal slope to build ``L0``, evaluates the
convergence bound (ILC-5) over the plant's whole slope range, and refuses a gain outside it
(:class:`~hystctl.errors.InputError` with the bound) unless the controller is forced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.errors import InputError
from hystctl.learning.convergence import ConvergenceBound, contraction, gain_bound
from hystctl.learning.law import LearningLaw
from hystctl.learning.plantmodel import (
    LinearPlant,
    feedback_tf,
    learning_plant,
    linear_plant,
    response,
)

__all__ = ["Design", "design", "SLOPE_GRID"]

#: slopes sampled between the smallest and the largest for the bound (geometric grid)
SLOPE_GRID = 9


@dataclass
class Design:
    """A checked learning law.

    Attributes
    ----------
    law : LearningLaw
    bound : ConvergenceBound
        Over the plant's slope range.
    rate : float
        ``max_k |rho_k|`` at the chosen gain and the nominal slope (< 1: converges).
    worst_rate : float
        The same over the whole slope range.
    linear : LinearPlant
    forced : bool
        The gain lies outside the bound and ``force`` was set.
    """

    law: LearningLaw
    bound: ConvergenceBound
    rate: float
    worst_rate: float
    linear: LinearPlant
    forced: bool = False

    def to_dict(self) -> dict:
        """Plain data (``meta.json``)."""
        return {**self.law.to_dict(), **self.bound.to_dict(), "rate": float(self.rate),
                "worst_rate": float(self.worst_rate), "forced": bool(self.forced),
                "plant_model": self.linear.to_dict()}


def _slopes(lin: LinearPlant) -> list[float]:
    lo, nom, hi = lin.slopes
    grid = list(np.geomspace(lo, hi, SLOPE_GRID)) if hi > lo else [lo]
    return sorted({*grid, float(nom)})


def design(plant, ilc, n: int, dt: float, *, linear: LinearPlant | None = None,
           output_range=None) -> Design:
    """The law of ``ilc`` for ``plant`` and a period of ``n`` samples at ``dt`` s, checked.

    Parameters
    ----------
    plant : Plant
        Gives :func:`~hystctl.learning.plantmodel.linear_plant` unless ``linear`` is given.
    ilc : IterativeLearning
        Its gain, Q filter, learning filter, force flag and base controller.
    n : int
        Samples per period.
    dt : float
        Sample time in s.
    linear : LinearPlant, optional
        The plant's small-signal model (e.g. from a Hammerstein model).
    output_range : (float, float), optional
        The outputs the reference visits (mm): the slope range of the check.

    Raises
    ------
    InputError
        The gain lies outside the convergence bound (the message gives the bound, the
        harmonic and the slope that set it) and ``ilc.force`` is not set.
    """
    lin = linear if linear is not None else linear_plant(plant, dt, output_range)
    fb = feedback_tf(ilc.base, dt)
    nominal = float(lin.slopes[1])
    p0 = response(*learning_plant(lin, fb, nominal), n)
    static = nominal * lin.gain
    law = LearningLaw.from_plant(p0, n=n, dt=dt, gain=ilc.gain, q_hz=ilc.q_hz,
                                 q_order=ilc.q_order, filter=ilc.learn,
                                 lead=int(round(ilc.lead_s / dt)), static_gain=static)
    plants = {s: response(*learning_plant(lin, fb, s), n) for s in _slopes(lin)}
    bound = gain_bound(law, plants)
    rate = contraction(law, p0)
    worst = max(contraction(law, p) for p in plants.values())
    forced = False
    if not bound.admits(ilc.gain) and int(ilc.iterations) > 0:  # a replay learns nothing
        if not ilc.force:
            raise InputError(
                f"ilc.gain: {ilc.gain:g} is outside the convergence bound: the law converges "
                f"for {bound.lower:g} < gain < {bound.upper:.4g} (set by the {bound.worst_hz:g} "
                f"Hz harmonic at hysteresis slope {bound.worst_slope:.3g}; condition "
                f"max_k |Q_k (1 - gain L0_k P_k)| < 1, docs/learning.md); choose a gain inside "
                "it, lower q_hz, or set force: true")
        forced = True
    return Design(law, bound, rate, worst, lin, forced)
