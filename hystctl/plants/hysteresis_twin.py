"""A simulated actuator whose physics is one rate-independent hysteresis model (kind
``hysteresis_twin``).

Signal chain per sample ``k`` (``Ts`` = ``dt``; the model is rate independent, so ``Ts`` only
sets the time axis)::

    U(k)  = clip(u(k), u_min, u_max)                    the amplifier's range, input units
    h(k)  = H[U](k)                                     the model (forward direction), with
                                                        its state (plays, hysterons, w)
    y(k)  = h(k-1) + sigma y_span n(k)                  measured before u(k) acts, white
                                                        sensor noise n ~ N(0, 1)

``H`` is a forward model of kind ``gpi`` (:mod:`hystctl.models.gpi`), ``preisach``
(:mod:`hystctl.models.preisach`), ``bouc_wen`` (:mod:`hystctl.models.bouc_wen`) or ``pi``:
the twin a family comparison (``hystctl compare``) is tested on, and a plant for specs whose
feedforward comes from one of these families. The one-sample delay keeps the loop causal (no
feed-through), as the DEA twin without its mode. ``y_span`` is the model's output range over
a rising ramp from ``u_min`` to ``u_max`` from rest, so ``noise_std`` is a fraction of the
stroke. There is no normalization: references are in the output's units and the controller's
model maps the plant's physical units.

The model is any family that hands out its compiled maps (:meth:`~hystctl.models.base.
HysteresisModel.compiled`): the compiled update is one template
(:mod:`hystctl.plants.hysteresis_twin_step`) specialised to the family's step, what every loop
runs; the plain-Python :meth:`HysteresisTwin.update` runs the same step one sample at a time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.loop.compiled import CompiledPlant
from hystctl.models import Signal
from hystctl.models.base import HysteresisModel
from hystctl.models.specialise import specialise
from hystctl.plants import hysteresis_twin_step
from hystctl.plants.base import Plant, check_dt

__all__ = ["HysteresisTwin", "twin_output"]


@njit(inline="always", cache=True)
def twin_output(state, params, noise, k, y):
    """``y[0] = h(k-1) + sigma_abs noise[k, 0]``; ``params[2]`` is ``sigma y_span``."""
    y[0] = state[0] + params[2] * noise[k, 0]


@dataclass
class HysteresisTwin(Plant):
    """A hysteresis model as a plant: amplifier range, the model, one-sample delay, noise.

    Attributes
    ----------
    model : HysteresisModel
        The physics, forward direction (input units -> output units): any kind with compiled
        maps (gpi, preisach, bouc_wen, pi, ...).
    u_min, u_max : float, optional
        The input's range (input units); default the model's ``input_range`` (a Preisach
        grid, a fitted GPI model's training range).
    noise_std : float
        Sensor noise as a fraction of the output's span (``0.001`` = 0.1 %).
    """

    kind: ClassVar[str] = "hysteresis_twin"
    inputs: ClassVar[tuple[Signal, ...]] = (Signal("u", "V"),)
    outputs: ClassVar[tuple[Signal, ...]] = (Signal("y", "um"),)
    n_noise: ClassVar[int] = 1

    model: Any = None
    u_min: float | None = None
    u_max: float | None = None
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        m = self.model
        if not isinstance(m, HysteresisModel):
            raise InputError("hysteresis_twin.model: expected a hysteresis model, got "
                             f"{getattr(m, 'kind', type(m).__name__)!r}")
        try:
            self._maps = m.compiled()
        except InputError:
            raise InputError(f"hysteresis_twin.model: a {m.kind} model has no compiled "
                             "per-sample map, so it cannot be the twin's physics") from None
        if m.direction != "forward":
            raise InputError("hysteresis_twin.model: the physics must be a forward model "
                             "(input -> output); this one has direction inverse")
        rng = getattr(m, "input_range", None)
        lo = self.u_min if self.u_min is not None else (rng[0] if rng else None)
        hi = self.u_max if self.u_max is not None else (rng[1] if rng else None)
        if lo is None or hi is None:
            raise InputError(f"hysteresis_twin.u_min/u_max: required for a {m.kind} model (it has "
                             "no input_range)")
        try:
            lo, hi = float(lo), float(hi)
        except (TypeError, ValueError):
            raise InputError(f"hysteresis_twin.u_min/u_max: expected numbers, got {lo!r}, {hi!r}"
                             ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"hysteresis_twin: need finite u_min < u_max, got {lo}, {hi}")
        self.u_min, self.u_max = lo, hi
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise InputError(f"hysteresis_twin.noise_std: must be >= 0, got {self.noise_std}")
        self.noise_std = float(self.noise_std)
        ramp = np.linspace(lo, hi, 401)
        y = m.predict(ramp, state=m.initial_state(lo, "zero"))[0]
        self._span = float(np.ptp(y)) or 1.0

    # -- Plant interface -------------------------------------------------------------------
    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{"u": (u_min, u_max)}``."""
        return {"u": (self.u_min, self.u_max)}

    def rest_input(self) -> np.ndarray:
        """At rest at ``u_min``."""
        return np.array([self.u_min])

    @property
    def y_span(self) -> float:
        """The output's span over a rising ramp ``u_min -> u_max`` from rest (output units)."""
        return self._span

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters."""
        return {"kind": self.kind, "model": self.model.to_dict(), "u_min": self.u_min,
                "u_max": self.u_max, "noise_std": self.noise_std}

    def _model_state(self) -> np.ndarray:
        return self._maps.state(self.model.initial_state(0.0, "zero"))

    def initial_state(self) -> np.ndarray:
        """At rest: the model from its ``"zero"`` state after one sample at ``u_min``.

        Layout ``[h, the model's compiled state...]`` (its state, then the maps' scratch).
        """
        return self.update(np.array([self.u_min]), np.concatenate([[0.0], self._model_state()]),
                           1.0)

    def output(self, state, noise) -> np.ndarray:
        """``y = h + sigma y_span n`` (plain Python)."""
        return np.array([float(state[0]) + self.noise_std * self._span * float(noise[0])])

    def update(self, u, state, dt) -> np.ndarray:
        """Clip and advance the model one sample (its compiled step, called from Python)."""
        uc = min(max(float(u[0]), self.u_min), self.u_max)
        new = np.array(state, dtype=float)
        new[0] = self._maps.step(uc, new[1:], self._maps.params)
        return new

    def compiled(self, dt: float) -> CompiledPlant:
        """:func:`twin_output` and the twin's update specialised to the model's step."""
        check_dt(dt)
        made = specialise(hysteresis_twin_step, prefix="hysteresis_twin",
                          model_step=self._maps.step)
        params = (self.u_min, self.u_max, self.noise_std * self._span, self._maps.params)
        return CompiledPlant(twin_output, made.twin_update, params)
