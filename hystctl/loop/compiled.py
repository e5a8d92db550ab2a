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

from hystctl.loop import commands_pass, plant_pass, template
from hystctl.models.specialise import cache_dir, specialise

__all__ = ["CompiledPlant", "CompiledController", "loop_for", "open_loop_for", "specialise",
           "cache_dir", "compiled_steps_apply"]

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
        run computes every command first, then the plant over them (:func:`open_loop_for`,
        the same samples).
    """

    step: Callable
    params: tuple
    reads_outputs: bool = True


_LOOPS: dict[tuple, Callable] = {}


def loop_for(plant_output: Callable, plant_update: Callable, controller_step: Callable, *,
             reads_outputs: bool = True):
    """The compiled loop (:func:`hystctl.loop.template.run`) of one pair of parts.

    Parameters
    ----------
    plant_output, plant_update, controller_step : numba dispatchers
        The parts' steps (``@njit(inline="always")``), see :mod:`hystctl.loop.template`.
    reads_outputs : bool
        ``False``: the run of a controller that does not read the plant's outputs, in two
        passes (:func:`open_loop_for`).

    Returns
    -------
    callable
        ``run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, sizes, us,
        ys)``; one per pair and process (memoized), compiled on first call.
    """
    if not reads_outputs:
        return open_loop_for(plant_output, plant_update, controller_step)
    key = (plant_output, plant_update, controller_step)
    if key not in _LOOPS:
        _LOOPS[key] = specialise(template, prefix="loop", plant_output=plant_output,
                                 plant_update=plant_update, controller_step=controller_step).run
    return _LOOPS[key]


def open_loop_for(plant_output: Callable, plant_update: Callable, controller_step: Callable):
    """:func:`hystctl.loop.template.run` for a controller that does not read the plant's
    outputs, in two compiled passes: every command (:func:`hystctl.loop.commands_pass.commands`,
    compiled per controller step), then the plant over them
    (:func:`hystctl.loop.plant_pass.drive`, compiled per plant); the same arguments, returns
    and samples. Each pass is compiled once for all the pairs it is part of.
    """
    key = ("open", plant_output, plant_update, controller_step)
    if key in _LOOPS:
        return _LOOPS[key]
    first = specialise(commands_pass, prefix="commands", controller_step=controller_step).commands
    then = specialise(plant_pass, prefix="plant", plant_output=plant_output,
                      plant_update=plant_update).drive

    def run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, sizes, us, ys):
        us, cs, u_out = first(ref, exo, cmd_to_in, lo, hi, slew, u_last, cs, cp, sizes, us)
        # the plant's pass sees only the inputs' and outputs' counts: compiled once per plant
        ys, ps = then(us, noise, ps, pp, sizes[:2], ys)
        return us, ys, ps, cs, u_out

    _LOOPS[key] = run
    return run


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
