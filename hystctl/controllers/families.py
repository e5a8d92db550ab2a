"""Feedforward from the generalized PI, Preisach and Bouc–Wen families, compiled and in Python.

The DEA paper's two-level structure (:mod:`hystctl.controllers.two_level`) with a family's
model as the feedforward ``FF``: an inverse-direction model (identified output -> input, as
DIHC) is *evaluated* on the normalized reference; a forward model is *inverted* sample by sample
with its exact solve (:mod:`hystctl.inverse.families`). One compiled step per family
(:func:`gpi_ff_step`, :func:`preisach_ff_step`, :func:`bouc_wen_ff_step`, the loop's
``controller_step`` interface), each the feedforward followed by
:func:`~hystctl.controllers.two_level.two_level_tail` (linear map, PI, anti-windup, clip): the
same maths as the Python step :meth:`FamilyFF.python_step` (the reference the compiled loop is
tested against).

Parameters of a step: ``p[0]`` the :class:`~hystctl.controllers.two_level.ControllerParams`
(with ``ff.mode = FF_NONE``), then ``mode`` (``FF_EVAL``/``FF_INVERT``) and the family's own
(``p[1:]``). Controller state: ``[I, v_ff_prev, model state...]``; the Preisach step also keeps
its ``K`` band ramps at the end of the state (scratch, rewritten every sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from hystctl.controllers.two_level import FF_EVAL, FF_INVERT, reference_n, two_level_tail
from hystctl.errors import InputError, NotInvertibleError
from hystctl.inverse.bouc_wen import solve_step as bw_solve
from hystctl.inverse.gpi import solve_step as gpi_solve
from hystctl.inverse.preisach import solve_step as preisach_solve
from hystctl.models.bouc_wen import BoucWenModel, bw_step
from hystctl.models.gpi import GPIModel, gpi_step
from hystctl.models.preisach import PreisachModel, preisach_step

__all__ = ["FamilyFF", "family_feedforward", "gpi_ff_step", "preisach_ff_step",
           "bouc_wen_ff_step"]


@njit(inline="always", cache=True)
def gpi_ff_step(ref, k, y, state, p, out):
    """Two-level step with a generalized PI feedforward; ``p[1:] = (mode, r, w, c, b, scale)``."""
    r_n = reference_n(ref, k, p[0])
    s = state[2:]
    if p[1] == 1:
        ff = gpi_step(r_n, p[2], p[3], p[4], p[5], s)
    else:
        ff = gpi_solve(r_n, state[1], p[2], p[3], p[4], p[5], s, p[6])
        state[1] = ff
    two_level_tail(r_n, ff, y, state, p[0], out)


@njit(inline="always", cache=True)
def preisach_ff_step(ref, k, y, state, p, out):
    """Two-level step with a Preisach feedforward; ``p[1:] = (mode, lo, h, t, w, b, m)``."""
    r_n = reference_n(ref, k, p[0])
    m = p[7]
    g = state[2:2 + m]
    rho = state[2 + m:]
    if p[1] == 1:
        ff = preisach_step(r_n, p[2], p[3], p[4], p[5], p[6], g, rho)
    else:
        ff = preisach_solve(r_n, p[2], p[3], p[5], p[6], g, rho)
        state[1] = ff
    two_level_tail(r_n, ff, y, state, p[0], out)


@njit(inline="always", cache=True)
def bouc_wen_ff_step(ref, k, y, state, p, out):
    """Two-level step with a Bouc–Wen feedforward;
    ``p[1:] = (mode, kx, kw, rho, sigma, n, b, substeps, scale)``."""
    r_n = reference_n(ref, k, p[0])
    st = state[2:]
    if p[1] == 1:
        ff = bw_step(r_n, st, p[2], p[3], p[4], p[5], p[6], p[7], p[8])
    else:
        ff = bw_solve(r_n, st, p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9])
        state[1] = ff
    two_level_tail(r_n, ff, y, state, p[0], out)


@dataclass
class FamilyFF:
    """A family model prepared as the feedforward of a two-level controller.

    Attributes
    ----------
    mode : int
        ``FF_EVAL`` (evaluate an inverse-direction model) or ``FF_INVERT``.
    model : GPIModel, PreisachModel or BoucWenModel
        The model applied (the wrapped one of a ``kind: inverse``).
    step : numba dispatcher
        The compiled controller step of the family.
    params : tuple
        The family's part of the step's parameters (``p[1:]``).
    n_states : int
        Feedforward states kept after ``[I, v_ff_prev]``.
    """

    mode: int
    model: Any
    step: Any
    params: tuple
    n_states: int

    def initial_state(self) -> np.ndarray:
        """The feedforward's state at rest: the model's ``"zero"`` state (plus scratch)."""
        s = self.model.initial_state(0.0, "zero")
        if isinstance(self.model, PreisachModel):
            return np.concatenate([s, np.zeros(self.model.n_levels)])
        return s

    def python_step(self, r_n: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        """One sample in Python: the feedforward value and the new state (a new array)."""
        from hystctl.inverse.families import family_inverse

        m = self.model
        n_model = m.initial_state(0.0, "zero").size
        st = np.array(state[:n_model])
        if self.mode == FF_EVAL:
            v, st = m.predict(np.array([r_n]), state=st)
            u = r_n
        else:
            v, st = family_inverse(m, np.array([r_n]), st)
            u = float(v[0])
        rest = np.array(state[n_model:])
        if isinstance(m, PreisachModel):
            rest = m.ramps(u)  # the compiled step's scratch: the band ramps at the input
        return float(v[0]), np.concatenate([st, rest])


def family_feedforward(model) -> FamilyFF | None:
    """The feedforward of a family model, or None for another kind (module docstring).

    Raises
    ------
    NotInvertibleError
        A forward model without an inverse (the reason, from the family's check).
    """
    direction = getattr(model, "direction", None)
    if getattr(model, "kind", None) == "inverse" and hasattr(model, "of"):
        model = model.of
        direction = "inverse" if getattr(model, "direction", None) == "inverse" else "forward"
    if not isinstance(model, GPIModel | PreisachModel | BoucWenModel):
        return None
    mode = FF_EVAL if direction == "inverse" else FF_INVERT
    if mode == FF_INVERT:
        from hystctl.inverse.families import check_family

        try:
            check_family(model)
        except NotInvertibleError as exc:
            raise NotInvertibleError(f"feedforward.model: {exc.message}") from None
        except InputError as exc:
            raise InputError(f"feedforward.model: {exc.message}") from None
    scale = float(np.ptp(model.input_range)) if getattr(model, "input_range", None) else 1.0
    if isinstance(model, GPIModel):
        params = (mode, np.ascontiguousarray(model.thresholds), np.ascontiguousarray(
            model.weights), np.ascontiguousarray(model.poly), float(model.bias), scale)
        return FamilyFF(mode, model, gpi_ff_step, params, model.n_operators)
    if isinstance(model, PreisachModel):
        lo, _ = model.input_range
        params = (mode, float(lo), float(model.step), float(model.transition),
                  np.ascontiguousarray(model.weights), float(model.bias), int(model.n_operators))
        return FamilyFF(mode, model, preisach_ff_step, params,
                        model.n_operators + model.n_levels)
    params = (mode, *(float(x) for x in model.params()[:6]), int(model.substeps), scale)
    return FamilyFF(mode, model, bouc_wen_ff_step, params, 2)

