"""The piezo paper's inverse feedforward compensator of the CRPI model (eqs. 13–21).

Given the desired displacement ``z_d`` (paper_um) and the identified CRPI model ``z = H1[u] +
H2[F] + lambda(u, F)`` (eq. 9), the compensator computes the voltage ``u`` and, with a load
share, the load ``F``. Feedforward only, as the paper (no feedback); per sample ``k``:

1. **target, one sample ahead.** The twin (as a real sensor) reads ``z(k)`` before ``u(k)``
   acts, so ``u(k)`` is computed for ``z_d(k + 1)`` (the reference is known in advance; at the
   last sample ``z_d(k)``). The models were identified on the same pairs ``(u(k), z(k+1))``.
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
coefficients are plain arrays, evaluated inline); :meth:`CRPICompensator.step` the plain
Python reference (the forward models' own ``predict`` and :func:`~hystctl.inverse.analytic.
rdpi_analytic` sample by sample), tested against each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from hystctl.controllers.base import Controller
from hystctl.errors import InputError
from hystctl.inverse.analytic import pi_inverse_params
from hystctl.inverse.check import check_pi_weights
from hystctl.inverse.crpi import (
    crpi_solve_u,
    inverse_size,
    rdpi_forward_step,
    rdpi_inverse_step,
)
from hystctl.loop.compiled import CompiledController
from hystctl.models.network import network_eval

__all__ = ["CRPICompensator", "CRPISplit", "crpi_ff_step", "INVERSES"]

#: how the voltage is computed (module docstring, step 3)
INVERSES = ("analytic", "exact", "linear")


class CRPIFFSpec(BaseModel):
    """Spec of ``crpi_ff``: the voltage compensates the measured load (load share 0)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["crpi_ff"]
    name: str | None = None
    inverse: Literal["analytic", "exact", "linear"] = "analytic"
    coupling: bool = Field(default=True, description="include lambda(u, F) (eq. 8)")


class CRPISplitSpec(BaseModel):
    """Spec of ``crpi_split``: a share ``load_share`` of z_d to the load (eq. 15)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["crpi_split"]
    name: str | None = None
    inverse: Literal["analytic", "exact"] = "analytic"
    coupling: bool = True
    load_share: float = Field(default=0.02, gt=0, lt=1)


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
    """Compiled step (module docstring). ``p`` as :meth:`CRPICompensator.loop_params`.

    ``p = (dt, o2, rho, exact, r1, k1, a1, b1, alpha1, r01, w01, r2, k2n, a2n, b2n, alpha2,
    r02, w02, use_net, u_lo, u_hi, F_lo, F_hi, i_Fm, i_u, *net, g)``: ``H1`` at state offset 0,
    the *negated* load model ``-H2`` (increasing) at ``o2``, the last voltage at ``i_u``, the
    network's eight coefficients last (flat: a nested tuple would not be borrowed by the loop,
    :mod:`hystctl.loop.borrow`, and its arrays would be released once too often).
    """
    n = ref.shape[0]
    zd = ref[k + 1, 0] if k + 1 < n else ref[k, 0]
    dt = p[0]
    o2 = p[1]
    if p[2] > 0.0:
        # eq. 15 on -H2: the load that gives z_2 = rho z_d
        f = rdpi_inverse_step(-p[2] * zd, state, o2, p[11], p[12], p[13], p[14], dt, p[15],
                              p[16], p[17])
        if f != f:
            f = state[o2 + p[11].shape[0]]  # no inverse at this rate: hold the load
        f = min(max(f, p[21]), p[22])
        z2 = p[2] * zd
    else:
        f = y[p[23]]
        z2 = -rdpi_forward_step(f, state, o2, p[11], p[12], p[13], p[14], dt, p[15])
    u_prev = state[p[24]]
    if p[3] == 2:
        u = zd / p[33]
    elif p[3] == 0:
        lam = 0.0
        if p[18]:
            lam = network_eval(u_prev, f, p[25], p[26], p[27], p[28], p[29], p[30],
                               p[31], p[32])
        u = rdpi_inverse_step(zd - z2 - lam, state, 0, p[4], p[5], p[6], p[7], dt, p[8],
                              p[9], p[10])
        if u != u:
            u = u_prev
    else:
        u = crpi_solve_u(zd - z2, f, u_prev, state, 0, p[4], p[5], p[6], p[7], dt, p[8],
                         p[9], p[10], p[25], p[26], p[27], p[28], p[29], p[30], p[31],
                         p[32], p[18], p[19], p[20])
    u = min(max(u, p[19]), p[20])
    state[p[24]] = u
    out[0] = u
    if p[2] > 0.0:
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
    references: ClassVar[tuple[str, ...]] = ("z",)
    #: plant outputs the step reads besides its reference: the measured load
    needs_outputs: ClassVar[tuple[str, ...]] = ("F_m",)
    #: plant inputs the model needs (the spec refuses a plant without them)
    needs_inputs: ClassVar[tuple[str, ...]] = ("u", "F")
    uses_model: ClassVar[bool] = True
    Spec: ClassVar = CRPIFFSpec

    model: Any = None
    inverse: str = "analytic"
    coupling: bool = True
    load_share: float = 0.0
    normalization: Any = field(default=None, repr=False)
    _state: np.ndarray = field(default=None, repr=False)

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
        self.reset()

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

    def reset(self) -> None:
        """Every operator at 0, previous inputs unknown (NaN: the first rate is 0), u = 0."""
        st = np.zeros(self._size())
        o2 = inverse_size(self._m1)
        for o, m in ((0, self._m1), (o2, self._m2)):
            st[o + m] = np.nan  # previous input: none yet
            st[o + 2 * m + 2] = np.nan  # previous output of the zero-rate inverse
        self._state = st

    def get_state(self) -> np.ndarray:
        """The flat state of :func:`crpi_ff_step` (module docstring)."""
        return self._state.copy()

    def set_state(self, state) -> None:
        """Continue from :meth:`get_state` (or the compiled loop's state)."""
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size(),):
            raise InputError(f"{self.kind}: controller state has shape {state.shape}, expected "
                             f"({self._size()},)")
        self._state = state.copy()

    # -- the compiled step --------------------------------------------------------------
    def loop_params(self, plant, dt: float) -> tuple:
        """The parameter tuple of :func:`crpi_ff_step`."""
        r1, k1, a1, b1, tau1 = self._h1
        r2, k2n, a2n, b2n, tau2 = self._h2
        r01, w01 = pi_inverse_params(r1, a1)
        r02, w02 = pi_inverse_params(r2, a2n)
        if self._net is not None:
            net = self._net.params_tuple()
        else:
            from hystctl.models.network import CouplingNetwork

            net = CouplingNetwork().params_tuple()
        u_lo, u_hi = self._lim("u", plant.input_limits["u"])
        f_lo, f_hi = self._lim("F", plant.input_limits["F"])
        return (
            float(dt), inverse_size(self._m1), float(self.load_share),
            INVERSES.index(self.inverse),
            r1, k1, a1, b1, dt / (tau1 + dt), r01, w01,
            r2, k2n, a2n, b2n, dt / (tau2 + dt), r02, w02,
            self._net is not None, u_lo, u_hi, f_lo, f_hi,
            plant.output_names.index("F_m"), self._size() - 1, *net, self.linear_gain(),
        )

    def linear_gain(self) -> float:
        """``g``: ``H1`` after 0 -> 50 V from rest, divided by 50 V (the ``linear`` baseline)."""
        u = np.linspace(0.0, 50.0, 501)
        z, _ = self.model.h1.predict(u, dt=1e-3)
        return float(z[-1] / 50.0)

    def compiled(self, plant, dt: float) -> CompiledController:
        """:func:`crpi_ff_step` with this compensator's parameters."""
        self.bind(dt)
        return CompiledController(crpi_ff_step, self.loop_params(plant, dt))

    # -- the plain Python step ----------------------------------------------------------
    def step(self, r, y):
        """One sample in plain Python; the compiled loop's look-ahead is not available here.

        The Python loop hands the controller one reference sample at a time, so this step
        targets ``r(k)`` (the compiled step targets ``r(k+1)``): use
        :func:`hystctl.loop.simulate` (compiled) for runs; the tests compare the two on a
        reference shifted by one sample.
        """
        raise InputError(f"{self.kind}: runs only in the compiled loop (it looks one reference "
                         "sample ahead, which the plain Python loop cannot give it)")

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
    Spec: ClassVar = CRPISplitSpec
    compiled_matches_python = True

    load_share: float = 0.02

    def __post_init__(self) -> None:
        if not (0.0 < float(self.load_share) < 1.0):
            raise InputError(f"crpi_split.load_share: must be in (0, 1), got {self.load_share}")
        super().__post_init__()
