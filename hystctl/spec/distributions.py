"""Probability distributions a Monte-Carlo study draws plant parameters from.

A spec writes a distribution as a one-key mapping: its kind, then its parameters, as a list
in the order below or as a mapping by name (``hystctl.spec.variations`` reads them)::

    {normal: [0.06, 0.01]}                      mean, std
    {normal: {mean: 0.06, std: 0.01}}           the same, by name
    {uniform: [4.5, 5.5]}                       low, high
    {lognormal: [0.0011, 0.2]}                  median, sigma (of the logarithm)
    {truncnormal: [0.06, 0.02, 0.0, 0.2]}       mean, std, low, high

=================  ===========================  =============================================
kind               parameters                   a draw
=================  ===========================  =============================================
``normal``         mean, std (>= 0)             ``mean + std z``
``uniform``        low, high (low <= high)      ``low + (high - low) v``
``lognormal``      median (> 0), sigma (>= 0)   ``median exp(sigma z)``: positive, skewed
``truncnormal``    mean, std (> 0), low, high   ``normal`` restricted to ``[low, high]``
=================  ===========================  =============================================

``z`` is standard normal and ``v`` uniform on [0, 1), both from the generator a draw is
given (:meth:`Distribution.sample`); the truncated normal is sampled by its inverse CDF (one
uniform per value, never rejection), so every distribution takes exactly one number of the
generator per value and a draw depends on nothing but the generator's seed. A standard
deviation (or sigma) of 0 and ``low == high`` give a constant, which pins a parameter.

Every kind is registered in :data:`hystctl.spec.distributions.DISTRIBUTIONS`; parameters that make
no
distribution (a negative standard deviation, ``low > high``, a non-finite number, an interval
of a truncated normal that holds no probability) raise :class:`~hystctl.errors.InputError`
naming the parameter, which the spec prefixes with its ``file:line``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from hystctl.errors import InputError
from hystctl.registry import Registry

__all__ = ["DISTRIBUTIONS", "Distribution", "Normal", "Uniform", "LogNormal", "TruncNormal"]


class Distribution:
    """Base of every distribution: named parameters, checked, and a seeded sampler.

    Subclasses set :attr:`kind` and :attr:`params` and implement :meth:`_check` and
    :meth:`_sample`. Instances are built from the spec's values, positional or by name.

    Parameters
    ----------
    *args, **kwargs : float
        The parameters, in the order of :attr:`params` or by name.

    Raises
    ------
    InputError
        A missing, unknown or non-finite parameter, or values that make no distribution.
    """

    kind: ClassVar[str] = ""
    #: parameter names, in the order a list gives them
    params: ClassVar[tuple[str, ...]] = ()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        names = self.params
        form = f"[{', '.join(names)}]"
        if len(args) > len(names):
            raise InputError(f"{self.kind} takes {len(names)} parameters {form}, got "
                             f"{len(args)}")
        values = dict(zip(names, args, strict=False))
        for k, v in kwargs.items():
            if k not in names:
                raise InputError(f"{self.kind}: unknown parameter {k!r}; its parameters: "
                                 f"{', '.join(names)}")
            if k in values:
                raise InputError(f"{self.kind}: {k} given twice")
            values[k] = v
        missing = [n for n in names if n not in values]
        if missing:
            raise InputError(f"{self.kind} takes {len(names)} parameters {form}; missing "
                             f"{', '.join(missing)}")
        for name in names:
            v = values[name]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InputError(f"{self.kind}.{name}: expected a number, got {v!r}")
            if not math.isfinite(float(v)):
                raise InputError(f"{self.kind}.{name}: {v} is not a finite number")
        self.values: dict[str, float] = {n: float(values[n]) for n in names}
        self._check(**self.values)

    def _check(self, **values: float) -> None:
        """Raise :class:`InputError` when the values make no distribution."""

    def _sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, size: int = 1) -> np.ndarray:
        """``size`` independent values, taking ``size`` numbers of ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
        size : int

        Returns
        -------
        ndarray, shape (size,)
        """
        return np.asarray(self._sample(rng, int(size)), dtype=float).reshape(int(size))

    def to_dict(self) -> dict[str, dict[str, float]]:
        """``{kind: {name: value}}``, the spec's form by name (``study.json`` records it)."""
        return {self.kind: dict(self.values)}

    def describe(self) -> str:
        """``normal(mean=0.06, std=0.01)``."""
        inner = ", ".join(f"{k}={v:g}" for k, v in self.values.items())
        return f"{self.kind}({inner})"

    def __repr__(self) -> str:
        return self.describe()


class Normal(Distribution):
    """Normal (Gaussian): ``mean + std z``."""

    kind = "normal"
    params = ("mean", "std")

    def _check(self, *, mean: float, std: float) -> None:
        if std < 0:
            raise InputError(f"normal.std: must be >= 0, got {std:g} (a standard deviation)")

    def _sample(self, rng, size):
        return self.values["mean"] + self.values["std"] * rng.standard_normal(size)


class Uniform(Distribution):
    """Uniform on ``[low, high)``."""

    kind = "uniform"
    params = ("low", "high")

    def _check(self, *, low: float, high: float) -> None:
        if low > high:
            raise InputError(f"uniform: low {low:g} > high {high:g}; give [low, high] with "
                             "low <= high")

    def _sample(self, rng, size):
        lo, hi = self.values["low"], self.values["high"]
        return lo + (hi - lo) * rng.random(size)


class LogNormal(Distribution):
    """Log-normal by its median: ``median exp(sigma z)`` (positive, right-skewed)."""

    kind = "lognormal"
    params = ("median", "sigma")

    def _check(self, *, median: float, sigma: float) -> None:
        if median <= 0:
            raise InputError(f"lognormal.median: must be > 0, got {median:g}")
        if sigma < 0:
            raise InputError(f"lognormal.sigma: must be >= 0, got {sigma:g}")

    def _sample(self, rng, size):
        return self.values["median"] * np.exp(self.values["sigma"] * rng.standard_normal(size))


class TruncNormal(Distribution):
    """Normal ``(mean, std)`` restricted to ``[low, high]``, by its inverse CDF."""

    kind = "truncnormal"
    params = ("mean", "std", "low", "high")

    def _check(self, *, mean: float, std: float, low: float, high: float) -> None:
        from scipy.special import ndtr

        if std <= 0:
            raise InputError(f"truncnormal.std: must be > 0, got {std:g}")
        if low > high:
            raise InputError(f"truncnormal: low {low:g} > high {high:g}; give [mean, std, "
                             "low, high] with low <= high")
        mass = ndtr((high - mean) / std) - ndtr((low - mean) / std)
        if not mass > 1e-12:
            raise InputError(f"truncnormal: [{low:g}, {high:g}] holds no probability of "
                             f"normal(mean={mean:g}, std={std:g}) (it lies beyond "
                             f"{min(abs(low - mean), abs(high - mean)) / std:.3g} std)")

    def _sample(self, rng, size):
        from scipy.special import ndtr, ndtri

        v = self.values
        a = ndtr((v["low"] - v["mean"]) / v["std"])
        b = ndtr((v["high"] - v["mean"]) / v["std"])
        x = v["mean"] + v["std"] * ndtri(a + (b - a) * rng.random(size))
        return np.clip(x, v["low"], v["high"])  # rounding of ndtri at the ends

#: distributions of a Monte-Carlo study (a spec's ``variations.draw``)
DISTRIBUTIONS = Registry("distribution", "hystctl.spec.distributions:Distribution")
DISTRIBUTIONS.add("normal", "hystctl.spec.distributions:Normal", "normal: [mean, std]")
DISTRIBUTIONS.add("uniform", "hystctl.spec.distributions:Uniform", "uniform: [low, high]")
DISTRIBUTIONS.add("lognormal", "hystctl.spec.distributions:LogNormal",
                  "lognormal: [median, sigma]: median exp(sigma z), positive")
DISTRIBUTIONS.add("truncnormal", "hystctl.spec.distributions:TruncNormal",
                  "truncnormal: [mean, std, low, high]: a normal restricted to [low, high]")
