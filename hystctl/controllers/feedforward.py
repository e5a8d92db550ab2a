"""Kind ``feedforward``: direct inverse hysteresis compensation (DIHC, DEA Fig. 9)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from hystctl.controllers.families import family_feedforward
from hystctl.controllers.params import spec_model
from hystctl.controllers.two_level import FF_EVAL, FF_INVERT, FF_NONE, TwoLevel
from hystctl.errors import InputError, NotInvertibleError
from hystctl.inverse.kernels import solve_step
from hystctl.loop.compiled import CompiledController
from hystctl.models import MPIM, PIModel

__all__ = ["Feedforward", "FeedforwardSpec", "feedforward_arrays"]


def feedforward_arrays(model) -> tuple:
    """How the loop applies ``model`` as feedforward: ``(mode, r, a, g1, g2, g3, one_sided,
    in_bias, forward_model)``.

    * an inverse-direction MPIM or PI model (normalized displacement -> normalized voltage,
      as the DEA paper identifies it) is *evaluated* on the reference (DIHC);
    * a forward-direction MPIM or PI model (voltage -> displacement) is *inverted* sample by
      sample with the exact solve :func:`hystctl.inverse.kernels.solve_step`;
    * a ``kind: inverse`` model (:class:`hystctl.inverse.InverseModel`, the inverse of the
      model ``of``) is applied through ``of``: inverted when ``of`` is a forward model, evaluated
      when ``of`` is itself inverse-direction (the feedforward always maps displacement ->
      voltage).
    """
    if getattr(model, "kind", None) == "inverse" and hasattr(model, "of"):
        model = model.of
        direction = "inverse" if getattr(model, "direction", None) == "inverse" else "forward"
    else:
        direction = getattr(model, "direction", None)
    if isinstance(model, MPIM):
        g1, g2, g3 = (float(x) for x in model.poly)
        one_sided, in_bias = True, 0.0
    elif isinstance(model, PIModel):
        g1, g2, g3 = 0.0, 0.0, float(model.bias)
        one_sided, in_bias = False, float(model.input_bias)
    else:
        raise InputError(
            "feedforward.model: the compiled loop supports models of kind 'mpim' and 'pi' "
            f"(or 'inverse' wrapping one), got {getattr(model, 'kind', type(model).__name__)!r}"
        )
    if direction == "forward":
        _check_invertible(model)
    mode = FF_EVAL if direction == "inverse" else FF_INVERT
    r = np.ascontiguousarray(model.thresholds, dtype=float)
    a = np.ascontiguousarray(model.weights, dtype=float)
    return mode, r, a, g1, g2, g3, one_sided, in_bias, model


def _check_invertible(model) -> None:
    if isinstance(model, MPIM):
        slope = model.min_slope(-0.2, 1.2)
        if slope <= 0:
            raise NotInvertibleError(
                "feedforward.model: the forward MPIM is not increasing on the normalized range "
                f"[-0.2, 1.2] for every history (smallest slope {slope:.4g}); it has no unique "
                "inverse"
            )
    else:
        cw = model.cumulative_weights()
        bad = np.flatnonzero(cw <= 0)
        if bad.size:
            raise NotInvertibleError(
                f"feedforward.model: the PI model's cumulative weight sum is <= 0 at operator "
                f"{int(bad[0]) + 1} ({cw[bad[0]]:.4g}); it has no inverse (piezo eq. 18)"
            )


@dataclass
class Feedforward(TwoLevel):
    """DIHC: the identified hysteresis model applied to the normalized reference.

    ``v = FF(r_n)``, ``u = clip(u_zero + u_span v)`` in kV. With the DEA paper's inverse-
    direction MPIM (DEA eq. 4, identified displacement -> voltage) ``FF`` is the model itself;
    with a forward model it is that model's exact inverse. Operator states start at 0
    (DEA eq. 3).

    Parameters
    ----------
    model : MPIM, PIModel, GPIModel, PreisachModel or BoucWenModel
        In the normalized units of :attr:`normalization` (or an ``inverse`` wrapping one).
        The families of :mod:`hystctl.controllers.families` run their own compiled step.
    """

    kind: ClassVar[str] = "feedforward"
    #: the spec's ``model:`` is this controller's
    uses_model: ClassVar[bool] = True
    #: ``_ff_step`` (Python) and ``_ff_params`` (the inherited compiled step's parameters)
    #: implement the same feedforward
    compiled_matches_python: ClassVar[bool] = True

    model: Any = None

    def _setup(self) -> None:
        if self.model is None:
            raise InputError(f"{self.kind}: a model is required (the identified MPIM)")
        self._family = family_feedforward(self.model)
        if self._family is not None:
            self._mode = FF_NONE
            self._r = self._a = np.zeros(0)
            self._g1 = self._g2 = self._g3 = self._in_bias = 0.0
            self._one_sided, self._fwd = True, self._family.model
            return
        (
            self._mode,
            self._r,
            self._a,
            self._g1,
            self._g2,
            self._g3,
            self._one_sided,
            self._in_bias,
            self._fwd,
        ) = feedforward_arrays(self.model)

    def _ff_n_states(self) -> int:
        if self._family is not None:
            return self._family.n_states
        return int(self._r.size)

    def initial_state(self) -> np.ndarray:
        """``[I, v_ff_prev, model state]`` at rest (a family's model at its ``"zero"``
        state)."""
        if self._family is not None:
            return np.concatenate([np.zeros(2), self._family.initial_state()])
        return super().initial_state()

    def compiled(self, plant, dt: float) -> CompiledController:
        """The two-level step, or a family's own (:mod:`hystctl.controllers.families`)."""
        if self._family is None:
            return super().compiled(plant, dt)
        self.bind(dt)
        self.bind_plant(plant)
        y_index = plant.output_names.index(self.references[0])
        return CompiledController(self._family.step,
                                  (self.loop_params(y_index), *self._family.params),
                                  reads_outputs=bool(self.use_pi))

    def _ff_params(self) -> tuple:
        return (
            self._mode,
            self._r,
            self._a,
            self._g1,
            self._g2,
            self._g3,
            self._one_sided,
            self._in_bias,
        )

    def _ff_step(self, r_n: float, state: np.ndarray) -> float:
        sf = state[2:]
        if self._family is not None:
            v, sf[:] = self._family.python_step(r_n, sf)
            if self._family.mode == FF_INVERT:
                state[1] = v
            return v
        if self._mode == FF_EVAL:
            # the model's own (compiled) forward map, one sample, explicit state
            v, sf[:] = self._fwd.predict(np.array([r_n]), state=sf.copy())
            return float(v[0])
        x = solve_step(
            r_n, state[1], self._r, self._a, self._g1, self._g2, self._g3, sf,
            self._one_sided, 1.0,
        )
        state[1] = x
        return x + self._in_bias

    def _params(self) -> dict[str, Any]:
        return {"model": self.model.to_dict()}


Feedforward.Spec = FeedforwardSpec = spec_model(Feedforward, "FeedforwardSpec")
