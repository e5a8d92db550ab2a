"""Ramps from rest to a reference's first value: at rest (half-cosine) or at speed (power law).

A run that starts where the plant is not is brought there first (the pre-roll,
:mod:`hystctl.engine.preroll`). The ramp from ``rest`` to ``r(0)`` in ``n`` samples of ``dt``
(``T = n dt``, samples ``k = 0 .. n - 1`` at ``t = (k - n) dt``, the run's first sample at
``t = 0``) joins the reference one of two ways:

``value`` (:func:`half_cosine`)
    ``z(t) = rest + d (1 - cos(pi (t + T) / T)) / 2``, ``d = r(0) - rest``: it arrives at
    ``r(0)`` at rest, so a reference that leaves ``r(0)`` at a slope starts from a halt.
``slope`` (:func:`at_speed`)
    ``z(t) = rest + d ((t + T) / T)^m``, ``m >= 2``: it leaves rest at zero velocity (and, for
    ``m > 2``, zero acceleration), rises monotonically (no reversal) and arrives at ``r(0)``
    with the reference's own first slope ``s = (r(1) - r(0)) / dt``. ``m`` makes the sampled
    joint exact: the ramp's last step ``r(0) - z(-dt)`` is ``s dt``, the reference's first
    step (:func:`join_exponent`); then ``z'(0) = m d / T`` is ``s`` to first order in
    ``dt / T``. It needs ``s`` of the sign of ``d`` and ``|s| T >= 2 |d|`` (the
    constant-acceleration ramp, ``m = 2``, is the shortest; a shorter one would need a
    velocity step at rest).
"""

from __future__ import annotations

import math

import numpy as np

from hystctl.errors import HystctlError

__all__ = ["JOINS", "JoinError", "ramp_to", "half_cosine", "at_speed", "join_exponent"]

#: how a ramp joins the reference (module docstring)
JOINS = ("value", "slope")


class JoinError(HystctlError):
    """A reference the ``slope`` ramp cannot join; ``field`` is the parameter at fault
    (``"join"`` or ``"ramp"``), the message says what would be right."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def half_cosine(rest: float, r0: float, n: int) -> np.ndarray:
    """``join: value``: ``rest + (r0 - rest) (1 - cos(pi k / n)) / 2``, ``k = 0 .. n - 1``."""
    k = np.arange(int(n))
    return rest + (r0 - rest) * 0.5 * (1.0 - np.cos(np.pi * k / max(int(n), 1)))


def join_exponent(rest: float, r0: float, step: float, n: int, dt: float) -> float:
    """The exponent ``m`` of the ``slope`` ramp (module docstring).

    ``rest + d (1 - 1/n)^m = r0 - step`` with ``d = r0 - rest``: the ramp's last sample is one
    reference step before ``r0``, so ``m = ln(1 - step / d) / ln(1 - 1/n)``.

    Parameters
    ----------
    rest, r0 : float
        Where the ramp starts (the plant at rest) and the reference's first value.
    step : float
        The reference's first step ``r(1) - r(0)`` (its first slope times ``dt``).
    n : int
        Samples of the ramp.
    dt : float
        Sample time [s] (for the messages' slopes and seconds).

    Raises
    ------
    JoinError
        No monotone ramp from rest at zero velocity arrives at ``r0`` with that slope in
        ``n`` samples; the message says what would.
    """
    d = float(r0) - float(rest)
    slope = float(step) / dt
    if step == 0.0:
        raise JoinError("join", f"slope: the reference's first slope is 0; join: value (the "
                        f"half-cosine to r(0) = {r0:.6g}) already arrives at rest")
    if d == 0.0 or step * d < 0:
        raise JoinError(
            "join", f"slope: the reference starts at {r0:.6g} and leaves it at {slope:.6g} /s, "
            + ("where the plant already is at rest" if d == 0.0 else
               f"back towards the plant's rest value {float(rest):.6g}")
            + "; a ramp from rest cannot arrive with that slope without a reversal: use "
            "join: value")
    T = int(n) * dt
    if n < 2 or abs(slope) * T < 2.0 * abs(d):
        raise JoinError(
            "ramp", f"{T:.6g} s is too short to bring the plant from rest ({float(rest):.6g}) "
            f"to r(0) = {r0:.6g} at the reference's first slope {slope:.6g} /s from zero "
            f"velocity: give ramp >= {2.0 * abs(d) / abs(slope):.6g} s (2 |r(0) - rest| / "
            "|slope|, the constant-acceleration ramp)")
    if step / d >= 1.0:
        raise JoinError(
            "join", f"slope: the reference's first step {step:.6g} reaches past r(0) = "
            f"{r0:.6g} from rest {float(rest):.6g}; nothing to ramp at that slope: use "
            "join: value")
    return math.log1p(-step / d) / math.log1p(-1.0 / int(n))


def at_speed(rest: float, r0: float, step: float, n: int, dt: float) -> np.ndarray:
    """``join: slope``: ``rest + (r0 - rest) (k / n)^m``, ``k = 0 .. n - 1``, ``m`` of
    :func:`join_exponent` (raises its :class:`JoinError`)."""
    m = join_exponent(rest, r0, step, n, dt)
    return rest + (float(r0) - float(rest)) * (np.arange(int(n)) / int(n)) ** m


def ramp_to(r, dt: float, *, ramp: float, hold: float, rest: float,
            join: str = "value") -> np.ndarray:
    """The ramp from ``rest`` to ``r[0]`` in ``ramp`` s joined as ``join`` (module docstring),
    then ``r[0]`` for ``hold`` s: shape ``(n_ramp + n_hold,)``, the reference's units.

    Raises
    ------
    JoinError
        An unknown ``join``; ``join: slope`` with a hold (it would stop the plant at ``r(0)``),
        without a ramp, or with a reference it cannot join (:func:`join_exponent`).
    """
    if join not in JOINS:
        raise JoinError("join", f"{join!r}; use one of {', '.join(JOINS)}")
    n_ramp, n_hold = int(round(ramp / dt)), int(round(hold / dt))
    r0 = float(r[0])
    if join == "value":
        if n_ramp + n_hold == 0:
            return np.zeros(0)
        return np.concatenate([half_cosine(rest, r0, n_ramp), np.full(n_hold, r0)])
    if n_hold:
        raise JoinError("hold", "join: slope enters the reference at speed; a hold at r(0) "
                        "would stop the plant there: give hold: 0 (or join: value)")
    if n_ramp == 0:
        raise JoinError("ramp", "join: slope needs a ramp: give ramp > 0 s")
    if len(r) < 2:
        raise JoinError("join", "slope needs a reference of two samples or more (its first "
                        "slope)")
    return at_speed(rest, r0, float(r[1]) - r0, n_ramp, dt)
