"""The controller interface: references and measurements in, commands out, one sample a time.

A controller commands some of the plant's inputs (:attr:`Controller.commands`, ``("u",)`` by
default) from references of some of its outputs (:attr:`Controller.references`, ``("y",)``)
and the measured outputs. Per sample, in plain Python (the readable reference, the paced
real-time loop, and what a user's own class writes)::

    u = controller.step(r, y)      r: reference(s), y: measured output(s) -> command(s)

with the state kept by the object (:meth:`reset`, :meth:`get_state`, :meth:`set_state`). A
controller that also has a compiled step returns it from :meth:`Controller.compiled`; the
compiled loop (:mod:`hystctl.loop`) then runs it. A subclass that overrides :meth:`step`
without a compiled step of its own runs through the Python loop: its parent's compiled step is
never used in its place.

**Preview.** A controller whose class sets ``preview = p > 0`` is handed the reference ``p``
samples ahead, ``r(k + p)`` instead of ``r(k)``, by both loops (compiled and Python): the
reference is *known in advance* (a planned trajectory, as a feedforward compensator of a
computed path has it). The plant's output shows a command ``u(k)`` at ``k + 1`` at the
earliest (no feed-through), so a pure feedforward with ``preview = 1`` aims ``u(k)`` at the
reference of the sample where it can act. Past the run's last sample the last reference is
held; a run simulated in chunks passes the next chunk's first samples (``ahead`` of
:func:`hystctl.loop.simulate`), so chunking changes no sample. ``data.csv``'s ``r`` is always
``r(k)``, and the metrics compare it with ``y(k)``.

Writing your own controller: ``docs/parts.md``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from hystctl.errors import InputError

__all__ = ["Controller", "PYTHON_STEPS"]

#: the Python methods whose override disables a parent's compiled step
PYTHON_STEPS = ("step", "reset", "get_state", "set_state", "_ff_step")


@dataclass
class Controller(ABC):
    """Base of every controller.

    Attributes
    ----------
    dt : float or None
        Sample time ``Ts`` in s; ``None`` until the loop binds it (:meth:`bind`).
    limits : tuple of float or None
        ``(lo, hi)`` of the first command, in its input's units; the command never leaves
        them. ``None``: the plant's limits (set by the builder).

    Class attributes
    ----------------
    kind : str
        The registry name (:data:`hystctl.controllers.CONTROLLERS`).
    commands : tuple of str
        Plant inputs the controller drives, in the order :meth:`step` returns them.
    references : tuple of str
        Plant outputs whose references the controller receives, in the order of ``r``.
    preview : int
        Samples of the reference the controller sees ahead (module docstring; default 0:
        ``r(k)``).
    Spec : pydantic model or None
        The spec schema of the kind's parameters (built-in kinds; ``kind: python`` controllers
        take a free ``params:`` mapping).
    """

    kind: ClassVar[str] = ""
    commands: ClassVar[tuple[str, ...]] = ("u",)
    references: ClassVar[tuple[str, ...]] = ("y",)
    preview: ClassVar[int] = 0
    Spec: ClassVar[type[BaseModel] | None] = None

    dt: float | None = None
    limits: tuple[float, float] | None = None

    # -- the per-sample step -------------------------------------------------------------
    @abstractmethod
    def reset(self) -> None:
        """Back to the initial state."""

    @abstractmethod
    def step(self, r, y):
        """One sample: reference(s) ``r`` and measured output(s) ``y`` -> command(s).

        Floats for one reference / output / command, arrays (in the order of
        :attr:`references`, the plant's outputs, :attr:`commands`) otherwise.
        """

    def get_state(self) -> np.ndarray:
        """The state as a flat float array (default: none)."""
        return np.zeros(0)

    def set_state(self, state) -> None:
        """Continue from a state returned by :meth:`get_state` (default: nothing to set)."""
        if np.asarray(state).size:
            raise InputError(f"{self.kind or type(self).__name__}: this controller keeps no "
                             "state to set; override get_state/set_state")

    def compiled(self, plant, dt: float):
        """The compiled step and parameters for ``plant`` at ``dt``, or None.

        Returns
        -------
        hystctl.loop.CompiledController or None
        """
        return None

    # -- binding to a loop ---------------------------------------------------------------
    def bind(self, dt: float) -> None:
        """Set the sample time (when ``None``) or check that it is the loop's."""
        if self.dt is None:
            self.dt = float(dt)
        elif abs(self.dt - dt) > 1e-12 * dt:
            raise InputError(
                f"loop: the controller was built for dt = {self.dt} s but the loop runs at "
                f"dt = {dt} s; build it with dt={dt}"
            )

    def bind_plant(self, plant) -> None:
        """Called by both loops before a run with the plant the controller drives.

        Default: nothing. A controller whose Python step needs the plant's signal layout or
        input ranges (the index of a measured output among the plant's outputs, the range of
        a second input) takes them here; its compiled step gets them from
        :meth:`compiled` ``(plant, dt)``.
        """
        return None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (for a run's ``meta.json``)."""
        return {"kind": self.kind or f"{type(self).__module__}:{type(self).__qualname__}",
                "dt": self.dt, "limits": None if self.limits is None else list(self.limits)}
