"""Simulated dielectric elastomer actuator (the DEA paper's conical DEA), the default plant.

Signal chain per sample ``k`` (``Ts`` = ``dt``, 1 ms in the paper)::

    U(k)   = clip(u(k), 0.5, 3.5) kV               amplifier output (dSPACE signal x 2000),
                                                     kept in the paper's 0.5–3.5 kV window
    V_n(k) = (U(k) - 0.5 kV) / 3 kV                 normalized voltage
    h(k)   : MPIM(h)(k) = V_n(k)                    hysteresis = exact inverse of the MPIM
                                                     (DEA eq. 4; by default the internal
                                                     MPIM whose identification is Table I)
    creep  : tau_c x_c' = h - x_c                    slow first-order creep
             q = (1 - kappa) h + kappa x_c           (fraction kappa of the response)
    mode   : p'' + 2 zeta w p' + w^2 p = w^2 q       lightly damped mode, unit DC gain
    y(k)   = y_range * (p(k) + sigma * n(k)) mm      laser sensor with white noise n ~ N(0, 1)

The MPIM of the paper is identified in the inverse direction (displacement -> voltage), so the
physical hysteresis of the twin is its inverse, computed each sample by the compiled exact
solve :func:`hystctl.inverse.kernels.solve_step_near` (``MPIM(h) = V_n`` to rounding, any
history: the inverse series of the MPIM's piece next to the previous sample's ``h``, else the
piece walk of :func:`hystctl.inverse.kernels.solve_step`).

The per-sample step exists twice: compiled (:func:`twin_output`, :func:`twin_update`, what
every loop runs) and in plain Python (:meth:`DEATwin.output`, :meth:`DEATwin.update`, with its
own bracketed Newton inverse of the MPIM: the independent reference the compiled one is tested
against, to 1e-12).

Discretization
--------------
Creep and mode form one linear system ``x' = A x + B h`` with ``x = (x_c, p, p')`` and output
``p``; it is discretized *exactly* for a zero-order-hold input (``h`` constant over a sample,
as the dSPACE DAC holds it): ``[[Ad, Bd], [0, 1]] = expm([[A, B], [0, 0]] Ts)``
(:func:`scipy.linalg.expm`). Without the mode (``mode_hz=None``) the output is the creep
stage delayed by one sample, ``y(k) = q(k-1)``, so the twin never has a direct feed-through:
the measurement ``y(k)`` is taken before ``u(k)`` acts, and the closed loop is causal.

All parameters, their values and how they were calibrated: ``docs/twin.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.inverse.kernels import solve_step_near
from hystctl.loop.compiled import CompiledPlant
from hystctl.models import MPIM, Signal
from hystctl.plants.base import Plant, check_dt
from hystctl.units import Normalization

__all__ = ["DEATwin", "INTERNAL_MPIM", "twin_matrices", "general_matrices", "twin_output",
           "twin_update", "twin_output_n", "twin_update_n", "STATE_X", "STATE_H"]

#: The twin's internal MPIM (normalized displacement -> normalized voltage, DEA eq. 4), whose
#: exact inverse is its hysteresis. Not Table I: Table I is what the paper *identified* on its
#: creeping actuator, so this is the model for which the paper's identification procedure
#: (experiments/dea/identify.yaml: the eq. 1 staircases, their stable region, the fit), run on
#: the default twin, returns Table I (every identifiable parameter within 2e-4). Fitted by
#: fixed point in scripts/calibrate_twin.py for the default creep, mode and noise below
#: (docs/twin.md); ``--check`` recomputes it and fails when these numbers move. a1 is Table
#: I's (only g2 + a1 is identifiable).
INTERNAL_MPIM = MPIM(
    thresholds=np.array([0.0, 0.1, 0.2, 0.4, 0.9]),
    weights=np.array([-0.7243, 0.0394369150515773, -0.135099769906177, 0.01499357218266835,
                      0.027782783205701263]),
    poly=np.array([-0.24459342663305572, 1.9489460910457665, 0.0337303717859527]),
    direction="inverse",
    input=Signal("y", "normalized displacement"),
    output=Signal("V", "normalized voltage"),
    notes="DEA twin internal MPIM: identified, it gives Table I (scripts/calibrate_twin.py)",
)

#: plant-state layout: ``state[0:3]`` linear states, ``state[3]`` last hysteresis output
#: (the solve's start guess), ``state[4:]`` MPIM operator states
STATE_X = slice(0, 3)
STATE_H = 3


@dataclass
class DEATwin(Plant):
    """Simulated conical DEA: amplifier, saturation, MPIM-inverse hysteresis, creep, mode, noise.

    Attributes
    ----------
    model : MPIM
        Inverse-direction MPIM (normalized displacement -> normalized voltage) whose exact
        inverse is the twin's hysteresis; default :data:`INTERNAL_MPIM` (the model whose
        identification returns Table I; :data:`hystctl.models.TABLE_I` gives the twin whose
        hysteresis *is* Table I).
    u_min, u_max : float
        Saturation of the applied voltage in kV (paper: 0.5 and 3.5 kV).
    amp_gain : float
        Amplifier gain (TREK 20/20C-HS: 2000 V/V); only converts ``u`` to the dSPACE
        control signal ``u * 1000 / amp_gain`` in V for the data files.
    u_zero, u_span : float
        Voltage normalization in kV: ``V_n = (U - u_zero) / u_span``.
    y_range : float
        Displacement of one normalized unit in mm (the calibration response's range).
    creep_fraction : float
        ``kappa``: the part of the quasi-static response that arrives by creep (0–1).
    creep_tau : float
        ``tau_c``: creep time constant in s.
    mode_hz : float or None
        Natural frequency of the mode in Hz (``None``: no mode).
    mode_zeta : float
        Damping ratio of the mode.
    mode2_hz, mode2_zeta, mode2_fraction : float
        An optional second mode in parallel with the first (``None``: none): the fraction
        ``mode2_fraction`` of the creep stage's output goes through it, the rest through the
        first mode (both with unit DC gain). DEA Fig. 4 reports two resonances (1.5 and 3 Hz);
        ``docs/twin.md`` says what such a twin gives.
    creep2_fraction, creep2_tau : float
        An optional second creep branch in parallel with the first (``creep2_fraction`` 0:
        none): a fraction ``kappa_2`` of the quasi-static response arrives through a first-order
        lag of ``creep2_tau`` s, ``q = (1 - kappa - kappa_2) h + kappa x_c + kappa_2 x_c2``
        (a creep with two time constants; with a short one, a rate-dependent viscoelastic
        branch). Needs the mode.
    lag_tau : float
        First-order lag of the output in s after the mode (0: none; amplifier or sensor
        bandwidth, ``tau_l z' = p - z``, ``y = z``). Needs the mode.
    noise_std : float
        Standard deviation of the sensor noise as a fraction of ``y_range`` (0.0016 = 0.16 %).

    The defaults are the calibrated values (``scripts/calibrate_twin.py``, docs/twin.md): the
    internal MPIM by fixed point on Table I; creep 10 % with 5 s and mode 5.0 Hz with damping
    0.10, together on Table II's DIHC column (e_rms and e_m); noise 0.05 % of the range on its
    0.1 Hz DIHC+PI cell.
    """

    kind: ClassVar[str] = "dea_twin"
    inputs: ClassVar[tuple[Signal, ...]] = (Signal("u", "kV"),)
    outputs: ClassVar[tuple[Signal, ...]] = (Signal("y", "mm"),)
    n_noise: ClassVar[int] = 1

    model: MPIM = field(default_factory=lambda: INTERNAL_MPIM)
    u_min: float = 0.5
    u_max: float = 3.5
    amp_gain: float = 2000.0
    u_zero: float = 0.5
    u_span: float = 3.0
    y_range: float = 5.0
    creep_fraction: float = 0.10
    creep_tau: float = 5.0
    mode_hz: float | None = 5.0
    mode_zeta: float = 0.10
    mode2_hz: float | None = None
    mode2_zeta: float = 0.1
    mode2_fraction: float = 0.0
    creep2_fraction: float = 0.0
    creep2_tau: float = 1.0
    lag_tau: float = 0.0
    noise_std: float = 0.0005

    def __post_init__(self) -> None:
        if not isinstance(self.model, MPIM):
            raise InputError(
                f"dea_twin.model: expected an MPIM (kind 'mpim'), got {type(self.model).__name__}"
            )
        lo, hi = 0.0, 1.0
        slope = self.model.min_slope(lo - 0.1, hi + 0.1)
        if slope <= 0:
            raise InputError(
                f"dea_twin.model: the MPIM is not increasing on [{lo - 0.1}, {hi + 0.1}] for every "
                f"history (smallest slope {slope:.4g}); its inverse would not be unique"
            )
        for name in ("u_min", "u_max", "amp_gain", "u_zero", "u_span", "y_range", "creep_tau"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not np.isfinite(v):
                raise InputError(f"dea_twin.{name}: expected a finite number, got {v!r}")
        if not self.u_min < self.u_max:
            raise InputError(f"dea_twin: need u_min < u_max (kV), got {self.u_min}, {self.u_max}")
        for name in ("amp_gain", "u_span", "y_range", "creep_tau"):
            if getattr(self, name) <= 0:
                raise InputError(f"dea_twin.{name}: must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.creep_fraction < 1.0:
            raise InputError(
                f"dea_twin.creep_fraction: must be in [0, 1), got {self.creep_fraction}"
            )
        if self.mode_hz is not None and not (np.isfinite(self.mode_hz) and self.mode_hz > 0):
            raise InputError(f"dea_twin.mode_hz: must be > 0 Hz or null, got {self.mode_hz}")
        if not (np.isfinite(self.mode_zeta) and self.mode_zeta > 0):
            raise InputError(f"dea_twin.mode_zeta: must be > 0, got {self.mode_zeta}")
        if self.mode2_hz is not None:
            if self.mode_hz is None:
                raise InputError("dea_twin.mode2_hz: a second mode needs the first (mode_hz)")
            if not (np.isfinite(self.mode2_hz) and self.mode2_hz > 0):
                raise InputError(f"dea_twin.mode2_hz: must be > 0 Hz or null, got "
                                 f"{self.mode2_hz}")
            if not (np.isfinite(self.mode2_zeta) and self.mode2_zeta > 0):
                raise InputError(f"dea_twin.mode2_zeta: must be > 0, got {self.mode2_zeta}")
            if not 0.0 < self.mode2_fraction < 1.0:
                raise InputError(f"dea_twin.mode2_fraction: must be in (0, 1), got "
                                 f"{self.mode2_fraction}")
        if not (isinstance(self.creep2_fraction, int | float)
                and 0.0 <= self.creep2_fraction < 1.0 - self.creep_fraction):
            raise InputError(f"dea_twin.creep2_fraction: must be in [0, 1 - creep_fraction), got "
                             f"{self.creep2_fraction!r}")
        if not (isinstance(self.creep2_tau, int | float) and np.isfinite(self.creep2_tau)
                and self.creep2_tau > 0):
            raise InputError(f"dea_twin.creep2_tau: must be > 0 s, got {self.creep2_tau!r}")
        if not (isinstance(self.lag_tau, int | float) and np.isfinite(self.lag_tau)
                and self.lag_tau >= 0):
            raise InputError(f"dea_twin.lag_tau: must be >= 0 s, got {self.lag_tau!r}")
        if (self.creep2_fraction > 0 or self.lag_tau > 0) and self.mode_hz is None:
            raise InputError("dea_twin: a second creep branch or an output lag needs the mode "
                             "(mode_hz)")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise InputError(f"dea_twin.noise_std: must be >= 0, got {self.noise_std}")

    # -- Plant interface -------------------------------------------------------------------
    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{"u": (u_min, u_max)}`` in kV: the admissible amplifier output."""
        return {"u": (float(self.u_min), float(self.u_max))}

    @property
    def normalization(self) -> Normalization:
        """``V_n = (U - u_zero)/u_span``, ``y_n = y / y_range``."""
        return Normalization(self.u_zero, self.u_span, 0.0, self.y_range)

    def rest_input(self) -> np.ndarray:
        """At rest at ``u_min`` (0.5 kV, the lowest actuated voltage)."""
        return np.array([float(self.u_min)])

    def derived_columns(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The paper's normalized units: ``r_n`` (with a reference), ``u_n``, ``y_n``."""
        nz = self.normalization
        out = {}
        if "r" in columns:
            out["r_n"] = nz.y_to_n(columns["r"])
        out["u_n"] = nz.u_to_n(columns["u"])
        out["y_n"] = nz.y_to_n(columns["y"])
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters, units in the keys' docs (kV, mm, s, Hz)."""
        return {
            "kind": self.kind,
            "model": self.model.to_dict(),
            "u_min": float(self.u_min),
            "u_max": float(self.u_max),
            "amp_gain": float(self.amp_gain),
            "u_zero": float(self.u_zero),
            "u_span": float(self.u_span),
            "y_range": float(self.y_range),
            "creep_fraction": float(self.creep_fraction),
            "creep_tau": float(self.creep_tau),
            "mode_hz": None if self.mode_hz is None else float(self.mode_hz),
            "mode_zeta": float(self.mode_zeta),
            "mode2_hz": None if self.mode2_hz is None else float(self.mode2_hz),
            "mode2_zeta": float(self.mode2_zeta),
            "mode2_fraction": float(self.mode2_fraction),
            "creep2_fraction": float(self.creep2_fraction),
            "creep2_tau": float(self.creep2_tau),
            "lag_tau": float(self.lag_tau),
            "noise_std": float(self.noise_std),
        }

    @property
    def _general(self) -> bool:
        """Whether the linear stage has more than creep and one mode (the ``_n`` kernels)."""
        return self.mode2_hz is not None or self.creep2_fraction > 0 or self.lag_tau > 0

    @property
    def n_linear(self) -> int:
        """Linear states: creep and mode (3), plus 2 for a second mode, 1 for a second creep
        branch and 1 for an output lag."""
        return (3 + (2 if self.mode2_hz is not None else 0) + (1 if self.creep2_fraction > 0
                else 0) + (1 if self.lag_tau > 0 else 0))

    def initial_state(self) -> np.ndarray:
        """At rest at ``u_zero``: linear states 0, hysteresis 0, operator states 0 (DEA eq. 3).

        Layout: ``[x_c, p, p', h, s_1..s_m]`` (:data:`STATE_X`, :data:`STATE_H`) for one mode;
        with more linear states (a second mode, creep branch or lag: :meth:`matrices`)
        ``[x (n), h, s_1..s_m, w_1..w_n]`` (``w``: scratch of the compiled step, not a state).
        """
        if not self._general:
            return np.zeros(4 + self.model.n_operators)
        n = self.n_linear
        return np.zeros(2 * n + 1 + self.model.n_operators)

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ZOH discretization ``(Ad (n, n), Bd (n,), C (n,))`` at sample time ``dt`` s."""
        second = None if self.mode2_hz is None else (
            float(self.mode2_hz), float(self.mode2_zeta), float(self.mode2_fraction))
        if self.creep2_fraction > 0 or self.lag_tau > 0:
            return general_matrices(
                float(check_dt(dt)),
                ((float(self.creep_fraction), float(self.creep_tau)),
                 (float(self.creep2_fraction), float(self.creep2_tau))),
                float(self.mode_hz), float(self.mode_zeta), second, float(self.lag_tau))
        return twin_matrices(
            float(check_dt(dt)),
            float(self.creep_fraction),
            float(self.creep_tau),
            None if self.mode_hz is None else float(self.mode_hz),
            float(self.mode_zeta),
            second,
        )

    def compiled(self, dt: float) -> CompiledPlant:
        """:func:`twin_output` and :func:`twin_update` with this twin's parameters at ``dt``."""
        ad, bd, c = self.matrices(dt)
        g1, g2, g3 = (float(x) for x in self.model.poly)
        params = (
            np.ascontiguousarray(self.model.thresholds),
            np.ascontiguousarray(self.model.weights),
            g1, g2, g3, ad, bd, c,
            float(self.u_min), float(self.u_max), float(self.u_zero), float(self.u_span),
            float(self.noise_std), float(self.y_range), 1.0 / float(self.u_span),
        )
        if self._general:
            return CompiledPlant(twin_output_n, twin_update_n, params)
        return CompiledPlant(twin_output, twin_update, params)

    # -- the plain Python step (the independent reference) ----------------------------------
    def output(self, state, noise) -> np.ndarray:
        """``y = y_range (C x + sigma n)`` in mm, plain Python."""
        c = self._c
        nx = self.n_linear
        x = [float(v) for v in state[:nx]]
        ym = self.y_range * (sum(c[i] * x[i] for i in range(nx))
                             + self.noise_std * float(noise[0]))
        return np.array([ym])

    def update(self, u, state, dt) -> np.ndarray:
        """Saturate, solve ``MPIM(h) = V_n`` (bracketed Newton), advance creep and mode."""
        ad, bd, _ = self.matrices(dt)
        ad, bd = ad.tolist(), bd.tolist()
        uc = min(max(float(u[0]), self.u_min), self.u_max)
        vn = (uc - self.u_zero) / self.u_span
        r = [float(x) for x in self.model.thresholds]
        a = [float(x) for x in self.model.weights]
        g1, g2, g3 = (float(x) for x in self.model.poly)
        nx = self.n_linear
        m = self.model.n_operators
        s = [float(x) for x in state[nx + 1:nx + 1 + m]]
        h = _mpim_inverse_python(vn, float(state[nx]), r, a, g1, g2, g3, s)
        # DEA eq. 3 for each operator at the solution (written out in plain Python on purpose:
        # this step is the independent reference of the compiled one)
        s = [max(h - ri, min(h, si)) for ri, si in zip(r, s, strict=True)]
        x = [float(v) for v in state[:nx]]
        xn = [sum(ad[i][j] * x[j] for j in range(nx)) + bd[i] * h for i in range(nx)]
        tail = [] if nx == 3 else [0.0] * nx  # the compiled step's scratch
        return np.array(xn + [h] + s + tail)

    @property
    def _c(self) -> list[float]:
        return self.matrices(1e-3)[2].tolist()  # C does not depend on dt

    def linearization(self, dt: float, output_range=None) -> dict[str, Any]:
        """Small-signal model ``u`` [kV] -> ``y`` [mm] for learning control.

        ``y = slope (y_range / u_span) G(z) u``: ``G`` the creep + mode stage (exact ZOH,
        unit DC gain, :meth:`matrices`), ``slope = dh/dV_n`` the hysteresis' incremental gain,
        the reciprocal of the MPIM's slope ``dV/dh`` (DEA eq. 4): between its smallest and
        largest value over every operator history on ``h`` in ``output_range`` (mm, default
        the whole range ``[0, y_range]``; ``MPIM.min_slope`` and the same bound from above),
        nominally the major loop's secant ``1 / (V(1) - V(0))``.

        Returns
        -------
        dict
            ``ad, bd, c`` (:meth:`matrices`), ``gain`` (mm/kV at slope 1), ``slopes``
            (smallest, nominal, largest), ``source``.
        """
        ad, bd, c = self.matrices(dt)
        m = self.model
        g1, g2, _ = (float(x) for x in m.poly)
        a = np.asarray(m.weights, dtype=float)
        zero = np.asarray(m.thresholds) == 0.0
        # dV/dh over [0, 1]: every positive weight pushed (most), every negative one (least)
        lo, hi = (0.0, 1.0) if output_range is None else (
            float(output_range[0]) / self.y_range, float(output_range[1]) / self.y_range)
        ys = np.array([lo, hi] + ([0.0] if lo < 0.0 < hi else []))
        most = g2 + a[zero].sum() + a[~zero & (a > 0)].sum() + float(np.max(3.0 * g1 * ys**2))
        least = m.min_slope(lo, hi)
        v, _ = m.predict(np.array([0.0, 1.0]))
        secant = float(v[1] - v[0])
        return {"ad": ad, "bd": bd, "c": c, "gain": float(self.y_range / self.u_span),
                "slopes": (1.0 / most, 1.0 / secant, 1.0 / least),
                "source": "dea_twin: creep + mode (ZOH), hysteresis slope range of its MPIM"}

    def control_signal(self, u):
        """dSPACE control signal in V for an amplifier output ``u`` in kV."""
        return np.asarray(u, dtype=float) * 1000.0 / self.amp_gain


@njit(inline="always", cache=True)
def twin_output(state, params, noise, k, y):
    """Compiled output: ``y[0] = y_range (C x + sigma noise[k, 0])`` mm (module docstring)."""
    c = params[7]
    y[0] = params[13] * (c[0] * state[0] + c[1] * state[1] + c[2] * state[2]
                         + params[12] * noise[k, 0])


@njit(inline="always", cache=True)
def twin_update(u, state, params):
    """Compiled update: saturate, ``h`` with ``MPIM(h) = V_n`` (exact), ZOH creep + mode.

    ``params = (r, a, g1, g2, g3, Ad, Bd, C, u_min, u_max, u_zero, u_span, sigma, y_range,
    1 / u_span)``; ``state = [x_c, p, p', h, s_1..s_m]``, updated in place. ``V_n`` is taken as
    ``(U - u_zero) * (1 / u_span)``: a product instead of a division on the loop's path (it
    differs from the plain Python step's quotient by at most one unit in the last place).
    """
    ad = params[5]
    bd = params[6]
    uc = min(max(u[0], params[8]), params[9])
    s = state[4:]
    h = solve_step_near((uc - params[10]) * params[14], state[3], params[0], params[1], params[2],
                        params[3], params[4], s, True, 1.0)
    x0 = state[0]
    x1 = state[1]
    x2 = state[2]
    state[0] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * h
    state[1] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * h
    state[2] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * h
    state[3] = h


@njit(inline="always", cache=True)
def twin_output_n(state, params, noise, k, y):
    """:func:`twin_output` for ``n`` linear states (a second mode): ``state[:n]`` is ``x``."""
    c = params[7]
    acc = params[12] * noise[k, 0]
    for i in range(c.shape[0]):
        acc += c[i] * state[i]
    y[0] = params[13] * acc


@njit(inline="always", cache=True)
def twin_update_n(u, state, params):
    """:func:`twin_update` for ``n`` linear states; ``state = [x (n), h, s (m), scratch (n)]``."""
    ad = params[5]
    bd = params[6]
    nx = ad.shape[0]
    m = params[0].shape[0]
    uc = min(max(u[0], params[8]), params[9])
    s = state[nx + 1:nx + 1 + m]
    h = solve_step_near((uc - params[10]) * params[14], state[nx], params[0], params[1],
                        params[2], params[3], params[4], s, True, 1.0)
    w = state[nx + 1 + m:]
    for i in range(nx):
        acc = bd[i] * h
        for j in range(nx):
            acc += ad[i, j] * state[j]
        w[i] = acc
    for i in range(nx):
        state[i] = w[i]
    state[nx] = h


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


@lru_cache(maxsize=64)
def _matrices_cached(dt, kappa, tau, mode_hz, zeta, second=None):
    from scipy.linalg import expm

    if second is not None:
        # creep, then two modes in parallel: p = (1 - w) p1 + w p2, each with unit DC gain
        f2, z2, frac = second
        w1 = 2.0 * np.pi * mode_hz
        w2 = 2.0 * np.pi * f2
        a = np.zeros((5, 5))
        b = np.zeros(5)
        a[0, 0], b[0] = -1.0 / tau, 1.0 / tau
        for (i, wn, z) in ((1, w1, zeta), (3, w2, z2)):
            # p_i'' = wn^2 (q - p_i) - 2 z wn p_i',  q = (1 - kappa) h + kappa x_c
            a[i, i + 1] = 1.0
            a[i + 1, i] = -wn * wn
            a[i + 1, i + 1] = -2.0 * z * wn
            a[i + 1, 0] = wn * wn * kappa
            b[i + 1] = wn * wn * (1.0 - kappa)
        aug = np.zeros((6, 6))
        aug[:5, :5] = a
        aug[:5, 5] = b
        e = expm(aug * dt)
        c = np.array([0.0, 1.0 - frac, 0.0, frac, 0.0])
        return e[:5, :5].copy(), e[:5, 5].copy(), c
    if mode_hz is None:
        alpha = np.exp(-dt / tau)
        ad = np.diag([alpha, 0.0, 0.0])
        bd = np.array([1.0 - alpha, 1.0, 0.0])
        c = np.array([kappa, 1.0 - kappa, 0.0])
        return ad, bd, c
    w = 2.0 * np.pi * mode_hz
    a = np.array(
        [
            [-1.0 / tau, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [w * w * kappa, -w * w, -2.0 * zeta * w],
        ]
    )
    b = np.array([1.0 / tau, 0.0, w * w * (1.0 - kappa)])
    aug = np.zeros((4, 4))
    aug[:3, :3] = a
    aug[:3, 3] = b
    e = expm(aug * dt)
    return e[:3, :3].copy(), e[:3, 3].copy(), np.array([0.0, 1.0, 0.0])


def twin_matrices(dt: float, kappa: float, tau: float, mode_hz: float | None, zeta: float,
                  second: tuple[float, float, float] | None = None):
    """``(Ad, Bd, C)`` of the creep + mode stage, exact for a ZOH input (module docstring).

    Parameters
    ----------
    dt : float
        Sample time in s.
    kappa, tau : float
        Creep fraction and time constant (s).
    mode_hz : float or None
        Mode natural frequency in Hz, or None for no mode.
    zeta : float
        Mode damping ratio.
    second : (float, float, float), optional
        A second mode in parallel: ``(Hz, damping ratio, fraction of the response)``.

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd, C : ndarray, shape (n,)
        ``n`` = 3, or 5 with a second mode.
        Copies (the cache keeps its own).
    """
    ad, bd, c = _matrices_cached(dt, kappa, tau, mode_hz, zeta, second)
    return ad.copy(), bd.copy(), c.copy()


@lru_cache(maxsize=64)
def _general_cached(dt, creeps, mode_hz, zeta, second, lag_tau):
    from scipy.linalg import expm

    creeps = tuple((k, t) for k, t in creeps if k > 0)
    modes = [(mode_hz, zeta, 1.0 - (second[2] if second else 0.0))]
    if second is not None:
        modes.append((second[0], second[1], second[2]))
    nc, nm = len(creeps), len(modes)
    n = nc + 2 * nm + (1 if lag_tau > 0 else 0)
    a = np.zeros((n, n))
    b = np.zeros(n)
    # creep branches: tau_i x_i' = h - x_i; q = (1 - sum kappa_i) h + sum kappa_i x_i
    q_h = 1.0 - sum(k for k, _ in creeps)
    for i, (_, tau) in enumerate(creeps):
        a[i, i], b[i] = -1.0 / tau, 1.0 / tau
    out = np.zeros(n)
    for j, (f, z, frac) in enumerate(modes):
        i = nc + 2 * j
        w = 2.0 * np.pi * f
        # p'' = w^2 (q - p) - 2 zeta w p'
        a[i, i + 1] = 1.0
        a[i + 1, i] = -w * w
        a[i + 1, i + 1] = -2.0 * z * w
        for c, (k, _) in enumerate(creeps):
            a[i + 1, c] = w * w * k
        b[i + 1] = w * w * q_h
        out[i] = frac
    if lag_tau > 0:
        # tau_l z' = p - z, y = z
        a[n - 1, :] = out / lag_tau
        a[n - 1, n - 1] = -1.0 / lag_tau
        out = np.zeros(n)
        out[n - 1] = 1.0
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = expm(aug * dt)
    return e[:n, :n].copy(), e[:n, n].copy(), out


def general_matrices(dt: float, creeps: tuple[tuple[float, float], ...], mode_hz: float,
                     zeta: float, second: tuple[float, float, float] | None = None,
                     lag_tau: float = 0.0):
    """``(Ad, Bd, C)`` of creep branches, one or two modes and an output lag (exact ZOH).

    States, in order: one per creep branch with a positive fraction (``x_c``), two per mode
    (``p, p'``), one for the lag (``z``). Continuous model::

        tau_i x_i' = h - x_i,             q = (1 - sum kappa_i) h + sum kappa_i x_i
        p_j'' = w_j^2 (q - p_j) - 2 zeta_j w_j p_j',   p = sum frac_j p_j
        tau_l z' = p - z,                 y = z        (y = p without the lag)

    Parameters
    ----------
    dt : float
        Sample time in s.
    creeps : tuple of (float, float)
        ``(kappa_i, tau_i [s])`` of each creep branch (a zero fraction is left out).
    mode_hz, zeta : float
        The first mode (Hz, damping ratio).
    second : (float, float, float), optional
        A second mode in parallel: ``(Hz, damping ratio, fraction of the response)``.
    lag_tau : float
        Output lag in s (0: none).

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd, C : ndarray, shape (n,)
        Copies; unit DC gain (``C (I - Ad)^-1 Bd = 1``).
    """
    creeps = tuple((float(k), float(t)) for k, t in creeps)
    ad, bd, c = _general_cached(float(dt), creeps, float(mode_hz), float(zeta),
                                None if second is None else tuple(float(v) for v in second),
                                float(lag_tau))
    return ad.copy(), bd.copy(), c.copy()
