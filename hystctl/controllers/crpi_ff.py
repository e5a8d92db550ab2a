"""The piezo paper's inverse feedforward compensator of the CRPI model (eqs. 13–21).

Given the desired displacement ``z_d`` (um) and the identified CRPI model ``z = H1[u] +
H2[F] + lambda(u, F)`` (eq. 9), the compensator computes the voltage ``u`` and, with a load
share, the load ``F``. Feedforward only, as the paper (no feedback); per sample ``k``:

1. **target: the reference known one sample in advance** (``preview = 1``,
   :mod:`hystctl.controllers.base`). The twin (as a real sensor) reads ``z(k)`` before
   ``u(k)`` acts, so ``u(k)`` is computed for ``z_d(k + 1)``: both loops hand the step
   ``r(k + 1)`` (the last reference held after the run's end). A feedforward of a planned
   trajectory knows it ahead; a causal variant would aim at ``z_d(k)`` and lag one sample
   (0.048 um on the 480 um/s slopes of Fig. 8). The models were identified on
   the same pairs ``(u(k), z(k+1))``.
2. **the split between voltage and load** (the paper leaves it open, eqs. 14–15). Our rule:
   a fixed *load share* ``rho`` of the desired displacement is given to the load,
   ``z_2 = rho z_d``, the voltage takes the rest: ``z_1 = z_d - H2[F] - lambda(u, F)``.
   ``rho = 0`` (kind ``crpi_ff``) leaves the load to the outside world: ``F`` is the
   *measured* load ``F_m(k)`` (the twin's load cell, one sample old), and the voltage
   compensates it. ``rho > 0`` (kind ``crpi_split``) commands ``F(k) = H2^{-1}[z_2]`` (eq.
   15, the analytic inverse of the negated load model: a compressive load lowers ``z``) and
   uses that ``F`` in the voltage's target.
3. **the voltage**, ``inverse: analytic`` (the paper): ``u = H1^{-1}[z_1]`` by eqs. 19–21
   (:func:`hystctl.inverse.crpi.rdpi_inverse_step`), with ``lambda`` evaluated at the previous
   voltage (eq. 14 has no coupling term; using the last ``u`` keeps it explicit);
   ``inverse: exact`` (beyond the paper): the exact per-sample solve of ``H1[u] + lambda(u, F)
   = z_d - H2[F]`` (:func:`hystctl.inverse.crpi.crpi_solve_u`), the coupling included;
   ``inverse: linear`` (the baseline "without compensator", which the paper does not define):
   ``u = z_d / g`` with ``g`` the model's major-loop gain, ``H1`` at 50 V from rest / 50 V.
4. the commands are clipped to the limits (``u`` [V], ``F`` [N]).

The model's parts keep their own forward states in the controller's state, so a run split in
chunks gives the samples of one call. :func:`crpi_ff_step` is the compiled step (the network's
coefficients are plain arrays, evaluated inline); :meth:`CRPICompensator.step` the same
per-sample maths in plain Python (the ``*_py`` twins of :mod:`hystctl.inverse.crpi`; the exact
solve by bisection instead of Newton), on the same state and the same :class:`CRPIParams`:
the readable reference, what the Python loop and a user's subclass run, tested against the
compiled step to 1e-12. Both read the plant's layout (the load cell's index, the load's range)
from the plant they are bound to (:meth:`CRPICompensator.bind_plant`, :meth:`compiled`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba import njit

from hystctl.controllers.base import Controller
from hystctl.controllers.params import param, spec_model
from hystctl.errors import InputError
from hystctl.inverse.analytic import pi_inverse_params
from hystctl.inverse.check import check_pi_weights
from hystctl.inverse.crpi import (
    crpi_solve_u,
    crpi_solve_u_py,
    inverse_size,
    pi_inverse_step_pre,
    rate_bounds,
    rdpi_forward_step,
    rdpi_forward_step_py,
    rdpi_inverse_step_pre,
    rdpi_inverse_step_py,
)
from hystctl.loop.compiled import CompiledController
from hystctl.models.network import (
    arguments_in_range,
    network_eval,
    network_eval_in_range,
    network_eval_py,
)

__all__ = ["CRPICompensator", "CRPISplit", "CRPIParams", "CRPIFFSpec", "CRPISplitSpec",
           "crpi_ff_step", "INVERSES"]

#: how the voltage is computed (module docstring, step 3)
INVERSES = ("analytic", "exact", "linear")


class CRPIParams(NamedTuple):
    """The parameters of :func:`crpi_ff_step` and :meth:`CRPICompensator.step` (V, N,
    um, s). ``H1`` sits at state offset 0, the *negated* load model ``-H2`` (increasing)
    at ``o2``, the last voltage at ``i_u``; the network's coefficients follow
    (:meth:`~hystctl.models.network.CouplingNetwork.loop_coefficients`)."""

    dt: float
    o2: int
    rho: float  # load share (0: the load is measured, crpi_ff)
    mode: int  # INVERSES.index: 0 analytic, 1 exact, 2 linear
    r1: np.ndarray
    k1: np.ndarray
    a1: np.ndarray
    b1: float
    alpha1: float
    r01: np.ndarray
    w01: np.ndarray
    r2: np.ndarray
    k2n: np.ndarray
    a2n: np.ndarray
    b2n: float
    alpha2: float
    r02: np.ndarray
    w02: np.ndarray
    use_net: bool
    u_lo: float
    u_hi: float
    f_lo: float
    f_hi: float
    i_fm: int  # the load cell among the plant's outputs
    i_u: int
    net_a: np.ndarray  # the network's coefficients, CouplingNetwork.loop_coefficients
    net_b: np.ndarray
    net_c: np.ndarray
    net_w: np.ndarray
    net_d: float
    net_kp: float
    net_kb: float
    gain: float  # the linear baseline's um / V
    inv_dt: float  # 1 / dt, and the cumulative sums of a and k (rdpi_inverse_step_pre)
    ca1: np.ndarray
    ck1: np.ndarray
    ca2: np.ndarray
    ck2: np.ndarray
    net_n: int  # the network's hidden units before net_a.. are padded to whole lanes
    dh_lo1: float  # the rates with no inverse, rate_bounds(ca1, ck1) and (ca2, ck2)
    dh_hi1: float
    dh_lo2: float
    dh_hi2: float
    h2_rate_free: bool  # every slope of -H2 is 0: pi_inverse_step_pre, without the rate
    net_in_range: bool  # the network's arguments stay within exp's range (split: u, F clipped)


def _rdpi_parts(model, what):
    """``(r, k, a, bias, alpha_tau)`` of a pi/rdpi part (a PI model has no slopes)."""
    r = np.ascontiguousarray(model.thresholds, dtype=float)
    a = np.ascontiguousarray(model.weights, dtype=float)
    k = np.ascontiguousarray(getattr(model, "slopes", np.zeros_like(a)), dtype=float)
    tau = float(getattr(model, "rate_tau", 0.0))
    check_pi_weights(r, a, what=what)
    return r, k, a, float(model.bias), tau


@njit(inline="always", cache=True)
def crpi_ff_step(ref, k, y, state, p, out):
    """Compiled step (module docstring); ``p`` is a :class:`CRPIParams`.

    ``ref[k, 0]`` is ``z_d(k + 1)``: the loops hand it the reference one sample ahead
    (``preview = 1``).
    """
    zd = ref[k, 0]
    dt = p.dt
    o2 = p.o2
    if p.rho > 0.0:
        # eq. 15 on -H2: the load that gives z_2 = rho z_d
        if p.h2_rate_free:
            f = pi_inverse_step_pre(-p.rho * zd - p.b2n, state, o2, p.r2, p.a2n, p.inv_dt,
                                    p.alpha2, p.ca2)
        else:
            f = rdpi_inverse_step_pre(-p.rho * zd - p.b2n, state, o2, p.r2, p.k2n, p.a2n,
                                      p.inv_dt, p.alpha2, p.r02, p.w02, p.ca2, p.ck2, p.dh_lo2,
                                      p.dh_hi2)
        if f != f:
            f = state[o2 + p.r2.shape[0]]  # no inverse at this rate: hold the load
        f = min(max(f, p.f_lo), p.f_hi)
        z2 = p.rho * zd
    else:
        f = y[p.i_fm]
        z2 = -rdpi_forward_step(f, state, o2, p.r2, p.k2n, p.a2n, p.b2n, dt, p.alpha2)
    u_prev = state[p.i_u]
    if p.mode == 2:
        u = zd / p.gain
    elif p.mode == 0:
        lam = 0.0
        if p.use_net:
            if p.net_in_range:  # the same value without exp's clamp (arguments_in_range)
                lam = network_eval_in_range(u_prev, f, p.net_a, p.net_b, p.net_c, p.net_w,
                                            p.net_d, p.net_kp, p.net_kb)
            else:
                lam = network_eval(u_prev, f, p.net_a, p.net_b, p.net_c, p.net_w, p.net_d,
                                   p.net_kp, p.net_kb)
        # the target's known part (less the bias) first: lambda, which needs the last
        # voltage, comes in last
        u = rdpi_inverse_step_pre((zd - z2 - p.b1) - lam, state, 0, p.r1, p.k1, p.a1,
                                  p.inv_dt, p.alpha1, p.r01, p.w01, p.ca1, p.ck1, p.dh_lo1,
                                  p.dh_hi1)
        if u != u:
            u = u_prev
    else:
        # the exact solve's network without the lanes' zero units (each Newton step's
        # lambda and derivative, unit by unit)
        n = p.net_n
        u = crpi_solve_u(zd - z2, f, u_prev, state, 0, p.r1, p.k1, p.a1, p.b1, dt, p.alpha1,
                         p.r01, p.w01, p.net_a[:n], p.net_b[:n], p.net_c[:n], p.net_w[:n],
                         p.net_d, p.net_kp, p.net_kb, p.use_net, p.u_lo, p.u_hi)
    u = min(max(u, p.u_lo), p.u_hi)
    state[p.i_u] = u
    out[0] = u
    if p.rho > 0.0:
        out[1] = f


@dataclass
class CRPICompensator(Controller):
    """Inverse CRPI feedforward, voltage only; the load is measured (kind ``crpi_ff``).

    Attributes
    ----------
    model : CRPIModel
        The identified CRPI model (``h1`` rdpi or pi on ``u``; ``h2`` on ``F``; coupling).
    inverse : {"analytic", "exact"}
        Eqs. 19–21, or the exact per-sample solve including the coupling (module docstring).
    coupling : bool
        Use the model's coupling term (when it has one).
    limits : dict or tuple
        ``(u_min, u_max)`` in V, or ``{"u": ..., "F": ...}``; set by the builder to the plant's.
    """

    kind: ClassVar[str] = "crpi_ff"
    commands: ClassVar[tuple[str, ...]] = ("u",)
    references: ClassVar[tuple[str, ...]] = ("y",)
    #: the reference is known one sample in advance (module docstring, step 1)
    preview: ClassVar[int] = 1
    #: plant outputs the step reads besides its reference: the measured load
    needs_outputs: ClassVar[tuple[str, ...]] = ("F_m",)
    #: plant inputs the model needs (the spec refuses a plant without them)
    needs_inputs: ClassVar[tuple[str, ...]] = ("u", "F")
    uses_model: ClassVar[bool] = True

    model: Any = None
    inverse: Literal["analytic", "exact", "linear"] = param("analytic")
    coupling: bool = param(True, description="include lambda(u, F) (eq. 8)")
    load_share: float = 0.0
    normalization: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        from hystctl.models.crpi import CRPIModel

        if not isinstance(self.model, CRPIModel):
            got = type(self.model).__name__ if self.model is not None else "none"
            raise InputError(f"{self.kind}: needs a crpi model (H1 + H2 + lambda, piezo eq. 9), "
                             f"got {got}; a model without a load part cannot serve a load")
        if self.inverse not in INVERSES:
            raise InputError(f"{self.kind}.inverse: {self.inverse!r} is not valid; use "
                             f"{' or '.join(INVERSES)}")
        self._h1 = _rdpi_parts(self.model.h1, f"{self.kind}: model.h1")
        h2 = self.model.h2
        changes = {"weights": -np.asarray(h2.weights), "bias": -float(h2.bias)}
        if hasattr(h2, "slopes"):
            changes["slopes"] = -np.asarray(h2.slopes)
        # -H2 is the increasing map eqs. 16-21 invert (a compressive load lowers z)
        self._h2 = _rdpi_parts(h2.copy(**changes), f"{self.kind}: model.h2 (negated)")
        self._net = self.model.coupling if (self.coupling and self.model.coupling) else None

    # -- limits -------------------------------------------------------------------------
    def _lim(self, name: str, default: tuple[float, float]) -> tuple[float, float]:
        lim = self.limits
        if isinstance(lim, dict):
            return tuple(float(x) for x in lim.get(name, default))
        if lim is not None and name == "u":
            return tuple(float(x) for x in lim)
        return default

    # -- state --------------------------------------------------------------------------
    @property
    def _m1(self) -> int:
        return self._h1[0].size

    @property
    def _m2(self) -> int:  # noqa: D401
        return self._h2[0].size

    def _size(self) -> int:
        return inverse_size(self._m1) + inverse_size(self._m2) + 1

    def initial_state(self) -> np.ndarray:
        """Every operator at 0, previous inputs unknown (NaN: the first rate is 0), u = 0: the
        flat state of :func:`crpi_ff_step` (module docstring)."""
        st = np.zeros(self._size())
        o2 = inverse_size(self._m1)
        for o, m in ((0, self._m1), (o2, self._m2)):
            st[o + m] = np.nan  # previous input: none yet
            st[o + 2 * m + 2] = np.nan  # previous output of the zero-rate inverse
        return st

    # -- the compiled step --------------------------------------------------------------
    def loop_params(self, plant, dt: float) -> CRPIParams:
        """The parameters of :func:`crpi_ff_step` and :meth:`step` for ``plant`` at ``dt``."""
        r1, k1, a1, b1, tau1 = self._h1
        r2, k2n, a2n, b2n, tau2 = self._h2
        r01, w01 = pi_inverse_params(r1, a1)
        r02, w02 = pi_inverse_params(r2, a2n)
        if self._net is not None:
            network = self._net
        else:
            from hystctl.models.network import CouplingNetwork

            network = CouplingNetwork()
        net = network.loop_coefficients()
        u_lo, u_hi = self._lim("u", plant.input_limits["u"])
        ca1, ck1, ca2, ck2 = np.cumsum(a1), np.cumsum(k1), np.cumsum(a2n), np.cumsum(k2n)
        f_lo, f_hi = self._lim("F", plant.input_limits["F"])
        return CRPIParams(
            float(dt), inverse_size(self._m1), float(self.load_share),
            INVERSES.index(self.inverse),
            r1, k1, a1, b1, dt / (tau1 + dt), r01, w01,
            r2, k2n, a2n, b2n, dt / (tau2 + dt), r02, w02,
            self._net is not None, u_lo, u_hi, f_lo, f_hi,
            plant.output_names.index("F_m") if "F_m" in plant.output_names else -1,
            self._size() - 1, *net, self.linear_gain(),
            1.0 / float(dt), ca1, ck1, ca2, ck2, network.n_hidden,
            *rate_bounds(ca1, ck1), *rate_bounds(ca2, ck2), bool(np.all(k2n == 0.0)),
            # the voltage network's inputs: the last voltage and (split) the commanded load,
            # both clipped to their limits; a measured load (crpi_ff) has no such bound
            bool(self.load_share > 0.0) and arguments_in_range(
                net[0], net[1], net[2], max(abs(u_lo), abs(u_hi)), max(abs(f_lo), abs(f_hi))),
        )

    def linear_gain(self) -> float:
        """``g``: ``H1`` after 0 -> 50 V from rest, divided by 50 V (the ``linear`` baseline)."""
        u = np.linspace(0.0, 50.0, 501)
        z, _ = self.model.h1.predict(u, dt=1e-3)
        return float(z[-1] / 50.0)

    def compiled(self, plant, dt: float) -> CompiledController:
        """:func:`crpi_ff_step` with this compensator's parameters."""
        self.bind(dt)
        return CompiledController(crpi_ff_step, self.loop_params(plant, dt),
                                  reads_outputs=self.load_share == 0.0)

    # -- the plain Python step ----------------------------------------------------------
    def bind_plant(self, plant) -> None:
        """Take the plant's layout and ranges for :meth:`step` (the loops call it)."""
        if self.dt is None:
            raise InputError(f"{self.kind}: no sample time: build it with dt=... or run it in a "
                             "loop, which binds it")
        if self.load_share == 0.0 and "F_m" not in plant.output_names:
            raise InputError(f"{self.kind}: compensates the measured load F_m, which plant "
                             f"{plant.kind} does not have (outputs: "
                             f"{', '.join(plant.output_names)})")
        self._p = self.loop_params(plant, self.dt)

    def step(self, r, y, state):
        """One sample in plain Python (module docstring, steps 1-4; :func:`crpi_ff_step`).

        Parameters
        ----------
        r : float
            ``z_d(k + 1)`` in um (the loops hand it one sample ahead, ``preview = 1``).
        y : array_like
            The plant's outputs at ``k`` (the load cell ``F_m`` [N] among them).
        state : ndarray
            :meth:`initial_state`'s layout (not modified).

        Returns
        -------
        u : float or ndarray
            ``u`` [V] (``crpi_ff``), or ``[u, F]`` [V, N] (``crpi_split``).
        state : ndarray
            The next state.
        """
        p = getattr(self, "_p", None)
        if p is None:
            raise InputError(f"{self.kind}: not bound to a plant; run it through "
                             "hystctl.loop.simulate (or call bind_plant(plant) first)")
        st = np.array(state, dtype=float)
        if st.shape != (self._size(),):
            raise InputError(f"{self.kind}: controller state has shape {st.shape}, expected "
                             f"({self._size()},)")
        zd = float(np.ravel(r)[0])
        net = (p.net_a, p.net_b, p.net_c, p.net_w, p.net_d, p.net_kp, p.net_kb)
        if p.rho > 0.0:
            # eq. 15 on -H2: the load whose model displacement is z_2 = rho z_d
            f = rdpi_inverse_step_py(-p.rho * zd, st, p.o2, p.r2, p.k2n, p.a2n, p.b2n, p.dt,
                                     p.alpha2, p.r02, p.w02)
            if math.isnan(f):
                f = float(st[p.o2 + len(p.r2)])  # no inverse at this rate: hold the load
            f = min(max(f, p.f_lo), p.f_hi)
            z2 = p.rho * zd
        else:
            f = float(np.ravel(y)[p.i_fm])  # the measured load
            z2 = -rdpi_forward_step_py(f, st, p.o2, p.r2, p.k2n, p.a2n, p.b2n, p.dt, p.alpha2)
        u_prev = float(st[p.i_u])
        if p.mode == 2:  # linear: the baseline without compensator
            u = zd / p.gain
        elif p.mode == 0:  # analytic, eqs. 14, 19-21; lambda at the previous voltage
            lam = network_eval_py(u_prev, f, *net) if p.use_net else 0.0
            u = rdpi_inverse_step_py(zd - z2 - lam, st, 0, p.r1, p.k1, p.a1, p.b1, p.dt,
                                     p.alpha1, p.r01, p.w01)
            if math.isnan(u):
                u = u_prev
        else:  # exact: H1[u] + lambda(u, F) = z_d - H2[F]
            units = tuple(v[:p.net_n] for v in net[:4]) + net[4:]  # without the zero units
            u = crpi_solve_u_py(zd - z2, f, u_prev, st, 0, p.r1, p.k1, p.a1, p.b1, p.dt,
                                p.alpha1, p.r01, p.w01, units, p.use_net, p.u_lo, p.u_hi)
        u = min(max(u, p.u_lo), p.u_hi)
        st[p.i_u] = u
        return (u if p.rho == 0.0 else np.array([u, f])), st

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (for a run's ``meta.json``)."""
        return {"kind": self.kind, "dt": self.dt, "inverse": self.inverse,
                "coupling": bool(self._net is not None), "load_share": self.load_share,
                "limits": self.limits if not isinstance(self.limits, tuple)
                else list(self.limits)}


@dataclass
class CRPISplit(CRPICompensator):
    """Inverse CRPI feedforward with a load share (kind ``crpi_split``): commands u and F."""

    kind: ClassVar[str] = "crpi_split"
    commands: ClassVar[tuple[str, ...]] = ("u", "F")
    needs_outputs: ClassVar[tuple[str, ...]] = ()
    compiled_matches_python = True

    inverse: Literal["analytic", "exact"] = param("analytic")
    load_share: float = param(0.02, gt=0, lt=1, description="the share rho of z_d given to "
                              "the load (eq. 15)")

    def __post_init__(self) -> None:
        if not (0.0 < float(self.load_share) < 1.0):
            raise InputError(f"crpi_split.load_share: must be in (0, 1), got {self.load_share}")
        super().__post_init__()


CRPICompensator.Spec = CRPIFFSpec = spec_model(CRPICompensator, "CRPIFFSpec")
CRPISplit.Spec = CRPISplitSpec = spec_model(CRPISplit, "CRPISplitSpec")
