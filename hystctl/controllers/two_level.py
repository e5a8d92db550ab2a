"""The DEA paper's two-level structure, shared by the kinds none, feedforward, pi, combined.

Every controller of the DEA paper is a special case of (normalized units, DEA Fig. 11)::

    r_n = (r - y_zero) / y_range,   y_n = (y - y_zero) y_scale         r, y in mm
    v   = lin_gain r_n + lin_offset            linear map          (kind "none")
        + FF(r_n)                              DIHC feedforward    ("feedforward", "combined")
        + kp e_n + I,  e_n = r_n - y_n         PI feedback, eq. 8  ("pi", "combined")
    u   = clip(u_zero + u_span v, u_min, u_max)                     u in kV

``y_scale = 1 / y_range``: the measurement, on the loop's path (``y(k)`` -> ``u(k)`` -> the
plant -> ``y(k+1)``), is normalized by a product instead of a division (a division's latency
is several products'); it differs from the quotient by at most one unit in the last place,
and the plain-Python step, the compiled step and the generated C all take the product. The
reference, off that path, keeps the quotient.

:class:`TwoLevel` runs one sample at a time in plain Python (``step(r, y, state) -> (u,
state)``, the independent reference); :func:`two_level_step` is the same structure compiled,
the step the loops run (:mod:`hystctl.loop`), with the parameters of :meth:`TwoLevel.compiled`.

PI discretization and anti-windup
---------------------------------
``I`` is the backward-Euler integral of ``ki e_n`` at ``Ts = dt``:
``I(k) = I(k-1) + ki Ts e_n(k)`` and ``v(k) = ... + kp e_n(k) + I(k)`` (the integral includes the
current error, so the discrete PI is ``kp + ki Ts z / (z - 1)``). Windup at the actuator limits
is prevented by *conditional integration* (clamping): when the unclipped ``v`` with the updated
integral lies beyond a limit and the error pushes further beyond it, the integral keeps its
previous value. The integral therefore never grows while the actuator is saturated in the
direction of the error, and the loop leaves saturation as soon as the error changes sign.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from hystctl.controllers.base import Controller
from hystctl.errors import InputError
from hystctl.inverse.kernels import solve_step
from hystctl.loop.compiled import CompiledController
from hystctl.operators import op_step
from hystctl.units import IDENTITY, Normalization

__all__ = ["TwoLevel", "ControllerParams", "FFParams", "PIParams", "two_level_step",
           "two_level_tail", "reference_n", "FF_NONE", "FF_EVAL", "FF_INVERT"]

#: feedforward modes of the compiled loop: none, evaluate an inverse-direction model (DIHC),
#: invert a forward model sample by sample
FF_NONE, FF_EVAL, FF_INVERT = 0, 1, 2


class FFParams(NamedTuple):
    """The feedforward ``FF`` of the structure (normalized units)."""

    mode: int  # FF_NONE, FF_EVAL or FF_INVERT
    r: np.ndarray  # operator thresholds
    a: np.ndarray  # operator weights
    g1: float  # the MPIM's polynomial g1 x^3 + g2 x + g3 (a PI model: g3 is its bias)
    g2: float
    g3: float
    one_sided: bool  # the MPIM's one-sided play operators (a PI model's are two-sided)
    in_bias: float  # a PI model's input bias


class PIParams(NamedTuple):
    """The PI feedback ``kp + ki/s`` (DEA eq. 8), backward Euler at ``dt``."""

    on: bool
    kp: float  # normalized voltage per normalized error
    ki: float  # 1/s
    dt: float  # s


class ControllerParams(NamedTuple):
    """The parameters of :func:`two_level_step`, nested by part: ``p.ff.r``, ``p.pi.kp``,
    ``p.y_zero``."""

    ff: FFParams
    lin_gain: float
    lin_offset: float
    pi: PIParams
    u_min: float  # kV
    u_max: float  # kV
    u_zero: float  # kV
    u_span: float  # kV
    y_zero: float  # mm
    y_range: float  # mm
    y_scale: float  # 1 / y_range, 1/mm (the measurement's normalization, a product)
    y_index: int  # the measured output among the plant's outputs

    def flat(self) -> dict:
        """Every parameter by one flat name (``ff_mode``, ``use_pi``, ``kp``, ...): the
        names the generated C step (:mod:`hystctl.codegen`) spells."""
        ff, pi = self.ff, self.pi
        return {"ff_mode": ff.mode, "ff_r": ff.r, "ff_a": ff.a, "ff_g1": ff.g1, "ff_g2": ff.g2,
                "ff_g3": ff.g3, "ff_one_sided": ff.one_sided, "ff_in_bias": ff.in_bias,
                "lin_gain": self.lin_gain, "lin_offset": self.lin_offset, "use_pi": pi.on,
                "kp": pi.kp, "ki": pi.ki, "dt": pi.dt, "u_min": self.u_min,
                "u_max": self.u_max, "u_zero": self.u_zero, "u_span": self.u_span,
                "y_zero": self.y_zero, "y_range": self.y_range, "y_scale": self.y_scale,
                "y_index": self.y_index}


@njit(inline="always", cache=True)
def reference_n(ref, k, p):
    """The normalized reference ``r_n = (r(k) - y_zero) / y_range`` of the structure."""
    return (ref[k, 0] - p.y_zero) / p.y_range


@njit(inline="always", cache=True)
def two_level_tail(r_n, ff, y, state, p, out):
    """The structure after the feedforward: linear map, PI with anti-windup, clip to the limits.

    ``ff`` is the feedforward's normalized voltage; ``state[0]`` (the integral) is updated in
    place and ``out[0]`` is the command in kV. ``p`` is a :class:`ControllerParams`. Shared
    by :func:`two_level_step` and the family steps of :mod:`hystctl.controllers.families`.
    """
    v = p.lin_gain * r_n + p.lin_offset + ff
    pi = p.pi
    if pi.on:
        # one output: index it by the constant (a loop keeps a constant-indexed y in a
        # register, hystctl.loop.local)
        ym = y[0] if y.shape[0] == 1 else y[p.y_index]
        e = r_n - (ym - p.y_zero) * p.y_scale
        integral = state[0]
        i_new = integral + pi.ki * pi.dt * e
        vt = v + pi.kp * e + i_new
        vmin = (p.u_min - p.u_zero) / p.u_span
        vmax = (p.u_max - p.u_zero) / p.u_span
        if (vt > vmax and e > 0.0) or (vt < vmin and e < 0.0):
            # conditional integration: hold the integral against a saturated actuator
            i_new = integral
            vt = v + pi.kp * e + i_new
        state[0] = i_new
        v = vt
    out[0] = min(max(p.u_zero + p.u_span * v, p.u_min), p.u_max)


@njit(inline="always", cache=True)
def two_level_step(ref, k, y, state, p, out):
    """Compiled step of the structure (module docstring); ``p`` is a :class:`ControllerParams`.

    ``state = [I, v_ff_prev, s_1..s_m]`` (integral, last feedforward solution, operator states
    of the feedforward model), updated in place; ``out[0]`` is the command in kV.
    """
    r_n = reference_n(ref, k, p)
    v_ff = 0.0
    sf = state[2:]
    f = p.ff
    if f.mode == 1:
        # DIHC: evaluate an inverse-direction model on the reference
        xf = r_n - f.in_bias
        acc = 0.0
        for j in range(f.r.shape[0]):
            sj = op_step(xf, f.r[j], sf[j], f.one_sided)
            sf[j] = sj
            acc += f.a[j] * sj
        v_ff = f.g1 * xf * xf * xf + f.g2 * xf + f.g3 + acc
    elif f.mode == 2:
        # invert a forward model sample by sample (exact)
        x = solve_step(r_n, state[1], f.r, f.a, f.g1, f.g2, f.g3, sf, f.one_sided, 1.0)
        state[1] = x
        v_ff = x + f.in_bias
    two_level_tail(r_n, v_ff, y, state, p, out)


@dataclass
class TwoLevel(Controller):
    """Base of the ``none``, ``feedforward``, ``pi`` and ``combined`` controllers.

    Parameters are set by the subclasses; this class implements the per-sample step of the
    module's two-level structure in plain Python (the independent reference the compiled step
    :func:`two_level_step` is tested against).

    Attributes
    ----------
    dt : float or None
        Sample time ``Ts`` in s (the PI integrator's step); bound by the loop when None.
    limits : tuple of float or None
        ``(u_min, u_max)`` in the command's units (kV for the DEA twin); the command never
        leaves them. ``None``: the plant's range of the command, taken when the controller
        is bound to the plant (:meth:`bind_plant`, :meth:`compiled`).
    normalization : Normalization
        kV/mm <-> normalized units; must be the one the feedforward model was identified in
        (the builder passes the plant's). Default: none (physical units).
    """

    limits: tuple[float, float] | None = None
    normalization: Normalization = field(default_factory=lambda: IDENTITY)

    # the structure's parameters (subclasses fix them)
    lin_gain: float = 0.0
    lin_offset: float = 0.0
    kp: float = 0.0
    ki: float = 0.0
    use_pi: bool = False

    def __post_init__(self) -> None:
        if self.dt is not None:
            from hystctl.signals.sampling import check_dt

            self.dt = check_dt(self.dt)
        if self.limits is not None:
            self.limits = self._checked_limits(self.limits)
        if not isinstance(self.normalization, Normalization):
            raise InputError(f"{self.kind}.normalization: expected a Normalization")
        for name in ("lin_gain", "lin_offset", "kp", "ki"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise InputError(f"{self.kind}.{name}: expected a finite number, got {v!r}")
            setattr(self, name, float(v))
        self._setup()

    def _checked_limits(self, limits) -> tuple[float, float]:
        try:
            lo, hi = (float(x) for x in limits)
        except (TypeError, ValueError):
            raise InputError(
                f"{self.kind}.limits: expected (u_min, u_max), got {limits!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"{self.kind}.limits: need finite u_min < u_max, got {lo}, {hi}")
        return (lo, hi)

    def bind_plant(self, plant) -> None:
        """Take the plant's range of the command as :attr:`limits` when none were given."""
        if self.limits is None:
            self.limits = self._checked_limits(plant.input_limits[self.commands[0]])

    # -- hooks ---------------------------------------------------------------------------
    def _setup(self) -> None:
        """Check and prepare the kind's own parameters (override)."""

    def _ff_n_states(self) -> int:
        return 0

    def _ff_params(self) -> tuple:
        """``(mode, r, a, g1, g2, g3, one_sided, in_bias)`` of the feedforward (override)."""
        return (FF_NONE, np.zeros(0), np.zeros(0), 0.0, 0.0, 0.0, True, 0.0)

    def _ff_step(self, r_n: float, state: np.ndarray) -> float:
        """Feedforward output for one sample; advances ``state[1:]`` in place (override).

        ``state`` is the step's own copy, ``[I, v_ff_prev, s_1..s_m]``.
        """
        return 0.0

    # -- state -----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """``[I, v_ff_prev, s_1..s_m]`` at rest: integral 0, feedforward operators at 0 (DEA
        eq. 3); the compiled step's layout."""
        return np.zeros(2 + self._ff_n_states())

    # -- the per-sample step ---------------------------------------------------------------
    @property
    def v_limits(self) -> tuple[float, float]:
        """The limits in normalized voltage."""
        nz = self.normalization
        return ((self.limits[0] - nz.u_zero) / nz.u_span, (self.limits[1] - nz.u_zero) / nz.u_span)

    def step(self, r: float, y, state) -> tuple[float, np.ndarray]:
        """One sample: reference ``r`` and measurement ``y`` in mm -> command ``u`` in kV.

        The command is clipped to :attr:`limits`; see the module docstring for the structure,
        the PI discretization and the anti-windup. ``state`` is :meth:`initial_state`'s
        layout (not modified; the next state is returned).
        """
        if self.limits is None:
            raise InputError(f"{self.kind}: no limits: build it with limits=(u_min, u_max) or "
                             "run it in a loop, which takes the plant's")
        nz = self.normalization
        s = np.array(state, dtype=float)
        if s.shape != (2 + self._ff_n_states(),):
            raise InputError(f"{self.kind}: controller state has shape {s.shape}, expected "
                             f"({2 + self._ff_n_states()},)")
        r_n = (float(np.ravel(r)[0]) - nz.y_zero) / nz.y_range
        v = self.lin_gain * r_n + self.lin_offset + self._ff_step(r_n, s)
        if self.use_pi:
            if self.dt is None:
                raise InputError(f"{self.kind}: no sample time: build it with dt=... or run "
                                 "it in a loop, which binds it")
            y_n = (float(np.ravel(y)[0]) - nz.y_zero) * (1.0 / nz.y_range)
            e = r_n - y_n
            integral = s[0] + self.ki * self.dt * e
            vt = v + self.kp * e + integral
            vmin, vmax = self.v_limits
            if (vt > vmax and e > 0.0) or (vt < vmin and e < 0.0):
                # conditional integration: do not integrate into a saturated actuator
                integral = s[0]
                vt = v + self.kp * e + integral
            s[0] = integral
            v = vt
        return min(max(nz.u_zero + nz.u_span * v, self.limits[0]), self.limits[1]), s

    def loop_params(self, y_index: int = 0) -> ControllerParams:
        """The parameters of :func:`two_level_step` (same maths as :meth:`step`)."""
        mode, r, a, g1, g2, g3, one_sided, in_bias = self._ff_params()
        nz = self.normalization
        ff = FFParams(int(mode), np.ascontiguousarray(r, dtype=float),
                      np.ascontiguousarray(a, dtype=float), float(g1), float(g2), float(g3),
                      bool(one_sided), float(in_bias))
        pi = PIParams(bool(self.use_pi), self.kp, self.ki, float(self.dt))
        return ControllerParams(ff, self.lin_gain, self.lin_offset, pi, self.limits[0],
                                self.limits[1], float(nz.u_zero), float(nz.u_span),
                                float(nz.y_zero), float(nz.y_range),
                                1.0 / float(nz.y_range), int(y_index))

    def compiled(self, plant, dt: float) -> CompiledController:
        """:func:`two_level_step` with this controller's parameters (``dt`` bound first)."""
        self.bind(dt)
        self.bind_plant(plant)
        y_index = plant.output_names.index(self.references[0])
        return CompiledController(two_level_step, self.loop_params(y_index),
                                  reads_outputs=bool(self.use_pi))

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (for a run's ``meta.json``)."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "dt": self.dt,
            "limits": None if self.limits is None else list(self.limits),
            "normalization": self.normalization.to_dict(),
        }
        d.update(self._params())
        return d

    def _params(self) -> dict[str, Any]:
        return {}
