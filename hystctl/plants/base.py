"""The plant interface: named inputs and outputs, state as data, a per-sample step.

A plant maps its inputs (``u`` [kV] for the DEA twin; ``u`` [V] and a load ``F`` [N] for a
loaded piezo) to measured outputs (``y``) sample by sample, with explicit state. Per sample
``k`` (sample time ``dt`` = ``Ts``)::

    y(k)      = output(state(k), noise(k))      measured before u(k) acts (no feed-through)
    state(k+1) = update(u(k), state(k), dt)

Every plant implements these two in plain Python (:meth:`Plant.output`, :meth:`Plant.update`:
the readable reference, and what a user's own class writes); a plant that also has compiled
steps returns them from :meth:`Plant.compiled` and the loops (:mod:`hystctl.loop`: batch
response, closed loop, emulator, paced rig loop) use those. A subclass that overrides the
Python steps without compiled steps of its own runs through the Python loop: a compiled step
of its parent is never used in its place.

Writing your own plant: ``docs/parts.md``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from hystctl.models.base import Signal
from hystctl.signals.sampling import check_dt
from hystctl.units import Normalization

__all__ = ["Plant", "check_dt"]


class Plant(ABC):
    """Base of every plant: inputs -> measured outputs with explicit state.

    Class attributes
    ----------------
    kind : str
        The registry name (:data:`hystctl.plants.PLANTS`).
    inputs, outputs : tuple of Signal
        Names and units, in the order of the ``u`` and ``y`` arrays of the steps.
    n_noise : int
        Standard-normal noise values the plant reads per sample (its sensor noise).
    hardware : bool
        A real device (a run on it is paced in real time and serial).
    """

    kind: ClassVar[str] = ""
    inputs: ClassVar[tuple[Signal, ...]] = (Signal("u", ""),)
    outputs: ClassVar[tuple[Signal, ...]] = (Signal("y", ""),)
    n_noise: ClassVar[int] = 0
    hardware: ClassVar[bool] = False

    # -- description ---------------------------------------------------------------------
    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in order."""
        return tuple(s.name for s in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs, in order."""
        return tuple(s.name for s in self.outputs)

    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{input: (lo, hi)}``: the admissible range of every input (default: unbounded)."""
        return {name: (-np.inf, np.inf) for name in self.input_names}

    @property
    def limits(self) -> tuple[float, float]:
        """``(lo, hi)`` of the first input."""
        return self.input_limits[self.input_names[0]]

    @property
    def normalization(self) -> Normalization | None:
        """The normalized units of the plant (first input, first output), if it has them."""
        return None

    def rest_input(self) -> np.ndarray:
        """Inputs at rest, shape (n_inputs,): where the slew limit of a run starts."""
        lim = self.input_limits
        return np.array([min(max(0.0, lim[n][0]), lim[n][1]) for n in self.input_names])

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (for a run's ``meta.json``)."""
        return {"kind": self.kind}

    def derived_columns(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Extra ``data.csv`` columns computed from the recorded ones (e.g. normalized units).

        ``columns`` holds ``r`` (when a controller tracked a reference), every input and every
        output by name. Default: none.
        """
        return {}

    # -- the per-sample step -------------------------------------------------------------
    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """The state at rest before the first sample, a flat float array."""

    @abstractmethod
    def output(self, state: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """The measured outputs at this sample (plain Python).

        Parameters
        ----------
        state : ndarray
            State before the sample (not modified).
        noise : ndarray, shape (n_noise,)
            Standard-normal noise of this sample.

        Returns
        -------
        y : ndarray, shape (n_outputs,)
        """

    @abstractmethod
    def update(self, u: np.ndarray, state: np.ndarray, dt: float) -> np.ndarray:
        """The state after one sample under the inputs ``u`` (plain Python).

        Parameters
        ----------
        u : ndarray, shape (n_inputs,)
            Inputs, within :attr:`input_limits` (the loop clips them).
        state : ndarray
            State before the sample (not modified).
        dt : float
            Sample time in s.

        Returns
        -------
        state : ndarray
            A new array.
        """

    def compiled(self, dt: float):
        """The compiled steps and parameters at sample time ``dt``, or None (module docstring).

        Returns
        -------
        hystctl.loop.CompiledPlant or None
        """
        return None

    # -- open loop -----------------------------------------------------------------------
    def respond(
        self, u, dt: float, *, seed: int = 0, state=None, start: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop response to applied inputs (the loop of :mod:`hystctl.loop`).

        Parameters
        ----------
        u : array_like, shape (n,) or (n, n_inputs)
            Inputs in their units (clipped to :attr:`input_limits`, as the amplifier and the
            safety limits would); a 1-D array drives the first input, the others at rest.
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
        y : ndarray, shape (n,) or (n, n_outputs)
            Measured outputs (1-D when the plant has one output).
        state : ndarray
            Final state.
        """
        from hystctl.loop import respond

        return respond(self, u, dt, seed=seed, state=state, start=start)
