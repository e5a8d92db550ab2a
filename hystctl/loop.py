"""Closed-loop simulation: a plant driven by a controller, sample by sample.

:func:`simulate` is the fast path: one compiled kernel (:mod:`hystctl.loop_kernels`) runs the
DEA twin and the controller together, with explicit state in and out, so a run split into
chunks (each call continuing from the returned :class:`LoopState`) gives exactly the same
samples as one call; a runner can write data incrementally. :func:`simulate_reference` is the
independent reference: a plain Python loop over :meth:`Controller.step` and a plain Python twin
step (its own bracketed Newton inverse of the MPIM); the two agree to 1e-12.

Timing per sample ``k`` (both paths): the sensor reads ``y(k)``, the controller computes
``u(k)`` from ``r(k)`` and ``y(k)``, the amplifier holds ``u(k)`` for one sample ``Ts``.
Units: ``t`` [s], ``r``, ``y`` [mm], ``u`` [kV]; normalized columns use the plant's
:class:`~hystctl.plants.Normalization`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hystctl.controllers.base import Controller
from hystctl.errors import InputError
from hystctl.plants.base import Normalization, Plant, check_dt, sensor_noise
from hystctl.plants.dea_twin import DEATwin

__all__ = ["LoopResult", "LoopState", "simulate", "simulate_reference"]


@dataclass
class LoopState:
    """Where a run stands after a call: pass it to the next call to continue.

    Attributes
    ----------
    plant : ndarray
        Plant state (:meth:`DEATwin.initial_state` layout).
    controller : ndarray
        Controller state (:meth:`Controller.get_state` layout).
    k : int
        Samples simulated so far (selects the time and the noise of the next sample).
    seed : int
        Sensor-noise seed of the run.
    """

    plant: np.ndarray
    controller: np.ndarray
    k: int = 0
    seed: int = 0


@dataclass
class LoopResult:
    """Samples of a closed-loop run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time in s (``k Ts``, continuing across chunks).
    r : ndarray, shape (n,)
        Reference displacement in mm.
    u : ndarray, shape (n,)
        Actuator voltage (amplifier output) in kV, within the limits.
    y : ndarray, shape (n,)
        Measured displacement in mm.
    normalization : Normalization
        The plant's; gives the normalized columns.
    r_n, y_n, u_n : ndarray, shape (n,)
        The same in the paper's normalized units (properties, computed when first read so
        that a runner writing only ``t, r, u, y`` does not pay for them).
    """

    t: np.ndarray
    r: np.ndarray
    u: np.ndarray
    y: np.ndarray
    normalization: Normalization = field(default_factory=Normalization)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def _norm(self, name: str, fn, x) -> np.ndarray:
        if name not in self._cache:
            self._cache[name] = fn(x)
        return self._cache[name]

    @property
    def r_n(self) -> np.ndarray:
        """Normalized reference ``(r - y_zero) / y_range``."""
        return self._norm("r_n", self.normalization.y_to_n, self.r)

    @property
    def y_n(self) -> np.ndarray:
        """Normalized displacement ``(y - y_zero) / y_range``."""
        return self._norm("y_n", self.normalization.y_to_n, self.y)

    @property
    def u_n(self) -> np.ndarray:
        """Normalized voltage ``(u - u_zero) / u_span``."""
        return self._norm("u_n", self.normalization.u_to_n, self.u)

    def to_pandas(self):
        """DataFrame with columns ``t, r, u, y, r_n, y_n, u_n``."""
        import pandas as pd

        return pd.DataFrame(
            {
                "t": self.t,
                "r": self.r,
                "u": self.u,
                "y": self.y,
                "r_n": self.r_n,
                "y_n": self.y_n,
                "u_n": self.u_n,
            }
        )


def _prepare(plant, controller, r, dt, seed, state):
    if not isinstance(plant, DEATwin):
        raise InputError(
            f"loop: plant of type {type(plant).__name__} is not supported; supported: dea_twin"
        )
    if not isinstance(controller, Controller):
        raise InputError(f"loop: expected a hystctl Controller, got {type(controller).__name__}")
    r = np.ascontiguousarray(r, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise InputError(f"loop: the reference must be a non-empty 1-D array (mm), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise InputError("loop: the reference contains NaN or infinite values")
    dt = check_dt(dt)
    if abs(controller.dt - dt) > 1e-12 * dt:
        raise InputError(
            f"loop: the controller was built for dt = {controller.dt} s but the loop runs at "
            f"dt = {dt} s; build it with dt={dt}"
        )
    lo, hi = plant.limits
    clo, chi = controller.limits
    if clo < lo or chi > hi:
        raise InputError(
            f"loop: controller limits ({clo}, {chi}) kV exceed the plant's limits ({lo}, {hi}) kV"
        )
    seed = int(seed)
    if state is None:
        controller.reset()
        state = LoopState(plant.initial_state(), controller.get_state(), 0, seed)
    else:
        if not isinstance(state, LoopState):
            raise InputError("loop: state must be the LoopState returned by an earlier call")
        if state.seed != seed:
            raise InputError(
                f"loop: the run was started with seed {state.seed}, this call passes seed {seed}"
            )
        if state.plant.shape != plant.initial_state().shape:
            raise InputError("loop: the state's plant part does not fit this plant")
        if state.controller.shape != controller.get_state().shape:
            raise InputError("loop: the state's controller part does not fit this controller")
    return r, dt, seed, state


def _result(plant, r, u, y, dt, k0) -> LoopResult:
    t = (k0 + np.arange(r.size)) * dt
    return LoopResult(t, r, u, y, plant.normalization)


def simulate(
    plant: Plant, controller: Controller, r, dt: float, *, seed: int = 0, state=None
) -> tuple[LoopResult, LoopState]:
    """Closed loop on the compiled fast path.

    Parameters
    ----------
    plant : DEATwin
    controller : Controller
        Built for the same ``dt``, limits inside the plant's.
    r : array_like, shape (n,)
        Reference displacement in mm.
    dt : float
        Sample time Ts in s.
    seed : int
        Sensor-noise seed (must equal ``state.seed`` when continuing).
    state : LoopState, optional
        Returned by an earlier call to continue the run; default: everything at rest.

    Returns
    -------
    result : LoopResult
    state : LoopState
    """
    from hystctl.loop_kernels import closed_loop

    r, dt, seed, state = _prepare(plant, controller, r, dt, seed, state)
    noise = sensor_noise(seed, state.k, r.size)
    u, y, ps, cs = closed_loop(
        r, noise, float(plant.noise_std), float(plant.y_range), state.plant, state.controller,
        *plant.kernel_args(dt), *controller.loop_params(), False,
    )
    res = _result(plant, r, u, y, dt, state.k)
    return res, LoopState(ps, cs, state.k + r.size, seed)


# -- the plain Python reference ---------------------------------------------------------------
def _mpim_eval(v, r, a, g1, g2, g3, s):
    """``f(v)`` and ``df/dv`` of the MPIM (DEA eq. 4) for operator states ``s``, plain Python."""
    f = g1 * v**3 + g2 * v + g3
    df = 3.0 * g1 * v * v + g2
    for ri, ai, si in zip(r, a, s, strict=True):
        if v <= si:
            f += ai * v  # operator pushed down with the input (eq. 3: min(y, F) = y)
            df += ai
        elif v >= si + ri:
            f += ai * (v - ri)  # pushed up, lagging by r
            df += ai
        else:
            f += ai * si  # inside the play: holds
    return f, df


def _mpim_inverse_python(target, v0, r, a, g1, g2, g3, s):
    """``v`` with ``MPIM(v) = target`` by bracketed Newton, plain Python (reference only)."""
    lo = hi = v0
    f0, _ = _mpim_eval(v0, r, a, g1, g2, g3, s)
    step = 0.01
    if f0 > target:
        while _mpim_eval(lo, r, a, g1, g2, g3, s)[0] > target:
            hi, lo, step = lo, lo - step, 2 * step
    else:
        while _mpim_eval(hi, r, a, g1, g2, g3, s)[0] < target:
            lo, hi, step = hi, hi + step, 2 * step
    v = min(max(v0, lo), hi)
    for _ in range(200):
        f, df = _mpim_eval(v, r, a, g1, g2, g3, s)
        if f == target:
            break
        if f < target:
            lo = v
        else:
            hi = v
        if hi - lo <= 4 * 2.220446049250313e-16 * max(1.0, abs(v)):
            break
        vn = v - (f - target) / df if df > 0 else 0.5 * (lo + hi)
        if not lo < vn < hi:
            vn = 0.5 * (lo + hi)
        if vn == v:
            break
        v = vn
    return v


def _twin_step_python(twin: DEATwin, u, ps, ad, bd):
    """Plain Python twin step (the compiled one is in :func:`hystctl.loop_kernels.closed_loop`)."""
    uc = min(max(u, twin.u_min), twin.u_max)
    vn = (uc - twin.u_zero) / twin.u_span
    r = [float(x) for x in twin.model.thresholds]
    a = [float(x) for x in twin.model.weights]
    g1, g2, g3 = (float(x) for x in twin.model.poly)
    s = ps[4:]
    h = _mpim_inverse_python(vn, ps[3], r, a, g1, g2, g3, s)
    # DEA eq. 3 for each operator at the solution
    s = [max(h - ri, min(h, si)) for ri, si in zip(r, s, strict=True)]
    x = ps[0:3]
    xn = [sum(ad[i][j] * x[j] for j in range(3)) + bd[i] * h for i in range(3)]
    return xn + [h] + s


def simulate_reference(
    plant: Plant, controller: Controller, r, dt: float, *, seed: int = 0, state=None
) -> tuple[LoopResult, LoopState]:
    """The closed loop as a plain Python per-sample loop (independent reference; slow).

    Same parameters and returns as :func:`simulate`; uses :meth:`Controller.step` and a plain
    Python twin step.
    """
    r, dt, seed, state = _prepare(plant, controller, r, dt, seed, state)
    noise = sensor_noise(seed, state.k, r.size)
    controller.set_state(state.controller)
    ad, bd, c = plant.matrices(dt)
    ad, bd, c = ad.tolist(), bd.tolist(), c.tolist()
    ps = [float(x) for x in state.plant]
    sigma, yr = float(plant.noise_std), float(plant.y_range)
    u = np.empty(r.size)
    y = np.empty(r.size)
    for k in range(r.size):
        ym = yr * (c[0] * ps[0] + c[1] * ps[1] + c[2] * ps[2] + sigma * float(noise[k]))
        uk = controller.step(float(r[k]), ym)
        ps = _twin_step_python(plant, uk, ps, ad, bd)
        u[k] = uk
        y[k] = ym
    res = _result(plant, r, u, y, dt, state.k)
    return res, LoopState(np.array(ps), controller.get_state(), state.k + r.size, seed)
