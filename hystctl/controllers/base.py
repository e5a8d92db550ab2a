"""The controller interface: references and measurements in, commands out, one sample a time.

A controller commands some of the plant's inputs (:attr:`Controller.commands`, ``("u",)`` by
default) from references of some of its outputs (:attr:`Controller.references`, ``("y",)``)
and the measured outputs, with explicit state, as a plant (:mod:`hystctl.plants.base`). Per
sample, in plain Python (the readable reference, the paced real-time loop, and what a user's
own class writes)::

    state(0)        = controller.initial_state()
    u, state(k+1)   = controller.step(r(k), y(k), state(k))

``step`` never modifies the ``state`` it is given and keeps nothing in the object: a run
continues from any state (chunk by chunk, or from a pre-roll or a learning stage's), and the
compiled step (:meth:`Controller.compiled`, run by :mod:`hystctl.loop`) has the same flat
state layout. A subclass that overrides :meth:`step` without a compiled step of its own runs
through the Python loop: its parent's compiled step is never used in its place.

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

import inspect
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from hystctl.controllers.params import StrictSpec
from hystctl.errors import InputError

__all__ = ["Controller", "PYTHON_STEPS"]

#: the Python methods whose override disables a parent's compiled step
PYTHON_STEPS = ("step", "initial_state", "_ff_step")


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
    Each has its default here; a kind sets the ones it differs in, and the engines read them
    as plain attributes (``cls.learns``), never with a default of their own.

    kind : str
        The registry name (:data:`hystctl.controllers.CONTROLLERS`).
    commands : tuple of str
        Plant inputs the controller drives, in the order :meth:`step` returns them.
    references : tuple of str
        Plant outputs whose references the controller receives, in the order of ``r``.
    preview : int
        Samples of the reference the controller sees ahead (module docstring; default 0:
        ``r(k)``).
    needs_inputs, needs_outputs : tuple of str
        Plant inputs (besides :attr:`commands`) and outputs (besides :attr:`references`) the
        controller needs: the spec refuses a plant without them (``crpi_ff`` reads the load
        cell ``F_m``).
    uses_model : bool
        The spec's ``model:`` is passed to the constructor as ``model`` (a feedforward).
    learns : bool
        The engine learns the controller's table before the recorded run
        (:mod:`hystctl.learning`, :mod:`hystctl.engine.learn`).
    file_params : tuple of str
        Constructor parameters that are paths, found from the spec's folder when relative.
    compiled_matches_python : bool
        Read from a class's *own* body only (:func:`hystctl.loop.compiled.compiled_steps_apply`):
        the Python hooks this class overrides feed the compiled step it inherits, so that
        step is still its own.
    Spec : pydantic model or None
        The spec schema of the kind's parameters, derived from its :func:`param` fields
        (:func:`~hystctl.controllers.params.spec_model`; built-in kinds: ``kind: python``
        controllers take a free ``params:`` mapping).
    spec_base : pydantic model
        The base of :attr:`Spec`: where a kind puts validators of its own.
    """

    kind: ClassVar[str] = ""
    commands: ClassVar[tuple[str, ...]] = ("u",)
    references: ClassVar[tuple[str, ...]] = ("y",)
    preview: ClassVar[int] = 0
    needs_inputs: ClassVar[tuple[str, ...]] = ()
    needs_outputs: ClassVar[tuple[str, ...]] = ()
    uses_model: ClassVar[bool] = False
    learns: ClassVar[bool] = False
    file_params: ClassVar[tuple[str, ...]] = ()
    compiled_matches_python: ClassVar[bool] = False
    Spec: ClassVar[type[BaseModel] | None] = None
    spec_base: ClassVar[type[BaseModel]] = StrictSpec

    dt: float | None = None
    limits: tuple[float, float] | None = None

    # -- the per-sample step -------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The state before the first sample, a flat float array (default: none)."""
        return np.zeros(0)

    @abstractmethod
    def step(self, r, y, state):
        """One sample: reference(s) ``r``, measured output(s) ``y`` and the state -> the
        command(s) and the next state.

        ``r``, ``y`` and the command are floats for one reference / output / command, arrays
        (in the order of :attr:`references`, the plant's outputs, :attr:`commands`)
        otherwise. ``state`` (:meth:`initial_state`'s layout) is not modified.

        Returns
        -------
        u : float or ndarray
        state : ndarray
            A new array.
        """

    @classmethod
    def check_run(cls, ctrl_spec, **kw) -> None:
        """The kind's own checks of a run before anything runs (default: none).

        Called by :func:`hystctl.spec.checks.check_spec` with the run's ``plant``, ``dt``,
        ``frequency``, ``reference`` (plant units), ``folder`` (the spec's) and ``where``
        (``where(path)`` gives ``file:line``); raises :class:`~hystctl.errors.SpecError`.
        """
        return None

    @classmethod
    def check_model(cls, model, *, where: str) -> bool:
        """The kind's own check of the spec's model before anything runs; False (the default)
        leaves it to the generic check (:func:`hystctl.spec.builders.check_model_for_reference`:
        a static inverse on the reference's range). Raises
        :class:`~hystctl.errors.SpecError` (``where`` is ``file:line``)."""
        return False

    def compiled(self, plant, dt: float):
        """The compiled step and parameters for ``plant`` at ``dt``, or None.

        Returns
        -------
        hystctl.loop.CompiledController or None
        """
        return None

    # -- binding to a loop ---------------------------------------------------------------
    def bind(self, dt: float) -> None:
        """Set the sample time (when ``None``) or check that it is the loop's.

        Also refuses a class written for the interface before explicit state (``step(r, y)``
        with ``reset``/``get_state``), with what to write instead.
        """
        check_step_signature(type(self))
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


def check_step_signature(cls) -> None:
    """Refuse a controller class whose :meth:`~Controller.step` does not take the state.

    Raises
    ------
    InputError
        ``step(r, y)``: the interface before explicit state.
    """
    try:
        params = inspect.signature(cls.step).parameters
    except (TypeError, ValueError):
        return  # not introspectable (a compiled or builtin callable): the loop will say
    positional = [p for p in params.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(positional) < 4 and not any(p.kind == p.VAR_POSITIONAL for p in params.values()):
        raise InputError(
            f"controller {cls.__name__}: step(r, y) keeps its state in the object; write "
            "step(self, r, y, state) -> (u, state) with initial_state() (docs/parts.md, "
            "'A controller')")
