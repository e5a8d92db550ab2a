"""Kind ``ilc``: iterative learning control around any other controller (periodic references).

The controller adds a learned *table*, one period of the reference, to the command of the
controller it wraps (``base``: ``feedforward``, ``pi``, ``combined``, ``none``, ...)::

    u(k) = clip( u_base(k) + u_L[phase(k)],  u_min, u_max )        phase(k) = k mod N

so the actuator never leaves its limits, whatever the table. ``N`` is the reference's samples
per period. Before a tracking run the table is *learned* over ``iterations`` iterations of
``periods`` periods each (:func:`hystctl.learning.learn`, the law of
:mod:`hystctl.learning.law`): ``u_{j+1} = Q(u_j + gain L0 e_j)``, with the convergence
condition checked on the plant's linearization (:mod:`hystctl.learning.convergence`); a gain
outside the bound is refused with the bound, unless ``force: true``. The recorded run then
replays the last table, fixed. The table is saved beside the run (``ilc_table.csv``) and can
be given back (``table: FILE``) to start from it, or to replay it with ``iterations: 0``.

Steps: :meth:`IterativeLearning.step` in plain Python (the base's own ``step``, then the
table), and the compiled :func:`ilc_two_level_step` (the DEA two-level bases) or a compiled
step made for any other base with a compiled step (:func:`ilc_step_for`); tested to agree to
1e-12. The state is ``[phase, base state...]``.

Limitation: the base's own anti-windup sees only its own command, not the table added to it;
with a table that keeps the sum inside the limits (the learning projects it there,
:func:`hystctl.learning.learn`) the actuator is saturated only where the base alone would be.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import field_validator

from hystctl.controllers.base import Controller
from hystctl.controllers.params import StrictSpec, param, spec_model
from hystctl.controllers.two_level import two_level_step
from hystctl.errors import InputError
from hystctl.learning.table import check_run
from hystctl.loop.compiled import CompiledController
from hystctl.units import Normalization

__all__ = ["IterativeLearning", "ILCSpec", "ILCParams", "ilc_two_level_step", "ilc_step_for"]


def _base_specs():
    from hystctl.controllers import CONTROLLERS
    return {k: CONTROLLERS.cls(k).Spec for k in CONTROLLERS if k != "ilc"}


class _ILCSpecBase(StrictSpec):
    """The ILC schema's own check: ``base:`` is a controller spec another kind would accept."""

    @field_validator("base", check_fields=False)
    @classmethod
    def _base(cls, v):
        specs = _base_specs()
        kind = v.get("kind")
        if kind not in specs:
            got = "missing" if kind is None else f"unknown kind {kind!r}"
            raise ValueError(f"base.kind: {got}; valid kinds: {', '.join(specs)}")
        specs[kind].model_validate(v)
        return v


class ILCParams(NamedTuple):
    """The parameters of an ILC step: the table around the base's step."""

    table: np.ndarray  # one period, command units (kV) per sample
    u_min: float
    u_max: float
    base: tuple  # the base controller's compiled parameters


@njit(inline="always", cache=True)
def _add_table(state, p, out):
    table = p.table
    i = int(state[0])
    v = out[0] + table[i]
    if not v >= p.u_min:  # also NaN: never past the limits
        v = p.u_min
    elif v > p.u_max:
        v = p.u_max
    out[0] = v
    i += 1
    if i >= table.shape[0]:
        i = 0
    state[0] = i


@njit(inline="always", cache=True)
def ilc_two_level_step(ref, k, y, state, p, out):
    """Compiled step around a DEA two-level base; ``p`` is an :class:`ILCParams`.

    ``state = [phase, base state]``; the base's :func:`two_level_step`, then the table.
    """
    two_level_step(ref, k, y, state[1:], p.base, out)
    _add_table(state, p, out)


@cache
def ilc_step_for(base_step):
    """The compiled ILC step around ``base_step`` (any compiled controller step).

    The DEA two-level step gets the importable :func:`ilc_two_level_step` (its loops are cached
    on disk); another base gets a step made here, compiled in memory once per process.
    """
    if base_step is two_level_step:
        return ilc_two_level_step

    @njit(inline="always")
    def ilc_step(ref, k, y, state, p, out):
        base_step(ref, k, y, state[1:], p.base, out)
        _add_table(state, p, out)

    return ilc_step


@dataclass
class IterativeLearning(Controller):
    """ILC: a learned periodic table added to a base controller's command (module docstring).

    Parameters
    ----------
    base : Controller or dict
        The wrapped controller, or its spec mapping (``{kind: combined, kp: 0.4}``).
    iterations : int
        Table updates before the run (0: replay the given table).
    gain, q_hz, q_order, learn, lead_s : see :mod:`hystctl.learning.law`
        Learning gain, Q cut-off [Hz] and order, learning filter (``inverse`` or ``lead``),
        lead [s] of ``lead``.
    periods : int
        Periods of the reference per iteration (the first lets the loop settle after an
        update; the error of the others is averaged, which also averages the sensor noise).
    force : bool
        Run a gain outside the convergence bound (recorded as forced).
    table_file : str, optional
        A learned table (``ilc_table.csv``) to start from; read by the learning stage.
    model : HysteresisModel, optional
        Passed to a base that takes one (DIHC).
    normalization : Normalization, optional
        Passed to the base (the plant's).
    """

    kind: ClassVar[str] = "ilc"
    spec_base: ClassVar = _ILCSpecBase
    #: the spec's model: goes to the base (DIHC); a base without one ignores it
    uses_model: ClassVar[bool] = True
    #: the runner learns the table before the recorded run (:mod:`hystctl.engine.learn`)
    learns: ClassVar[bool] = True

    base: Any = param(spec_type=dict[str, Any],
                      description="the wrapped controller, e.g. {kind: combined}")
    iterations: int = param(10, ge=0, le=500, description="table updates before the run")
    gain: float = param(0.5, gt=0, description="learning gain (ILC-1)")
    q_hz: float = param(8.0, gt=0, description="Q filter cut-off [Hz]")
    q_order: int = param(2, ge=1, le=8, description="Butterworth order of one pass")
    learn: Literal["inverse", "lead"] = param("inverse", description="learning filter")
    lead_s: float = param(0.0, ge=0, description="phase lead of learn: lead [s]")
    periods: int = param(3, ge=2, le=100, description="periods per iteration (the first "
                         "settles, the others' error is averaged)")
    force: bool = param(False, description="run a gain outside the convergence bound")
    table: Any = param(None, spec_type=str | None, description="a learned table to start "
                       "from (ilc_table.csv of an earlier run), relative to the spec")
    model: Any = None
    normalization: Normalization | None = None
    _table: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if isinstance(self.base, dict):
            self.base = self._build_base(self.base)
        if not isinstance(self.base, Controller):
            raise InputError("ilc.base: expected a controller or its spec mapping")
        if isinstance(self.base, IterativeLearning):
            raise InputError("ilc.base: an ILC cannot wrap another ILC")
        if len(self.base.commands) != 1:
            raise InputError(f"ilc.base: the table is added to one command; "
                             f"{self.base.kind} commands {len(self.base.commands)}")
        self.commands = tuple(self.base.commands)
        self.references = tuple(self.base.references)
        if self.dt is None:
            self.dt = self.base.dt
        if self.limits is None:
            self.limits = self.base.limits
        if self.limits is None:
            raise InputError("ilc: actuator limits are needed (the command is clipped to them)")
        lo, hi = (float(x) for x in self.limits)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"ilc.limits: need finite u_min < u_max, got {lo}, {hi}")
        self.limits = (lo, hi)
        for name in ("gain", "q_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise InputError(f"ilc.{name}: must be a finite number > 0, got {v!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 0):
            raise InputError(f"ilc.iterations: expected an integer >= 0, got {self.iterations!r}")
        if not (isinstance(self.periods, int) and self.periods >= 2):
            raise InputError(f"ilc.periods: expected an integer >= 2, got {self.periods!r}")
        if self.learn not in ("inverse", "lead"):
            raise InputError(f"ilc.learn: {self.learn!r}; valid: inverse, lead")
        self.table_file = self.table if isinstance(self.table, str) else None
        given = None if self.table is None or isinstance(self.table, str) else self.table
        self.set_table(np.zeros(1) if given is None else given)

    @classmethod
    def check_run(cls, ctrl_spec, **kw) -> None:
        """Spec-time checks (:func:`hystctl.learning.table.check_run`)."""
        check_run(ctrl_spec, cls, **kw)

    def _build_base(self, spec: dict) -> Controller:
        from hystctl.controllers import CONTROLLERS
        kind = spec.get("kind")
        if kind == "ilc" or kind not in CONTROLLERS:
            raise InputError(f"ilc.base.kind: {kind!r} is not a controller to wrap; valid: "
                             f"{', '.join(k for k in CONTROLLERS if k != 'ilc')}")
        cls = CONTROLLERS.cls(kind)
        params = {k: v for k, v in cls.Spec.model_validate(spec).model_dump().items()
                  if k not in ("kind", "name")}
        params.update(dt=self.dt, limits=self.limits)
        if self.normalization is not None:
            params["normalization"] = self.normalization
        if getattr(cls, "uses_model", False):
            params["model"] = self.model
        return cls(**params)

    # -- the table -----------------------------------------------------------------------
    def set_table(self, table) -> None:
        """Use ``table`` (one period, command units, kV) from the next sample of phase 0."""
        t = np.ascontiguousarray(table, dtype=float).ravel()
        if t.size == 0 or not np.all(np.isfinite(t)):
            raise InputError("ilc: the table must be a non-empty array of finite numbers")
        self._table = t.copy()

    @property
    def learned_table(self) -> np.ndarray:
        """The table in use (a copy), command units per sample of one period."""
        return self._table.copy()

    # -- state and step ----------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """``[phase, base state...]``: phase 0, the base at rest (the compiled step's layout)."""
        return np.concatenate([[0.0], np.asarray(self.base.initial_state(), dtype=float)])

    def step(self, r, y, state):
        """The base's command plus the table at the current phase, clipped to the limits."""
        state = np.asarray(state, dtype=float)
        u, base_state = self.base.step(r, y, state[1:])
        phase = int(state[0]) % self._table.size
        v = float(np.ravel(u)[0]) + float(self._table[phase])
        lo, hi = self.limits
        nxt = np.concatenate([[float((phase + 1) % self._table.size)],
                              np.asarray(base_state, dtype=float)])
        return (lo if not v >= lo else min(v, hi)), nxt

    def bind(self, dt: float) -> None:
        """Bind the sample time of this controller and of the base."""
        super().bind(dt)
        self.base.bind(dt)

    def bind_plant(self, plant) -> None:
        """Bind the base to the plant (its Python step may read the plant's layout)."""
        self.base.bind_plant(plant)

    def compiled(self, plant, dt: float):
        """The compiled step (:func:`ilc_step_for` the base's), or None when the base has none."""
        from hystctl.controllers.base import PYTHON_STEPS
        from hystctl.loop.compiled import compiled_steps_apply

        self.bind(dt)
        if not compiled_steps_apply(self.base, PYTHON_STEPS):
            return None
        cb = self.base.compiled(plant, dt)
        if cb is None:
            return None
        params = ILCParams(self._table, float(self.limits[0]), float(self.limits[1]), cb.params)
        return CompiledController(ilc_step_for(cb.step), params)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (``meta.json``)."""
        return {"kind": self.kind, "dt": self.dt, "limits": list(self.limits),
                "base": self.base.to_dict(), "iterations": self.iterations,
                "gain": self.gain, "q_hz": self.q_hz, "q_order": self.q_order,
                "learn": self.learn, "lead_s": self.lead_s, "periods": self.periods,
                "force": self.force, "table": self.table_file,
                "table_samples": int(self._table.size)}


IterativeLearning.Spec = ILCSpec = spec_model(IterativeLearning, "ILCSpec")
