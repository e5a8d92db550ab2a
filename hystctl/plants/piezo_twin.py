"""Simulated piezo stack under voltage and load: the piezo paper's device under test, in um.

Units: um of the paper's device under test, the P-841.6 stack (a ~90 um stack at 100 V: the
44.5 um that Table 2's classical PI gives at 50 V, and Fig. 8's 10 -> 46 um triangle, are
micrometres of it). The paper's Table 1 lists the *load* actuator (PSt150/7/20 VS12: 19 um
stroke, 60 N/um); the twin takes from it only what the paper gives of nothing else, as
documented priors (:data:`PRIORS`, ``docs/piezo_twin.md``): the input limits and the
stiffness of eq. 1.

Signal chain per sample ``k`` (``Ts = dt``, 0.1 ms in the experiments)::

    U(k)  = clip(u(k), u_min, u_max) V,  P(k) = clip(F(k), F_min, F_max) N    limits
    v     : v(k+1) = a v(k) + (1 - a) U(k),  a = exp(-2 pi f_amp Ts)        amplifier (exact
                                                                              ZOH, 1st order)
    x_v   = d v - h,      h  : Bouc–Wen on v (alpha, beta, gamma)             voltage hysteresis
    x_F   = -(d_F P - h_F), h_F: Bouc–Wen on P (alpha_F, beta_F, gamma_F)     load through the
                                                                              stiffness, eq. 1
    q     = x_v (1 - c_uF P) + x_F                                            coupling: the load
                                                                              changes the gain
    creep : tau_c x_c' = q - x_c,  q_c = (1 - kappa) q + kappa x_c            slow creep
    mode  : p'' + 2 zeta w p' + w^2 p = w^2 q_c,  w = 2 pi f_mode             mechanical mode
    y(k)  = p(k) + sigma n_1(k)                                               displacement sensor
    F_m(k) = P(k-1) + sigma_F n_2(k)                                          load cell

The displacement output is named ``y`` as every plant's (``data.csv``'s ``t, r, u, y``,
``docs/parts.md``); it is the paper's ``z``, which the docstrings keep for the paper's equations.

``d_F = 1 / k_stiff`` with the stiffness of the paper's Table 1 and eq. 1 (60 N/um, a prior).
Both hysteresis stages are exact closed-form Bouc–Wen steps (:mod:`hystctl.plants.bouc_wen`),
the linear stages an exact ZOH discretization (:func:`hystctl.plants.dea_twin.twin_matrices`,
the DEA twin's creep + mode stage), so the twin's only approximation is that ``q`` is taken at
the end of each sample and held over it. The outputs are read before the inputs of sample
``k`` act (no feed-through).

``hysteresis="table2_pi"`` replaces the voltage Bouc–Wen stage by the piezo paper's Table 2
classical PI model (``x_v = sum_i w_i p_{r_i}[v]``, eq. 5): with the amplifier, the creep, the
mode, the load and the noise switched off (``amp_hz``/``mode_hz`` null, the rest 0) the twin
*is* that model, on which a classical identification must recover the published weights.

The step exists twice: compiled (:func:`piezo_output`, :func:`piezo_update`) and in plain
Python (:meth:`PiezoTwin.output`, :meth:`PiezoTwin.update`), tested against each other.
Parameters and how they were chosen: ``docs/piezo_twin.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.loop.compiled import CompiledPlant
from hystctl.models.base import Signal
from hystctl.operators import play_step
from hystctl.plants.base import Plant, check_dt
from hystctl.plants.bouc_wen import bw_step, bw_step_py
from hystctl.plants.dea_twin import twin_matrices

__all__ = ["PiezoTwin", "piezo_output", "piezo_update", "TABLE2_PI", "HYSTERESIS", "UNIT",
           "PRIORS"]

#: the displacement unit: micrometres of the device under test (P-841.6)
UNIT = "um"

#: parameters that are documented priors, not fitted: name -> source
PRIORS = {
    "u_min": "the load actuator PSt150/7/20 VS12 (the paper's Table 1 device): -30..150 V",
    "u_max": "the load actuator PSt150/7/20 VS12 (the paper's Table 1 device): -30..150 V",
    "stiffness": "the paper's Table 1 (60 N/um, of the load actuator) and eq. 1",
    "F_min": "prior: +-100 N, about the load actuator's 60 N/um times its 19 um stroke "
             "(Table 1) at the scale of the paper's 60 N excitation",
    "F_max": "prior: as F_min",
    "alpha_F": "prior: load hysteresis ~15 % of the elastic compression",
    "coupling": "prior: 60 N lowers the voltage stroke by 1.8 %",
    "creep_fraction": "prior: no creep",
    "noise_std": "prior: 20 nm sensor noise",
    "load_noise_std": "prior: 0.1 N load-cell noise",
}

#: the classical PI model of the piezo paper's Table 2: (thresholds [V], weights [unit/V])
TABLE2_PI = (
    (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0),
    (0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367),
)

#: voltage hysteresis stages of the twin
HYSTERESIS = ("bouc_wen", "table2_pi")

# state layout: v, h, h_F, P_prev, x_c, p, p', then the Table 2 play states
_V, _H, _HF, _PP, _X = 0, 1, 2, 3, slice(4, 7)
_S0 = 7


@dataclass
class PiezoTwin(Plant):
    """Piezo stack with amplifier, Bouc–Wen voltage and load hysteresis, coupling, creep, mode.

    Attributes
    ----------
    hysteresis : {"bouc_wen", "table2_pi"}
        The voltage hysteresis stage (module docstring).
    u_min, u_max : float
        Admissible voltage in V (a documented prior, :data:`PRIORS`).
    F_min, F_max : float
        Admissible load in N (the load actuator's range, compressive positive).
    amp_hz : float or None
        Cutoff of the amplifier's first-order roll-off in Hz (None: ideal amplifier).
    d : float
        Linear voltage gain of the Bouc–Wen stage, um / V.
    alpha, beta, gamma : float
        Bouc–Wen parameters of the voltage stage (``A = alpha d``; beta, gamma in 1/V).
    stiffness : float
        N per um (Table 1 and eq. 1: 60 N/um, a prior); the load compresses the stack by
        ``P / stiffness`` quasi-statically, less its hysteretic part.
    alpha_F, beta_F, gamma_F : float
        Bouc–Wen parameters of the load stage (beta_F, gamma_F in 1/N).
    coupling : float
        ``c_uF`` in 1/N: a compressive load of 1 N lowers the voltage stroke by this fraction.
    creep_fraction, creep_tau : float
        ``kappa`` and ``tau_c`` [s] of the creep.
    mode_hz : float or None
        Natural frequency of the mechanical mode in Hz (None: no mode).
    mode_zeta : float
        Its damping ratio.
    noise_std : float
        Displacement sensor noise, standard deviation in um.
    load_noise_std : float
        Load cell noise in N.
    """

    kind: ClassVar[str] = "piezo_twin"
    inputs: ClassVar[tuple[Signal, ...]] = (Signal("u", "V"), Signal("F", "N"))
    outputs: ClassVar[tuple[Signal, ...]] = (
        Signal("y", UNIT, "displacement of the stack: the piezo paper's z (eqs. 2, 9)"),
        Signal("F_m", "N", "load measured by the load cell"),
    )
    n_noise: ClassVar[int] = 2

    hysteresis: str = "bouc_wen"
    u_min: float = -30.0
    u_max: float = 150.0
    F_min: float = -100.0
    F_max: float = 100.0
    amp_hz: float | None = 125.03
    d: float = 1.13467
    alpha: float = 0.321283
    beta: float = 0.010342
    gamma: float = 0.00685766
    stiffness: float = 60.0
    alpha_F: float = 0.15
    beta_F: float = 0.01
    gamma_F: float = 0.002
    coupling: float = 3e-4
    creep_fraction: float = 0.0
    creep_tau: float = 0.05
    mode_hz: float | None = 354.5
    mode_zeta: float = 0.233942
    noise_std: float = 0.02
    load_noise_std: float = 0.1

    def __post_init__(self) -> None:
        if self.hysteresis not in HYSTERESIS:
            raise InputError(f"piezo_twin.hysteresis: {self.hysteresis!r} is not valid; use "
                             f"{' or '.join(HYSTERESIS)}")
        names = ("u_min", "u_max", "F_min", "F_max", "d", "alpha", "beta", "gamma", "stiffness",
                 "alpha_F", "beta_F", "gamma_F", "coupling", "creep_fraction", "creep_tau",
                 "mode_zeta", "noise_std", "load_noise_std")
        for name in names:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"piezo_twin.{name}: expected a finite number, got {v!r}")
            setattr(self, name, float(v))
        if not self.u_min < self.u_max:
            raise InputError(f"piezo_twin: need u_min < u_max (V), got {self.u_min}, {self.u_max}")
        if not self.F_min < self.F_max:
            raise InputError(f"piezo_twin: need F_min < F_max (N), got {self.F_min}, {self.F_max}")
        for name in ("d", "alpha", "stiffness", "alpha_F", "creep_tau", "mode_zeta"):
            if getattr(self, name) <= 0:
                raise InputError(f"piezo_twin.{name}: must be > 0, got {getattr(self, name)}")
        for pre, b, g in (("", self.beta, self.gamma), ("_F", self.beta_F, self.gamma_F)):
            if not b > abs(g):
                # beta > |gamma| keeps the Bouc–Wen loop bounded and h crossing zero once a step
                raise InputError(f"piezo_twin: need beta{pre} > |gamma{pre}| (a bounded "
                                 f"Bouc–Wen loop), got {b}, {g}")
        if not 0.0 <= self.creep_fraction < 1.0:
            raise InputError(f"piezo_twin.creep_fraction: must be in [0, 1), got "
                             f"{self.creep_fraction}")
        for name in ("amp_hz", "mode_hz"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"piezo_twin.{name}: must be > 0 Hz or null, got {v!r}")
        if self.noise_std < 0 or self.load_noise_std < 0:
            raise InputError("piezo_twin: noise standard deviations must be >= 0")
        if self.F_max * abs(self.coupling) >= 1.0 or self.F_min * abs(self.coupling) <= -1.0:
            raise InputError("piezo_twin.coupling: |c_uF| F must stay below 1 over the load range")

    # -- Plant interface -------------------------------------------------------------------
    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``u`` in V and ``F`` in N: the amplifier's and the load actuator's ranges."""
        return {"u": (self.u_min, self.u_max), "F": (self.F_min, self.F_max)}

    def rest_input(self) -> np.ndarray:
        """At rest: 0 V, no load."""
        return np.array([min(max(0.0, self.u_min), self.u_max),
                         min(max(0.0, self.F_min), self.F_max)])

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (V, N, um, s, Hz)."""
        d: dict[str, Any] = {"kind": self.kind, "unit": UNIT}
        for name in ("hysteresis", "u_min", "u_max", "F_min", "F_max", "amp_hz", "d", "alpha",
                     "beta", "gamma", "stiffness", "alpha_F", "beta_F", "gamma_F", "coupling",
                     "creep_fraction", "creep_tau", "mode_hz", "mode_zeta", "noise_std",
                     "load_noise_std"):
            v = getattr(self, name)
            d[name] = v if v is None or isinstance(v, str) else float(v)
        return d

    def initial_state(self) -> np.ndarray:
        """At rest: every stage at 0 (Bouc–Wen h = 0, plays at 0 as eq. 4's ``y(0)``).

        Layout: ``[v, h, h_F, P_prev, x_c, p, p', s_1..s_7]``.
        """
        return np.zeros(_S0 + len(TABLE2_PI[0]))

    def amp_coefficient(self, dt: float) -> float:
        """``a = exp(-2 pi f_amp dt)`` (0 without the amplifier stage)."""
        return 0.0 if self.amp_hz is None else math.exp(-2.0 * math.pi * self.amp_hz * dt)

    def matrices(self, dt: float):
        """Exact ZOH ``(Ad, Bd, C)`` of the creep + mode stage (the DEA twin's)."""
        return twin_matrices(float(check_dt(dt)), self.creep_fraction, self.creep_tau,
                             None if self.mode_hz is None else float(self.mode_hz),
                             self.mode_zeta)

    def compiled(self, dt: float) -> CompiledPlant:
        """:func:`piezo_output`, :func:`piezo_update` with this twin's parameters at ``dt``."""
        ad, bd, c = self.matrices(dt)
        params = (
            1 if self.hysteresis == "table2_pi" else 0,
            self.amp_coefficient(dt),
            self.d, self.alpha * self.d, self.beta, self.gamma,
            1.0 / self.stiffness, self.alpha_F / self.stiffness, self.beta_F, self.gamma_F,
            self.coupling, ad, bd, c,
            self.u_min, self.u_max, self.F_min, self.F_max,
            self.noise_std, self.load_noise_std,
            np.array(TABLE2_PI[0]), np.array(TABLE2_PI[1]),
        )
        return CompiledPlant(piezo_output, piezo_update, params)

    # -- the plain Python step (the reference of the compiled one) -----------------------------
    def output(self, state, noise) -> np.ndarray:
        """``[y, F_m]``: displacement (um, the paper's z) and measured load (N)."""
        _, _, c = self.matrices(1e-4)  # C does not depend on dt
        x = [float(v) for v in state[_X]]
        disp = c[0] * x[0] + c[1] * x[1] + c[2] * x[2] + self.noise_std * float(noise[0])
        fm = float(state[_PP]) + self.load_noise_std * float(noise[1])
        return np.array([disp, fm])

    def update(self, u, state, dt) -> np.ndarray:
        """Limits, amplifier, both hysteresis stages, coupling, creep + mode; plain Python."""
        ad, bd, _ = self.matrices(dt)
        ad, bd = ad.tolist(), bd.tolist()
        uc = min(max(float(u[0]), self.u_min), self.u_max)
        pc = min(max(float(u[1]), self.F_min), self.F_max)
        a = self.amp_coefficient(dt)
        v0 = float(state[_V])
        v = a * v0 + (1.0 - a) * uc
        h = float(state[_H])
        s = [float(x) for x in state[_S0:]]
        if self.hysteresis == "table2_pi":
            # piezo eq. 4 for each operator, eq. 5 for the sum
            s = [max(v - ri, min(v + ri, si)) for ri, si in zip(TABLE2_PI[0], s, strict=True)]
            xv = sum(wi * si for wi, si in zip(TABLE2_PI[1], s, strict=True))
        else:
            h = bw_step_py(h, v - v0, self.alpha * self.d, self.beta, self.gamma)
            xv = self.d * v - h
        d_f = 1.0 / self.stiffness
        hf = bw_step_py(float(state[_HF]), pc - float(state[_PP]), self.alpha_F * d_f,
                        self.beta_F, self.gamma_F)
        q = xv * (1.0 - self.coupling * pc) - (d_f * pc - hf)
        x = [float(val) for val in state[_X]]
        xn = [sum(ad[i][j] * x[j] for j in range(3)) + bd[i] * q for i in range(3)]
        return np.array([v, h, hf, pc, *xn, *s])


@njit(inline="always", cache=True)
def piezo_output(state, params, noise, k, y):
    """Compiled output: ``y = [y, F_m]``, displacement and measured load (module docstring)."""
    c = params[13]
    y[0] = c[0] * state[4] + c[1] * state[5] + c[2] * state[6] + params[18] * noise[k, 0]
    y[1] = state[3] + params[19] * noise[k, 1]


@njit(inline="always", cache=True)
def piezo_update(u, state, params):
    """Compiled update (module docstring); ``state`` as :meth:`PiezoTwin.initial_state`."""
    uc = min(max(u[0], params[14]), params[15])
    pc = min(max(u[1], params[16]), params[17])
    a = params[1]
    v0 = state[0]
    v = a * v0 + (1.0 - a) * uc
    if params[0] == 1:
        r = params[20]
        w = params[21]
        xv = 0.0
        for i in range(r.shape[0]):
            si = play_step(v, r[i], state[7 + i])
            state[7 + i] = si
            xv += w[i] * si
    else:
        h = bw_step(state[1], v - v0, params[3], params[4], params[5])
        state[1] = h
        xv = params[2] * v - h
    d_f = params[6]
    hf = bw_step(state[2], pc - state[3], params[7], params[8], params[9])
    q = xv * (1.0 - params[10] * pc) - (d_f * pc - hf)
    ad = params[11]
    bd = params[12]
    x0 = state[4]
    x1 = state[5]
    x2 = state[6]
    state[4] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * q
    state[5] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * q
    state[6] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * q
    state[0] = v
    state[2] = hf
    state[3] = pc
