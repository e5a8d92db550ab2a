"""Hammerstein model: a hysteresis model followed by linear dynamics.

.. math::

    w(k) = H[u](k), \\qquad A(q^{-1})\\, y(k) = B(q^{-1})\\, w(k)            (HM-1)

``H`` is any static (rate-independent or rate-dependent) hysteresis model of
:mod:`hystctl.models` (PI, MPIM, RDPI), ``w`` its output in the model's output units, and
``B/A`` a discrete transfer function in the backward shift ``q^{-1}`` at sample time ``Ts``
(:func:`scipy.signal.lfilter` convention: ``b = [b_0, b_1, ...]``, ``a = [1, a_1, ...]``),
*normalized to unit static gain* ``B(1) / A(1) = 1`` so that the static gain lives in ``H``
(the pair ``(c H, B / c)`` is otherwise the same model). ``b`` starts with ``nk`` zeros: the
input delay (1 for a sensor read before the command acts, as on the twins). ``kind: fir``
dynamics have ``a = [1]``.

The state is ``[H's state, the filter's state]`` (``lfilter``'s ``zi``, length
``max(len(a), len(b)) - 1``); the papers' zero initial state puts the filter at rest at
``w = 0``, the ``"input"`` convention at rest at ``w = H(u(0))`` (:func:`scipy.signal.lfilter_zi`).

Model file: the common keys derived; ``static`` and ``dynamics`` by hand (a nested model file,
and the fields ``b, a, dt, dynamics`` grouped under one key).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, derived_schema
from hystctl.signals.sampling import DT_REL_TOL, format_dts, same_dt

__all__ = ["HammersteinModel", "DYNAMICS_KINDS", "continuous_poles"]

#: the linear parts a Hammerstein model may have
DYNAMICS_KINDS = ("arx", "fir")


class DynamicsSchema(BaseModel):
    """``dynamics:`` of a Hammerstein model file."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["arx", "fir"]
    b: list[float] = Field(min_length=1)
    a: list[float] = Field(default_factory=lambda: [1.0], min_length=1)
    dt: float = Field(gt=0, description="sample time Ts [s]")


def continuous_poles(a, dt: float) -> np.ndarray:
    """Poles of ``1 / A(q^{-1})`` mapped to the s-plane, ``s = ln(z) / Ts`` [rad/s]."""
    z = np.roots(np.asarray(a, dtype=float)) if len(a) > 1 else np.zeros(0)
    return np.log(z.astype(complex)) / float(dt)


@dataclass
class HammersteinModel(HysteresisModel):
    """(HM-1): a static hysteresis model, then a discrete transfer function.

    Attributes
    ----------
    static : HysteresisModel
        ``H`` (PIModel, MPIM or RDPIModel), in the model's input and output units.
    b, a : ndarray
        ``B/A`` in ``q^{-1}`` (``a[0] = 1``), unit static gain.
    dt : float
        Sample time ``Ts`` in s (the dynamics are defined at it).
    dynamics : {"arx", "fir"}
    """

    kind: ClassVar[str] = "hammerstein"

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    static: HysteresisModel | None = None
    b: np.ndarray = field(default_factory=lambda: np.ones(1))
    a: np.ndarray = field(default_factory=lambda: np.ones(1))
    dt: float = 1e-3
    dynamics: str = "arx"

    def __post_init__(self) -> None:
        if not isinstance(self.static, HysteresisModel) or isinstance(self.static,
                                                                     HammersteinModel):
            raise InputError("hammerstein.static: expected a hysteresis model (pi, mpim, rdpi)")
        if getattr(self.static, "n_inputs", 1) != 1:
            raise InputError("hammerstein.static: a model of one input is needed")
        self.thresholds = np.array(self.static.thresholds)
        self.weights = np.array(self.static.weights)
        self.b = np.atleast_1d(np.asarray(self.b, dtype=float))
        self.a = np.atleast_1d(np.asarray(self.a, dtype=float))
        if self.dynamics not in DYNAMICS_KINDS:
            raise InputError(f"hammerstein.dynamics.kind: {self.dynamics!r}; valid: "
                             f"{', '.join(DYNAMICS_KINDS)}")
        if not (np.all(np.isfinite(self.b)) and np.all(np.isfinite(self.a))):
            raise InputError("hammerstein.dynamics: b and a must be finite numbers")
        if self.a[0] != 1.0:
            raise InputError(f"hammerstein.dynamics.a: a[0] must be 1, got {self.a[0]:g}")
        if self.dynamics == "fir" and self.a.size != 1:
            raise InputError("hammerstein.dynamics: fir dynamics have a = [1]")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"hammerstein.dynamics.dt: must be > 0 s, got {self.dt!r}")
        if self.a.size > 1 and np.max(np.abs(np.roots(self.a))) >= 1.0:
            raise InputError("hammerstein.dynamics.a: the dynamics are unstable (a pole on or "
                             "outside the unit circle)")
        super().__post_init__()

    @property
    def needs_dt(self) -> bool:  # type: ignore[override]
        """A rate-dependent static part needs the sample time."""
        return self.static.needs_dt

    @property
    def n_filter_states(self) -> int:
        """Length of the filter's state ``zi``."""
        return max(self.a.size, self.b.size) - 1

    def static_gain(self) -> float:
        """``B(1) / A(1)`` (1 for an identified model)."""
        return float(self.b.sum() / self.a.sum())

    def poles(self) -> np.ndarray:
        """Continuous-time poles of the dynamics [rad/s] (:func:`continuous_poles`)."""
        return continuous_poles(self.a, self.dt)

    def _initial_state(self, u0: float, convention) -> np.ndarray:
        s = self.static.initial_state(u0, convention)
        zi = np.zeros(self.n_filter_states)
        if convention == "input" and zi.size:
            from scipy.signal import lfilter_zi

            w0, _ = self.static.predict(np.array([u0]), dt=self.dt, state=s)
            zi = lfilter_zi(*self._ba()) * float(w0[0])
        return np.concatenate([s, zi])

    def _ba(self) -> tuple[np.ndarray, np.ndarray]:
        n = max(self.a.size, self.b.size)
        return np.pad(self.b, (0, n - self.b.size)), np.pad(self.a, (0, n - self.a.size))

    def _predict(self, u, dt, state):
        from scipy.signal import lfilter

        if dt is not None and not same_dt(dt, self.dt):
            a, b = format_dts(self.dt, dt)
            raise InputError(f"hammerstein.predict: the dynamics were identified at Ts = "
                             f"{a} s; the data's sample time is {b} s (they must agree to a "
                             f"relative {DT_REL_TOL:g})")
        m = state.size - self.n_filter_states
        w, s = self.static.predict(u, dt=self.dt, state=state[:m])
        b, a = self._ba()
        if self.n_filter_states:
            y, zf = lfilter(b, a, w, zi=state[m:])
        else:
            y, zf = b[0] * w, np.zeros(0)
        return y, np.concatenate([s, zf])

    def _params(self) -> dict[str, Any]:
        """``static: {...}, dynamics: {kind, b, a, dt}``."""
        return {"static": self.static.to_dict(),
                "dynamics": {"kind": self.dynamics, "b": [float(x) for x in self.b],
                             "a": [float(x) for x in self.a], "dt": float(self.dt)}}

    @classmethod
    def from_schema(cls, spec, build):
        """The static model file under ``static:``, the dynamics under ``dynamics:``."""
        d = spec.dynamics
        return cls(**cls._common(spec), static=build("static"), b=d.b, a=d.a, dt=d.dt,
                   dynamics=d.kind)


#: model file of kind ``hammerstein``: ``static`` (a model file) and ``dynamics``, with the
#: common keys derived
HammersteinModel.Schema = derived_schema(
    HammersteinModel, {"static": (dict[str, Any], ...), "dynamics": (DynamicsSchema, ...)})
