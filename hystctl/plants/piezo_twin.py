"""Simulated piezo stack under voltage and load: the piezo paper's device under test, in um.

The paper's device under test is the P-841.6 stack (a ~90 um stack at 100 V, so the 44.5 um
that Table 2's classical PI gives at 50 V, and Fig. 8's 10 -> 46 um triangle, are
micrometres of it). Its Table 1 lists the *load* actuator (PSt150/7/20 VS12: 19 um stroke,
60 N/um); the twin borrows from that table only what the paper gives of nothing else (the
stiffness of eq. 1 and the input limits), as documented priors (``docs/piezo_twin.md``).

Signal chain per sample ``k`` (``Ts = dt``, 0.1 ms in the experiments)::

    U(k)  = clip(u(k), u_min, u_max) V,  P(k) = clip(F(k), F_min, F_max) N    limits
    v     : v(k+1) = a v(k) + (1 - a) U(k),  a = exp(-2 pi f_amp Ts)        amplifier (exact
                                                                              ZOH, 1st order)
    x_v   = d v + G_v[v] - G_v[rest]                                          voltage hysteresis
    x_F   = -d_F ((1 - alpha_F) P + alpha_F (G_F[P] - G_F[rest]))             load through the
                                                                              stiffness, eq. 1
    q     = x_v (1 - c_uF P) + x_F                                            coupling: the load
                                                                              changes the gain
    creep : tau_c x_c' = q - x_c,  q_c = (1 - kappa) q + kappa x_c            slow creep
    mode  : p'' + 2 zeta w p' + w^2 p = w^2 q_c,  w = 2 pi f_mode             mechanical mode
    y(k)  = p(k) + sigma n_1(k)                                               displacement sensor
    F_m(k) = P(k-1) + sigma_F n_2(k)                                          load cell

``G_v`` and ``G_F`` are discrete Preisach operators (:mod:`hystctl.models.preisach`, eqs.
P1-P3, hysterons switching linearly across their band) on the whole admissible range, so the
twin has return-point memory and wiping-out: a periodic input gives a periodic output after
its first cycle (Mayergoyz 1991, ch. 1), as a real stack's minor loops close. Their densities
are *not* a Prandtl–Ishlinskii model's: a PI model is the Preisach model whose density depends
on the half-width ``r = (alpha - beta) / 2`` of a hysteron alone; here it depends on its centre
``c = (alpha + beta) / 2`` too (:func:`preisach_density`)::

    mu(r, c) = A exp(-r / w) exp(-(c - c_0)^2 / (2 s^2))        (per V^2; cell area h^2)

so that identifying PI-type models on the twin is a test, not a tautology. The voltage
density's ``A, w, c_0, s`` are fitted to the paper (``scripts/calibrate_piezo_twin.py``); the
load's are priors (its share ``alpha_F`` of the elastic compression, its width, centred at 0).

The displacement output is named ``y`` as every plant's (``data.csv``'s ``t, r, u, y``,
``docs/parts.md``); it is the paper's ``z``, which the docstrings keep for the paper's equations.

``d_F = 1 / k_stiff``. The linear stages are an exact ZOH discretization
(:func:`hystctl.plants.dea_twin.twin_matrices`, the DEA twin's creep + mode stage), so the
twin's only approximation is that ``q`` is taken at the end of each sample and held over it.
The outputs are read before the inputs of sample ``k`` act (no feed-through).

``hysteresis="table2_pi"`` replaces the voltage Preisach stage and ``d`` by the piezo paper's
Table 2 classical PI model (``x_v = sum_i w_i p_{r_i}[v]``, eq. 5): with the amplifier, the
creep, the mode, the load and the noise switched off (``amp_hz``/``mode_hz`` null, the rest 0)
the twin *is* that model, on which a classical identification must recover the published
weights.

The step exists twice: compiled (:func:`piezo_output`,
:func:`piezo_update`) and in plain Python (:meth:`PiezoTwin.output`,
:meth:`PiezoTwin.update`, numpy over the hysterons of one sample), tested against
each other. Parameters and how they were chosen:
``docs/piezo_twin.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.loop.compiled import CompiledPlant
from hystctl.models.base import Signal
from hystctl.models.preisach import (
    demagnetized,
    levels_of,
    n_hysterons,
    preisach_states,
)
from hystctl.models.preisach_banded import AUX, BLOCK_REFRESH, band_of, banded_step_at, banded_sums
from hystctl.operators import play_step
from hystctl.plants.base import Plant, check_dt
from hystctl.plants.dea_twin import twin_matrices

#: the displacement unit: micrometres of the device under test (P-841.6)
UNIT = "um"

#: the classical PI model of the piezo paper's Table 2: (thresholds [V], weights [um/V])
TABLE2_PI = (
    (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0),
    (0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367),
)

__all__ = ["PiezoTwin", "piezo_output", "piezo_update", "preisach_density", "poled",
           "TABLE2_PI", "HYSTERESIS", "UNIT", "PRIORS", "PreisachStage"]


#: voltage hysteresis stages of the twin
HYSTERESIS = ("preisach", "table2_pi")

#: parameters that are documented priors, not fitted: name -> source
PRIORS = {
    "u_min": "PSt150/7/20 VS12 (the paper's load actuator, Table 1's device): -30..150 V",
    "u_max": "PSt150/7/20 VS12 (the paper's load actuator, Table 1's device): -30..150 V",
    "stiffness": "the paper's Table 1 (60 N/um, of the load actuator PSt150) and eq. 1",
    "F_min": "prior: the load actuator's range at 60 N/um times its 19 um stroke (Table 1), "
             "rounded to +-100 N",
    "F_max": "prior: as F_min",
    "alpha_F": "prior: load hysteresis ~15 % of the elastic compression",
    "load_width": "prior: load hysteron half-widths ~20 N",
    "load_spread": "prior: load hysterons centred at 0 N, spread 60 N",
    "coupling": "prior: 60 N lowers the voltage stroke by 1.8 %",
    "creep_fraction": "prior: no creep",
    "noise_std": "prior: 20 nm sensor noise",
    "load_noise_std": "prior: 0.1 N load-cell noise",
}

# state layout: v, P_prev, x_c, p, p', the Table 2 play states, the voltage hysterons, the
# load hysterons, then the two stages' caches (voltage, load;
# hystctl.models.preisach_banded.banded_step: a band of -1 is no cache)
_V, _PP, _X = 0, 1, slice(2, 5)
_S0 = 5
_NPLAY = len(TABLE2_PI[0])
_G0 = _S0 + _NPLAY


def preisach_density(lo: float, hi: float, n_levels: int, amplitude: float, width: float,
                     centre: float, spread: float) -> np.ndarray:
    """Hysteron weights ``mu_ij = A h^2 e^{-r/w} e^{-(c - c_0)^2 / (2 s^2)}`` (module docstring).

    Parameters
    ----------
    lo, hi : float
        The grid's input range (V or N); ``n_levels`` bands of width ``h``.
    amplitude : float
        ``A``, output units per input unit squared.
    width : float
        ``w``: the half-widths' decay, input units.
    centre, spread : float
        ``c_0``, ``s``: where the hysterons' centres lie, input units.

    Returns
    -------
    ndarray, shape (K (K + 1) / 2,)
        Weights in :func:`hystctl.models.preisach.hysteron_index` order (the diagonal cells,
        half a cell each, get half the weight).
    """
    L = levels_of(lo, hi, n_levels)
    h = (hi - lo) / n_levels
    ii, jj = np.tril_indices(n_levels)
    r = 0.5 * (L[ii] - L[jj])
    c = 0.5 * (L[ii] + L[jj])
    w = amplitude * h * h * np.exp(-r / width) * np.exp(-0.5 * ((c - centre) / spread) ** 2)
    w[ii == jj] *= 0.5
    return w


def poled(lo: float, hi: float, n_levels: int) -> np.ndarray:
    """Hysteron states at rest after poling: from the demagnetized state about 0 to the
    range's top ``hi`` and back to 0 (every hysteron with ``beta < 0`` on), shape (m,).

    A stack at rest has been driven before (poled, then cycled); it sits on a descending
    branch at 0 V, not in the demagnetized state no drive leaves.
    """
    g = demagnetized(lo, hi, n_levels, 1.0, 0.0)
    _, g = preisach_states(np.array([hi, 0.0]), lo, (hi - lo) / n_levels, 1.0, g, n_levels)
    return g


@dataclass(frozen=True)
class PreisachStage:
    """One Preisach stage: grid, weights, the demagnetized rest state and its output."""

    lo: float
    h: float
    n_levels: int
    w: np.ndarray
    rest: np.ndarray
    rest_out: float
    ii: np.ndarray = field(repr=False)
    jj: np.ndarray = field(repr=False)

    @classmethod
    def make(cls, lo, hi, n_levels, amplitude, width, centre, spread):
        w = preisach_density(lo, hi, n_levels, amplitude, width, centre, spread)
        rest = poled(lo, hi, n_levels)
        ii, jj = np.tril_indices(n_levels)
        return cls(float(lo), (hi - lo) / n_levels, int(n_levels), w, rest,
                   float(w @ rest), ii, jj)

    def step_py(self, x: float, g: np.ndarray) -> tuple[float, np.ndarray]:
        """Eqs. P2, P3, P1 (transition 1) in numpy: the output less the rest's, new states."""
        rho = np.clip((x - self.lo) / self.h - np.arange(self.n_levels), 0.0, 1.0)
        g = np.maximum(rho[self.ii], np.minimum(rho[self.jj], g))
        return float(self.w @ g) - self.rest_out, g

    def cache_py(self, x: float, g: np.ndarray, last: list[float]) -> list[float]:
        """The compiled step's cache after a sample ``x`` that left the states ``g``, the
        cache before it ``last``: ``[band, block sum, ramp, row sum, column sum, band changes
        since the block was summed afresh, L_r, j_r, F_r, L_c, c, F_c]``
        (:func:`hystctl.models.preisach_banded.banded_step`; the sums afresh here; only the
        band when it is -1). Row ``p`` (``j < p``) ends in a run of states equal to its last,
        ``L_r``, from ``j_r`` on, ``F_r`` the weighted sum before it; column ``p`` (``i > p``)
        starts with ``c`` states equal to its first, ``L_c``, ``F_c`` the weighted sum of the
        rest; ``j_r = -1`` (``c = -1``, levels and sums 0) for a row (column) that was not
        non-increasing when the band was entered."""
        p = band_of(float(x), self.lo, self.h, self.n_levels)
        if p < 0:
            return [-1.0] + [0.0] * (AUX - 1)
        prev, count = int(last[0]), last[5]
        if p != prev:
            count = 0.0 if prev < 0 or count >= BLOCK_REFRESH - 1 else count + 1.0
        ii, jj, w = self.ii, self.jj, self.w
        block = (ii > p) & (jj < p)
        row = (ii == p) & (jj < p)
        col = (jj == p) & (ii > p)
        ramp = min(max((float(x) - self.lo) / self.h - p, 0.0), 1.0)  # eq. P2, as step_py
        gr, wr = g[row], w[row]  # row p in j order
        gc, wc = g[col], w[col]  # column p in i order
        runs = []
        for vals, wts, shortcut, at_end in ((gr, wr, last[7], True), (gc, wc, last[10], False)):
            if p == prev and shortcut < 0 or np.any(np.diff(vals) > 0):
                runs += [0.0, -1.0, 0.0]  # not non-increasing: no shortcut in this band
            elif vals.size == 0:
                runs += [0.0, 0.0, 0.0]
            else:
                level = vals[-1] if at_end else vals[0]
                same = vals == level
                # the run's length: at the row's end, at the column's top
                k = vals.size if same.all() else int(np.argmin(same[::-1] if at_end else same))
                if at_end:
                    runs += [float(level), float(vals.size - k), float(wts[:-k] @ vals[:-k])]
                else:
                    runs += [float(level), float(k), float(wts[k:] @ vals[k:])]
        return [float(p), float(w[block] @ g[block]), ramp, float(w[row] @ g[row]),
                float(w[col] @ g[col]), count, *runs]


@dataclass
class PiezoTwin(Plant):
    """Piezo stack with amplifier, Preisach voltage and load hysteresis, coupling, creep, mode.

    Attributes
    ----------
    hysteresis : {"preisach", "table2_pi"}
        The voltage hysteresis stage (module docstring).
    u_min, u_max : float
        Admissible voltage in V (a documented prior, :data:`PRIORS`).
    F_min, F_max : float
        Admissible load in N (compressive positive).
    amp_hz : float or None
        Cutoff of the amplifier's first-order roll-off in Hz (None: ideal amplifier).
    d : float
        Reversible voltage gain, um / V.
    hyst_gain, hyst_width, hyst_centre, hyst_spread : float
        The voltage density's ``A`` [um / V^2], ``w``, ``c_0``, ``s`` [V]
        (:func:`preisach_density`).
    levels : int
        Bands of the voltage grid over ``[u_min, u_max]``.
    stiffness : float
        N per um (eq. 1); the load compresses the stack by ``P / stiffness``.
    alpha_F : float
        The hysteretic share of the load's compression.
    load_width, load_spread : float
        The load density's ``w`` and ``s`` [N] (centred at 0 N).
    load_levels : int
        Bands of the load grid over ``[F_min, F_max]``.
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

    hysteresis: str = "preisach"
    u_min: float = -30.0
    u_max: float = 150.0
    F_min: float = -100.0
    F_max: float = 100.0
    amp_hz: float | None = 406.457
    d: float = 0.53801
    hyst_gain: float = 0.02926
    hyst_width: float = 15.1444
    hyst_centre: float = 0.19123
    hyst_spread: float = 34.6731
    levels: int = 90
    stiffness: float = 60.0
    alpha_F: float = 0.15
    load_width: float = 20.0
    load_spread: float = 60.0
    load_levels: int = 40
    coupling: float = 3e-4
    creep_fraction: float = 0.0
    creep_tau: float = 0.05
    mode_hz: float | None = 759.622
    mode_zeta: float = 0.21837
    noise_std: float = 0.02
    load_noise_std: float = 0.1

    _FLOATS: ClassVar[tuple[str, ...]] = (
        "u_min", "u_max", "F_min", "F_max", "d", "hyst_gain", "hyst_width", "hyst_centre",
        "hyst_spread", "stiffness", "alpha_F", "load_width", "load_spread", "coupling",
        "creep_fraction", "creep_tau", "mode_zeta", "noise_std", "load_noise_std")

    def __post_init__(self) -> None:
        if self.hysteresis not in HYSTERESIS:
            raise InputError(f"piezo_twin.hysteresis: {self.hysteresis!r} is not valid; use "
                             f"{' or '.join(HYSTERESIS)}")
        for name in self._FLOATS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"piezo_twin.{name}: expected a finite number, got {v!r}")
            setattr(self, name, float(v))
        for name in ("levels", "load_levels"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 2 <= v <= 400:
                raise InputError(f"piezo_twin.{name}: expected a whole number of bands in "
                                 f"2..400, got {v!r}")
        if not self.u_min < self.u_max:
            raise InputError(f"piezo_twin: need u_min < u_max (V), got {self.u_min}, {self.u_max}")
        if not self.F_min < self.F_max:
            raise InputError(f"piezo_twin: need F_min < F_max (N), got {self.F_min}, {self.F_max}")
        for name in ("d", "hyst_width", "hyst_spread", "stiffness", "load_width",
                     "load_spread", "creep_tau", "mode_zeta"):
            if getattr(self, name) <= 0:
                raise InputError(f"piezo_twin.{name}: must be > 0, got {getattr(self, name)}")
        if self.hyst_gain < 0:
            raise InputError(f"piezo_twin.hyst_gain: must be >= 0 (a Preisach density), got "
                             f"{self.hyst_gain}")
        if not 0.0 <= self.alpha_F < 1.0:
            raise InputError(f"piezo_twin.alpha_F: must be in [0, 1), got {self.alpha_F}")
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
        self._stages = (
            PreisachStage.make(self.u_min, self.u_max, self.levels, self.hyst_gain, self.hyst_width,
                        self.hyst_centre, self.hyst_spread),
            # the load's density normalized to a mean slope of 1 over its range
            PreisachStage.make(self.F_min, self.F_max, self.load_levels, 1.0, self.load_width, 0.0,
                        self.load_spread),
        )
        wf = self._stages[1]
        scale = (self.F_max - self.F_min) / float(wf.w.sum())
        self._stages = (self._stages[0],
                        PreisachStage(wf.lo, wf.h, wf.n_levels, wf.w * scale, wf.rest,
                                      wf.rest_out * scale, wf.ii, wf.jj))
        # the banded step's tables of both stages, once per twin (a loop in Python over the
        # hysterons: taken per call they cost about 4 ms, 4 ns a sample of a 1M-sample run)
        self._banded = tuple(banded_sums(st.w, st.n_levels) for st in self._stages)

    @property
    def stages(self) -> tuple:
        """The voltage and the load Preisach stages (grid, weights, rest state; ``step_py``)."""
        return self._stages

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
        for name in ("hysteresis", "amp_hz", "mode_hz", *self._FLOATS):
            v = getattr(self, name)
            d[name] = v if v is None or isinstance(v, str) else float(v)
        d["levels"], d["load_levels"] = int(self.levels), int(self.load_levels)
        return d

    def _offsets(self) -> tuple[int, int]:
        """State offsets of the voltage and the load hysterons."""
        return _G0, _G0 + n_hysterons(self.levels)

    def initial_state(self) -> np.ndarray:
        """At rest: linear stages at 0, plays at 0 (eq. 4's ``y(0)``), hysterons demagnetized
        about 0 V and 0 N.

        Layout: ``[v, P_prev, x_c, p, p', s_1..s_7, voltage hysterons, load hysterons,
        voltage cache (12), load cache (12)]``: the caches of the compiled Preisach steps
        (:func:`hystctl.models.preisach_banded.banded_step`), band -1 (none) at rest. A state whose
        hysterons are set by hand must set both bands to -1 too (entries ``-24`` and ``-12``):
        the caches hold sums of the hysterons they were taken from.
        """
        sv, sf = self._stages
        none = [-1.0] + [0.0] * (AUX - 1)
        return np.concatenate([np.zeros(_G0), sv.rest, sf.rest, none, none])

    def amp_coefficient(self, dt: float) -> float:
        """``a = exp(-2 pi f_amp dt)`` (0 without the amplifier stage)."""
        return 0.0 if self.amp_hz is None else math.exp(-2.0 * math.pi * self.amp_hz * dt)

    def matrices(self, dt: float):
        """Exact ZOH ``(Ad, Bd, C)`` of the creep + mode stage (the DEA twin's)."""
        return twin_matrices(float(check_dt(dt)), self.creep_fraction, self.creep_tau,
                             None if self.mode_hz is None else float(self.mode_hz),
                             self.mode_zeta)

    def compiled(self, dt: float) -> CompiledPlant:
        """The compiled steps with this twin's parameters at ``dt``."""
        ad, bd, c = self.matrices(dt)
        sv, sf = self._stages
        ov, of = self._offsets()
        params = (
            1 if self.hysteresis == "table2_pi" else 0,
            self.amp_coefficient(dt),
            self.d, 1.0 / self.stiffness, self.alpha_F,
            sv.lo, sv.h, sv.n_levels, sv.w, sv.rest_out, ov,
            sf.lo, sf.h, sf.n_levels, sf.w, sf.rest_out, of,
            self.coupling, ad, bd, c,
            self.u_min, self.u_max, self.F_min, self.F_max,
            self.noise_std, self.load_noise_std,
            np.array(TABLE2_PI[0]), np.array(TABLE2_PI[1]),
            self._banded[0], self._banded[1],
            of + sf.w.shape[0],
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
        v = a * float(state[_V]) + (1.0 - a) * uc
        ov, of = self._offsets()
        sv, sf = self._stages
        s = [float(x) for x in state[_S0:_G0]]
        oa = of + sf.w.shape[0]
        gv = np.array(state[ov:of], dtype=float)
        cache = [float(x) for x in state[oa:oa + 2 * AUX]]
        if self.hysteresis == "table2_pi":
            # piezo eq. 4 for each operator, eq. 5 for the sum
            s = [max(v - ri, min(v + ri, si)) for ri, si in zip(TABLE2_PI[0], s, strict=True)]
            xv = sum(wi * si for wi, si in zip(TABLE2_PI[1], s, strict=True))
        else:
            hv, gv = sv.step_py(v, gv)
            xv = self.d * v + hv
            cache[:AUX] = sv.cache_py(v, gv, cache[:AUX])
        hf, gf = sf.step_py(pc, np.array(state[of:oa], dtype=float))
        cache[AUX:] = sf.cache_py(pc, gf, cache[AUX:])
        d_f = 1.0 / self.stiffness
        q = xv * (1.0 - self.coupling * pc) - d_f * ((1.0 - self.alpha_F) * pc
                                                      + self.alpha_F * hf)
        x = [float(val) for val in state[_X]]
        xn = [sum(ad[i][j] * x[j] for j in range(3)) + bd[i] * q for i in range(3)]
        return np.concatenate([[v, pc, *xn, *s], gv, gf, cache])


@njit(inline="always", cache=True)
def piezo_output(state, params, noise, k, y):
    """Compiled output: ``y = [y, F_m]``, displacement and measured load (module docstring)."""
    c = params[20]
    y[0] = c[0] * state[2] + c[1] * state[3] + c[2] * state[4] + params[25] * noise[k, 0]
    y[1] = state[1] + params[26] * noise[k, 1]


@njit(inline="always", cache=True)
def piezo_update(u, state, params):
    """Compiled update (module docstring); ``state`` as :meth:`PiezoTwin.initial_state`."""
    uc = min(max(u[0], params[21]), params[22])
    pc = min(max(u[1], params[23]), params[24])
    a = params[1]
    v = a * state[0] + (1.0 - a) * uc
    nv = params[7]
    ov = params[10]
    of = params[16]
    nf = params[13]
    oa = params[31]
    # the load stage before the voltage stage (the two are independent; measured in the
    # piezo loop: 3-5 ns a sample less than the other order, the same numbers)
    hf = banded_step_at(pc, params[11], params[12], 1.0, params[14], 0.0, state, of, state,
                        oa + AUX, params[30], nf) - params[15]
    if params[0] == 1:
        r = params[27]
        w = params[28]
        xv = 0.0
        for i in range(r.shape[0]):
            si = play_step(v, r[i], state[5 + i])
            state[5 + i] = si
            xv += w[i] * si
    else:
        xv = params[2] * v + banded_step_at(v, params[5], params[6], 1.0, params[8], 0.0,
                                            state, ov, state, oa, params[29], nv) - params[9]
    q = xv * (1.0 - params[17] * pc) - params[3] * ((1.0 - params[4]) * pc + params[4] * hf)
    ad = params[18]
    bd = params[19]
    x0 = state[2]
    x1 = state[3]
    x2 = state[4]
    state[2] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * q
    state[3] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * q
    state[4] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * q
    state[0] = v
    state[1] = pc
