"""The small base every simulated plant derives from, the DEA normalization, and seeded noise.

A plant maps actuator input ``u`` [kV] to measured output ``y`` [mm] with explicit state:
``y, state = plant.respond(u, dt, seed=..., state=...)``. The closed loop
(:mod:`hystctl.loop`) drives the same plant sample by sample through a controller.

Normalization (DEA paper, Table I)
----------------------------------
The paper identifies its MPIM in normalized units. hystctl uses::

    V_n = (U - u_zero) / u_span      U [kV], u_zero = 0.5 kV, u_span = 3.0 kV
    y_n = (y - y_zero) / y_range     y [mm], y_zero = 0 mm (rest position at 0.5 kV)

so ``V_n`` in [0, 1] is the admissible voltage range 0.5–3.5 kV and ``y_n`` = 1 is the
displacement range of the calibration (staircase, DEA eq. 1) response. A model identified from
normalized data and the controllers that use it must share one :class:`Normalization`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hystctl.errors import InputError

__all__ = ["Normalization", "Plant", "sensor_noise", "NOISE_BLOCK"]

#: samples per independently seeded noise block (see :func:`sensor_noise`)
NOISE_BLOCK = 65536


@dataclass(frozen=True)
class Normalization:
    """Map between physical units (kV, mm) and the DEA paper's normalized units.

    Attributes
    ----------
    u_zero : float
        Voltage at ``V_n = 0`` in kV (the lowest actuated voltage, 0.5 kV).
    u_span : float
        Voltage per normalized unit in kV (3.0 kV: ``V_n = 1`` is 3.5 kV).
    y_zero : float
        Displacement at ``y_n = 0`` in mm (the rest position at ``u_zero``).
    y_range : float
        Displacement per normalized unit in mm (the calibration response's range).
    """

    u_zero: float = 0.5
    u_span: float = 3.0
    y_zero: float = 0.0
    y_range: float = 5.0

    def __post_init__(self) -> None:
        for name in ("u_zero", "u_span", "y_zero", "y_range"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"normalization.{name}: must be a finite number")
        if self.u_span <= 0 or self.y_range <= 0:
            raise InputError(
                "normalization: u_span (kV) and y_range (mm) must be > 0, got "
                f"u_span={self.u_span}, y_range={self.y_range}"
            )

    def u_to_n(self, u):
        """Normalized voltage ``V_n`` from ``u`` in kV."""
        return (u - self.u_zero) / self.u_span

    def u_from_n(self, v):
        """Voltage in kV from normalized ``V_n``."""
        return self.u_zero + self.u_span * v

    def y_to_n(self, y):
        """Normalized displacement ``y_n`` from ``y`` in mm."""
        return (y - self.y_zero) / self.y_range

    def y_from_n(self, y_n):
        """Displacement in mm from normalized ``y_n``."""
        return self.y_zero + self.y_range * y_n

    def to_dict(self) -> dict[str, float]:
        """Plain floats (kV and mm)."""
        return {k: float(v) for k, v in asdict(self).items()}


def sensor_noise(seed: int, start: int, n: int) -> np.ndarray:
    """Standard-normal noise for samples ``start .. start+n-1`` of a run seeded with ``seed``.

    The run's noise is cut into blocks of :data:`NOISE_BLOCK` samples, block ``b`` drawn from
    ``numpy.random.default_rng([seed, b])``; so the noise of a sample depends only on the seed
    and its index, and a run simulated chunk by chunk sees exactly the noise of one call.

    Returns
    -------
    noise : ndarray, shape (n,)
        Unit-variance samples (the plant scales them).
    """
    if n <= 0:
        return np.zeros(0)
    seed = int(seed)
    if seed < 0:
        raise InputError(f"seed: must be a non-negative integer, got {seed}")
    out = np.empty(n)
    k = 0
    while k < n:
        i = start + k
        b, off = divmod(i, NOISE_BLOCK)
        take = min(NOISE_BLOCK - off, n - k)
        rng = np.random.default_rng([seed, b])
        if off == 0:
            # whole block prefix straight into the output (no temporary, no copy)
            rng.standard_normal(out=out[k : k + take])
        else:
            out[k : k + take] = rng.standard_normal(off + take)[off:]
        k += take
    return out


class Plant(ABC):
    """Base of simulated plants: actuator input ``u`` [kV] -> measured output ``y`` [mm].

    Subclasses provide :attr:`limits`, :attr:`normalization`, :meth:`to_dict` and the
    open-loop response hook :meth:`_respond`; :mod:`hystctl.loop` knows how to compile each
    plant kind into its closed-loop kernel.
    """

    kind: str = ""

    @property
    @abstractmethod
    def limits(self) -> tuple[float, float]:
        """``(u_min, u_max)`` of the actuator input in kV."""

    @property
    @abstractmethod
    def normalization(self) -> Normalization:
        """The normalization the plant's normalized columns use."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (for a run's ``meta.json``)."""

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """The plant's state at rest before the first sample."""

    @abstractmethod
    def _respond(self, u: np.ndarray, dt: float, noise: np.ndarray, state: np.ndarray):
        """Return ``(y, state)`` for validated inputs."""

    def respond(
        self, u, dt: float, *, seed: int = 0, state=None, start: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop response to an applied voltage.

        Parameters
        ----------
        u : array_like, shape (n,)
            Actuator input in kV (saturated to :attr:`limits` by the plant, as the amplifier
            and the safety limits would).
        dt : float
            Sample time Ts in s.
        seed : int
            Sensor-noise seed.
        state : ndarray, optional
            State returned by an earlier call (default: at rest).
        start : int
            Index of the first sample in the run (selects the noise; pass the number of
            samples already simulated when continuing a run).

        Returns
        -------
        y : ndarray, shape (n,)
            Measured displacement in mm.
        state : ndarray
            Final state.
        """
        u = np.ascontiguousarray(u, dtype=float)
        if u.ndim != 1 or u.size == 0:
            raise InputError(f"{self.kind}.respond: expected a non-empty 1-D input, got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise InputError(f"{self.kind}.respond: the input contains NaN or infinite values")
        check_dt(dt)
        state = self.initial_state() if state is None else np.array(state, dtype=float)
        if state.shape != self.initial_state().shape:
            raise InputError(
                f"{self.kind}.respond: state has shape {state.shape}, "
                f"expected {self.initial_state().shape}"
            )
        return self._respond(u, float(dt), sensor_noise(seed, start, u.size), state)


def check_dt(dt: float) -> float:
    """Return ``dt`` as float or raise: a sample time must be finite and > 0 (s)."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt: expected a sample time in s, got {dt!r}") from None
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt: the sample time must be a finite number > 0 s, got {dt}")
    return dt
