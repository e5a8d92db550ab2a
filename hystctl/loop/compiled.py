"""Compiled parts and the compiled loop of each (plant, controller) pair.

A plant or a controller with a compiled step hands the loop a :class:`CompiledPlant` or a
:class:`CompiledController`: its ``@njit(inline="always")`` step functions and its
parameters as a tuple (the state is the part's own flat array). :func:`loop_for` returns the
loop of :mod:`hystctl.loop.template` specialised to one pair of parts.

Why a generated module per pair
-------------------------------
Numba inlines a step function into a loop only where the loop names it as a global, and it
caches a compiled function on disk only when the function lives in a source file and its
globals are importable. So :func:`loop_for` writes a copy of the template with the pair's
imports (a few lines) into a cache folder and imports it: the first use of a pair compiles
(about 2 s for the DEA twin with DIHC + PI), every later process loads it from numba's cache
(tens of ms). The file name carries a fingerprint of the template, of every source file of
the hystctl package and of the parts' own modules, so an edit anywhere recompiles -- the
generated loops never run stale code (unlike a plain ``cache=True`` kernel whose inlined
callee changed, see the README).

The mechanism, :func:`specialise`, and the cache folder, :func:`cache_dir`, live in
:mod:`hystctl.models.specialise` (the maths use them too) and are re-exported here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hystctl.loop import template
from hystctl.models.specialise import cache_dir, specialise

__all__ = ["CompiledPlant", "CompiledController", "loop_for", "specialise", "cache_dir",
           "compiled_steps_apply"]

@dataclass(frozen=True)
class CompiledPlant:
    """A plant's compiled steps and parameters (the interface in :mod:`hystctl.loop.template`).

    Attributes
    ----------
    output : numba dispatcher
        ``output(state, params, noise, k, y)``.
    update : numba dispatcher
        ``update(u, state, params)``.
    params : tuple
        Numbers and float arrays, as the steps read them.
    """

    output: Callable
    update: Callable
    params: tuple


@dataclass(frozen=True)
class CompiledController:
    """A controller's compiled step and parameters.

    Attributes
    ----------
    step : numba dispatcher
        ``step(ref, k, y, state, params, out)``.
    params : tuple
        Numbers and float arrays.
    reads_outputs : bool
        Whether the step reads the plant's outputs ``y``. ``False`` (a pure feedforward): the
        loop computes every command first, then the plant over them
        (:func:`hystctl.loop.template.run_open`, the same samples).
    """

    step: Callable
    params: tuple
    reads_outputs: bool = True


_LOOPS: dict[tuple, Any] = {}


def loop_for(plant_output: Callable, plant_update: Callable, controller_step: Callable, *,
             reads_outputs: bool = True):
    """The compiled loop (:func:`hystctl.loop.template.run`) of one pair of parts.

    Parameters
    ----------
    plant_output, plant_update, controller_step : numba dispatchers
        The parts' steps (``@njit(inline="always")``), see :mod:`hystctl.loop.template`.
    reads_outputs : bool
        ``False``: the loop for a controller that does not read the plant's outputs
        (:func:`hystctl.loop.template.run_open`, every command first).

    Returns
    -------
    numba dispatcher
        ``run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, sizes, us,
        ys)`` (or ``run_open``, the same signature); one module per pair and process
        (memoized), each loop compiled on its first call.
    """
    key = (plant_output, plant_update, controller_step)
    if key not in _LOOPS:
        _LOOPS[key] = specialise(template, prefix="loop", plant_output=plant_output,
                                 plant_update=plant_update, controller_step=controller_step)
    mod = _LOOPS[key]
    return mod.run if reads_outputs else mod.run_open


def compiled_steps_apply(obj: Any, python_steps: tuple[str, ...]) -> bool:
    """Whether ``obj``'s compiled steps compute what its Python steps compute.

    Every class that defines one of the Python steps must either define ``compiled`` too, or
    say that the compiled step it inherits implements its Python steps (a class attribute
    ``compiled_matches_python = True`` in its own body, as the built-in parts whose Python
    hooks feed the parameters of an inherited compiled step). A user's subclass that overrides
    a Python step does neither, so its parent's compiled step is never used in its place.
    """
    for cls in type(obj).__mro__:
        d = cls.__dict__
        if any(m in d for m in python_steps) and not (
            "compiled" in d or d.get("compiled_matches_python", False)
        ):
            return False
        if "compiled" in d:
            return True  # above here, the Python steps are the compiled step's own
    return True
