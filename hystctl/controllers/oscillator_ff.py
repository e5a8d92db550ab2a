"""Kind ``oscillator_ff``: the per-sample inverse of a Bouc–Wen oscillator as feedforward.

The model (:mod:`hystctl.models.bouc_wen_oscillator`, either form) is inverted sample by
sample (:func:`hystctl.inverse.bouc_wen_oscillator.osc_inverse_step`, eq. F2): the held input
``u_ff(k)`` is the one that puts the model's displacement at ``t_{k+1}`` on the reference
``r(k + 1)``, handed one sample ahead (``preview = 1``, :mod:`hystctl.controllers.base`), and
the model's state advances with it. The feedforward is open loop (the model's state never
sees the measurement); PI feedback ``kp + ki/s`` on the error may be added on top, in the
two-level structure of :mod:`hystctl.controllers.two_level` (normalized units where the plant
has them, conditional integration against windup, the total command clipped to the limits)::

    r_n(k+1) = (r(k+1) - y_zero) / y_range
    v_ff(k)  = clip(u : X(s(k), u) = r_n(k+1), v_min, v_max)      eq. F2, s(k+1) = its state
    v(k)     = v_ff(k) + kp e_n(k) + I(k),   e_n(k) = r_n(k) - y_n(k)
    u(k)     = clip(u_zero + u_span v(k), u_min, u_max)

``r_n(k)`` for the feedback is the previewed reference of the sample before, kept in the state
(the first sample, which has none, uses ``r_n(1)``). The model is in the units the plant's
normalization gives (the DEA twin's normalized voltage and displacement) or, without one, in
the plant's own (the piezo twin's V and um); the loop's slew limit and range apply to the total
command after the step, as for every controller. The feedforward's own clip to the limits keeps
its model on the inputs it can command; a slew limit that cuts the command further is not seen
by the model.

Controller state: ``[I, r_n(k), x, x', z or h, u_ff(k-1)]`` (the integral, the reference of
this sample, the model's state). :func:`oscillator_ff_step` is the compiled step;
:meth:`OscillatorFF.step` the same sample in plain Python (the model's steps by
``osc_simulate_py``), tested against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numba import njit

from hystctl.controllers.params import param, spec_model
from hystctl.controllers.pi import check_gains
from hystctl.controllers.two_level import ControllerParams, TwoLevel, reference_n, two_level_tail
from hystctl.errors import InputError, NotInvertibleError, SpecError
from hystctl.inverse.bouc_wen_oscillator import input_slope, osc_inverse_step, osc_inverse_step_py
from hystctl.loop.compiled import CompiledController
from hystctl.models.bouc_wen_oscillator import FORM_CODE, BoucWenOscillator

__all__ = ["OscillatorFF", "OscillatorFFSpec", "OscParams", "OscFFParams", "oscillator_ff_step"]


class OscParams(NamedTuple):
    """The model's part of :class:`OscFFParams` (eq. F2, model units)."""

    form: int  # 0 benchmark, 1 piezo
    p: np.ndarray  # BoucWenOscillator.params()
    substeps: int
    dt: float  # s
    slope: float  # dX/du at rest, the first secant step
    v_lo: float  # the feedforward's limits in model input units
    v_hi: float


class OscFFParams(NamedTuple):
    """The parameters of :func:`oscillator_ff_step`: ``p.ctl`` the two-level structure
    (:class:`~hystctl.controllers.two_level.ControllerParams`: PI, limits, units), ``p.osc``
    the model."""

    ctl: ControllerParams
    osc: OscParams


@njit(inline="always", cache=True)
def oscillator_ff_step(ref, k, y, state, p, out):
    """Compiled step (module docstring); ``ref[k, 0]`` is ``r(k + 1)`` (``preview = 1``)."""
    o = p.osc
    r_next = reference_n(ref, k, p.ctl)
    v_ff = osc_inverse_step(o.form, o.p, state[2:6], r_next, o.v_lo, o.v_hi, o.substeps, o.dt,
                            o.slope)
    r_now = state[1] if state[1] == state[1] else r_next
    state[1] = r_next
    two_level_tail(r_now, v_ff, y, state, p.ctl, out)


@dataclass
class OscillatorFF(TwoLevel):
    """Inverse Bouc–Wen oscillator feedforward (eq. F2), optionally with PI feedback.

    Parameters
    ----------
    model : BoucWenOscillator
        Either form, forward (input -> displacement), in the plant's (normalized) units.
    kp, ki : float
        PI gains on top (normalized voltage per normalized error; ``ki`` in 1/s); 0 and 0
        for the feedforward alone.
    """

    kind: ClassVar[str] = "oscillator_ff"
    #: the command of sample k shows in the displacement at k + 1: aim it at r(k + 1)
    preview: ClassVar[int] = 1
    uses_model: ClassVar[bool] = True

    model: Any = None
    kp: float = param(0.0, ge=0, description="PI feedback on top (0: feedforward only)")
    ki: float = param(0.0, ge=0, description="integral gain [1/s]")

    def _setup(self) -> None:
        m = self.model
        if not isinstance(m, BoucWenOscillator):
            got = getattr(m, "kind", type(m).__name__) if m is not None else "none"
            raise InputError(f"{self.kind}.model: needs a model of kind bouc_wen_oscillator "
                             f"(hystctl identify --model bouc_wen_oscillator), got {got!r}")
        try:
            m.check_inverse()
        except NotInvertibleError as exc:
            raise NotInvertibleError(f"{self.kind}.model: {exc.message}") from None
        check_gains(self)
        self.use_pi = self.kp > 0.0 or self.ki > 0.0

    @classmethod
    def check_model(cls, model, *, where: str) -> bool:
        """The spec's model must be a Bouc–Wen oscillator with an inverse (no static reach
        check: the dynamic inverse's reach depends on the reference's speed; a command beyond
        the limits is clipped, and the model follows the clipped one)."""
        if not isinstance(model, BoucWenOscillator):
            raise SpecError(f"{where}: model: controller {cls.kind} needs a model of kind "
                            f"bouc_wen_oscillator, got {getattr(model, 'kind', '?')!r}")
        try:
            model.check_inverse()
        except NotInvertibleError as exc:
            raise SpecError(f"{where}: model: {exc.message}") from None
        return True

    def initial_state(self) -> np.ndarray:
        """``[I, r_n, x, x', z, u_prev]``: no integral, no reference yet (NaN), the model at
        rest with no input."""
        return np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])

    # -- parameters ----------------------------------------------------------------------
    def osc_params(self, dt: float) -> OscParams:
        """The model's part of the step's parameters at ``dt`` (limits bound first)."""
        m = self.model
        v_lo, v_hi = self.v_limits
        return OscParams(int(FORM_CODE[m.form]), np.ascontiguousarray(m.params()),
                         int(m.substeps), float(dt), input_slope(m, dt), float(v_lo),
                         float(v_hi))

    def compiled(self, plant, dt: float) -> CompiledController:
        """:func:`oscillator_ff_step` with this controller's parameters."""
        self.bind(dt)
        self.bind_plant(plant)
        y_index = plant.output_names.index(self.references[0])
        return CompiledController(oscillator_ff_step,
                                  OscFFParams(self.loop_params(y_index), self.osc_params(dt)),
                                  reads_outputs=bool(self.use_pi))

    # -- the plain Python step -----------------------------------------------------------
    def step(self, r, y, state):
        """One sample in plain Python (module docstring; :func:`oscillator_ff_step`).

        Parameters
        ----------
        r : float
            ``r(k + 1)`` in the plant's output units (the loops hand it one sample ahead).
        y : float or array_like
            The measured output(s) at ``k`` (the first is the tracked one).
        state : ndarray, shape (6,)
            :meth:`initial_state`'s layout (not modified).

        Returns
        -------
        u : float
            The command in the plant's input units, inside :attr:`limits`.
        state : ndarray, shape (6,)
        """
        if self.limits is None or self.dt is None:
            raise InputError(f"{self.kind}: no limits or sample time: build it with "
                             "limits=(lo, hi) and dt=..., or run it in a loop, which binds them")
        s = np.array(state, dtype=float)
        if s.shape != (6,):
            raise InputError(f"{self.kind}: controller state has shape {s.shape}, expected (6,)")
        nz = self.normalization
        o = getattr(self, "_osc", None)
        if o is None or o.dt != self.dt or (o.v_lo, o.v_hi) != self.v_limits:
            o = self._osc = self.osc_params(self.dt)
        r_next = (float(np.ravel(r)[0]) - nz.y_zero) / nz.y_range
        v_ff, s[2:6] = osc_inverse_step_py(o.form, o.p, s[2:6], r_next, o.v_lo, o.v_hi,
                                           o.substeps, o.dt, o.slope)
        r_now = r_next if math.isnan(s[1]) else float(s[1])
        s[1] = r_next
        v = v_ff
        if self.use_pi:
            y_n = (float(np.ravel(y)[0]) - nz.y_zero) * (1.0 / nz.y_range)  # two_level_tail's
            e = r_now - y_n
            integral = s[0] + self.ki * self.dt * e
            vt = v + self.kp * e + integral
            vmin, vmax = self.v_limits
            if (vt > vmax and e > 0.0) or (vt < vmin and e < 0.0):
                integral = s[0]  # conditional integration (two_level_tail)
                vt = v + self.kp * e + integral
            s[0] = integral
            v = vt
        return min(max(nz.u_zero + nz.u_span * v, self.limits[0]), self.limits[1]), s

    def _params(self) -> dict[str, Any]:
        return {"model": self.model.to_dict(), "kp": self.kp, "ki": self.ki}


OscillatorFF.Spec = OscillatorFFSpec = spec_model(OscillatorFF, "OscillatorFFSpec")
