"""A simulated Bouc–Wen oscillator (kind ``oscillator_twin``), and the benchmark's data.

Twin, per sample ``k`` (``Ts`` = ``dt``)::

    U(k)   = clip(u(k), u_min, u_max)                   the actuator's range
    state  : eqs. O1-O2 or O3-O4 over [t_k, t_{k+1}]    RK4, ``substeps`` steps, U held
    y(k)   = x(t_k) + noise_std n(k)                    measured before u(k) acts

The loop's command is held over a sample (a DAC), so the twin integrates with
``interpolation: hold`` whatever the model file says (a model identified with another
interpolation is the same physics). ``noise_std`` is absolute, in output units. The step
exists compiled (:func:`osc_twin_output`, :func:`osc_twin_update`) and in plain Python
(:meth:`OscillatorTwin.update`, through ``osc_simulate_py``).

Benchmark data (:func:`benchmark_record`): the Bouc–Wen benchmark's synthesis (Noël and
Schoukens 2016, sec. 3-5, and its ``BoucWen_ExampleIntegration.m``): the input built on the
15 kHz integration grid, integrated from rest, the displacement low-pass filtered and decimated
to 750 Hz in the prime factors 2, 2, 5 (``scipy.signal.decimate``, FIR, zero phase: the
benchmark's MATLAB ``decimate(.., 'fir')`` has an order-30 filter, scipy's order ``20 q``), and
Gaussian noise of rms 8e-3 mm added to the 750 Hz output (white at 750 Hz is band-limited to
0-375 Hz, as the benchmark's noise). The benchmark integrates with Newmark at 15 kHz; here
RK4 at ``4 x 15`` kHz with the 15 kHz input joined linearly (its error against ``solve_ivp``
is below 1e-9 of the output's peak, ``tests/system/test_bouc_wen_oscillator.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.loop.compiled import CompiledPlant
from hystctl.models.base import Signal
from hystctl.models.bouc_wen_oscillator import (
    FORM_CODE,
    BoucWenOscillator,
    decimate_output,
    osc_hold_step,
    osc_simulate,
    osc_simulate_py,
)
from hystctl.plants.base import Plant, check_dt

__all__ = ["OscillatorTwin", "osc_twin_output", "osc_twin_update", "osc_hold_step",
           "benchmark_record", "BENCHMARK_FS", "BENCHMARK_UP", "BENCHMARK_NOISE"]

#: the benchmark's working sample rate [Hz], integration upsampling and output noise rms [m]
BENCHMARK_FS = 750.0
BENCHMARK_UP = 20
BENCHMARK_NOISE = 8.0e-6


@njit(inline="always", cache=True)
def osc_twin_output(state, params, noise, k, y):
    """``y[0] = x + noise_std noise[k, 0]``; ``params[2]`` is ``noise_std``."""
    y[0] = state[0] + params[2] * noise[k, 0]


@njit(inline="always", cache=True)
def osc_twin_update(u, state, params):
    """Clip, one held sample; ``params = (u_min, u_max, noise_std, form, p, substeps, dt)``."""
    uc = min(max(u[0], params[0]), params[1])
    osc_hold_step(params[3], params[4], uc, state, params[5], params[6])


@dataclass
class OscillatorTwin(Plant):
    """A Bouc–Wen oscillator as a plant: actuator range, the dynamics, sensor noise.

    Attributes
    ----------
    model : BoucWenOscillator
        The physics.
    u_min, u_max : float
        The input's range (input units).
    noise_std : float
        Sensor noise rms in output units (absolute).
    """

    kind: ClassVar[str] = "oscillator_twin"
    inputs: ClassVar[tuple[Signal, ...]] = (Signal("u", "N"),)
    outputs: ClassVar[tuple[Signal, ...]] = (Signal("y", "m"),)
    n_noise: ClassVar[int] = 1

    model: Any = None
    u_min: float = -500.0
    u_max: float = 500.0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.model, BoucWenOscillator):
            raise InputError(f"oscillator_twin.model: expected a model of kind "
                             f"bouc_wen_oscillator, got "
                             f"{getattr(self.model, 'kind', type(self.model).__name__)!r}")
        try:
            lo, hi = float(self.u_min), float(self.u_max)
        except (TypeError, ValueError):
            raise InputError(f"oscillator_twin.u_min/u_max: expected numbers, got "
                             f"{self.u_min!r}, {self.u_max!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"oscillator_twin: need finite u_min < u_max, got {lo}, {hi}")
        self.u_min, self.u_max = lo, hi
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise InputError(f"oscillator_twin.noise_std: must be >= 0, got {self.noise_std}")
        self.noise_std = float(self.noise_std)

    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{"u": (u_min, u_max)}``."""
        return {"u": (self.u_min, self.u_max)}

    def rest_input(self) -> np.ndarray:
        """At rest at ``clip(0, u_min, u_max)``."""
        return np.array([min(max(0.0, self.u_min), self.u_max)])

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters."""
        return {"kind": self.kind, "model": self.model.to_dict(), "u_min": self.u_min,
                "u_max": self.u_max, "noise_std": self.noise_std}

    def initial_state(self) -> np.ndarray:
        """At rest under the rest input: ``[x, x', z or h, u_prev]``."""
        return self.model.rest_state(float(self.rest_input()[0]))

    def output(self, state, noise) -> np.ndarray:
        """``y = x + noise_std n`` (plain Python)."""
        return np.array([float(state[0]) + self.noise_std * float(noise[0])])

    def update(self, u, state, dt) -> np.ndarray:
        """Clip and integrate one held sample (plain Python reference)."""
        m = self.model
        uc = min(max(float(u[0]), self.u_min), self.u_max)
        uf = np.full(m.substeps + 1, uc)
        _, st = osc_simulate_py(FORM_CODE[m.form], m.params(), uf, False, m.substeps,
                                float(dt), np.asarray(state, dtype=float))
        return st

    def compiled(self, dt: float) -> CompiledPlant:
        """:func:`osc_twin_output` and :func:`osc_twin_update` with this twin's parameters."""
        check_dt(dt)
        m = self.model
        params = (self.u_min, self.u_max, self.noise_std, int(FORM_CODE[m.form]),
                  np.ascontiguousarray(m.params()), int(m.substeps), float(dt))
        return CompiledPlant(osc_twin_output, osc_twin_update, params)


def benchmark_record(u_fine: np.ndarray, *, model: BoucWenOscillator | None = None,
                     up: int = BENCHMARK_UP, fs: float = BENCHMARK_FS,
                     noise_std: float = BENCHMARK_NOISE, rng=None, refine: int = 4
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The benchmark's synthesis of one record (module docstring).

    Parameters
    ----------
    u_fine : ndarray, shape (n * up,)
        The force on the integration grid (``fs * up``) [N].
    model : BoucWenOscillator, optional
        The system (default the benchmark's published parameters).
    up : int
        Integration points per sample (20: 15 kHz).
    fs : float
        Output sample rate [Hz].
    noise_std : float
        RMS of the output noise [m] (0: noise free).
    rng : numpy.random.Generator, optional
        Draws the noise.
    refine : int
        RK4 steps per integration-grid interval.

    Returns
    -------
    u : ndarray, shape (n,)
        The force at 750 Hz (every ``up``-th fine sample).
    y : ndarray, shape (n,)
        The measured displacement [m], noise included.
    y0 : ndarray, shape (n,)
        The same without noise.
    """
    model = BoucWenOscillator() if model is None else model
    u_fine = np.ascontiguousarray(u_fine, dtype=float)
    if u_fine.size % up:
        raise InputError(f"benchmark_record: {u_fine.size} fine samples are not a whole "
                         f"number of {up}-point samples")
    uf = _joined(np.append(u_fine, u_fine[-1]), refine)
    x_grid, _, _ = osc_simulate(FORM_CODE[model.form], model.params(), uf, True, refine,
                                1.0 / (fs * up), np.zeros(4), False)
    y0 = decimate_output(x_grid, up)
    rng = np.random.default_rng(0) if rng is None else rng
    y = y0 + (noise_std * rng.standard_normal(y0.size) if noise_std > 0 else 0.0)
    return np.ascontiguousarray(u_fine[::up]), y, y0


def _joined(u: np.ndarray, refine: int) -> np.ndarray:
    """``u`` with ``refine - 1`` points on the straight line between each pair."""
    t = np.arange((u.size - 1) * refine + 1) / refine
    return np.interp(t, np.arange(u.size), u)
