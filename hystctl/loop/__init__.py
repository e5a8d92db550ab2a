"""The loop: a plant driven by a controller (or open loop), sample by sample.

One loop composes any plant with any controller (:mod:`hystctl.plants`,
:mod:`hystctl.controllers`). Timing per sample ``k`` (both paths): the sensor reads
``y(k)``, the controller computes its commands from ``r(k)`` and ``y(k)``, the inputs (the
commanded ones and the exogenous signals, e.g. a load profile) are limited to their slew rate
and range and held for one sample ``Ts``.

Two paths, same samples:

* **compiled** (:func:`simulate` when both parts have compiled steps): the loop of
  :mod:`hystctl.loop.template`, specialised to the pair (:mod:`hystctl.loop.compiled`); for a
  controller that does not read the plant's outputs (a pure feedforward), the loop that
  computes every command first and then the plant over them (the same samples, faster);
* **Python** (:func:`simulate_reference`, and :func:`simulate` when a part has no compiled
  step or overrides its parent's Python step): a plain loop over the parts' Python steps,
  ``plant.output``, ``controller.step``, ``plant.update``. For the built-in parts it is the
  independent reference of the compiled path (agreement 1e-12).

A controller with ``preview = p`` (:mod:`hystctl.controllers.base`) is handed ``r(k + p)`` on
both paths (the reference known in advance; ``ahead`` carries it across chunks).

Both continue from a :class:`LoopState`, so a run split into chunks gives exactly the samples
of one call (the noise is seeded per sample, :mod:`hystctl.noise`), and a runner can write
data as it goes. A part that raises in the middle of a call raises :class:`PartialRun`, which
carries every sample computed before the failure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hystctl.errors import InputError, RunError
from hystctl.interrupts import through_compiled
from hystctl.loop.compiled import (
    CompiledController,
    CompiledPlant,
    compiled_steps_apply,
    loop_for,
)
from hystctl.loop.nulls import NULL_PARAMS, null_step
from hystctl.noise import noise_matrix

__all__ = [
    "LoopResult",
    "LoopState",
    "PartialRun",
    "CompiledPlant",
    "CompiledController",
    "simulate",
    "simulate_reference",
    "previewed",
    "respond",
    "loop_path",
    "loop_limits",
    "loop_sizes",
]


@dataclass
class LoopState:
    """Where a run stands after a call: pass it to the next call to continue.

    Attributes
    ----------
    plant : ndarray
        Plant state (:meth:`Plant.initial_state` layout).
    controller : ndarray
        Controller state (:meth:`Controller.initial_state` layout).
    k : int
        Samples simulated so far (selects the time and the noise of the next sample).
    seed : int
        Sensor-noise seed of the run.
    u_last : ndarray or None
        The inputs applied at the last sample (where the slew limit continues from).
    """

    plant: np.ndarray
    controller: np.ndarray
    k: int = 0
    seed: int = 0
    u_last: np.ndarray | None = None


@dataclass
class LoopResult:
    """Samples of a run, by signal name.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time in s (``k Ts``, continuing across chunks; computed when first read).
    references : dict of ndarray
        ``{"r": ...}`` (one reference) or ``{"r_<output>": ...}``; empty open loop.
    inputs, outputs : dict of ndarray
        The plant's inputs as applied (within the limits) and its measured outputs, by name.
    plant : Plant
        Gives the derived columns (e.g. the DEA paper's normalized units).
    path : str
        ``"compiled"`` or ``"python"``, and why when python.

    Any column is also an attribute (``res.u``, ``res.y``, ``res.r``, ``res.y_n``...); the
    derived columns are computed when first read.
    """

    k0: int
    dt: float
    references: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    plant: Any = None
    path: str = "compiled"
    _derived: dict | None = field(default=None, repr=False, compare=False)
    _t: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def t(self) -> np.ndarray:
        """Sample times ``(k0 + k) Ts`` in s."""
        if self._t is None:
            n = len(next(iter(self.inputs.values()))) if self.inputs else 0
            self._t = (self.k0 + np.arange(n)) * self.dt
        return self._t

    def columns(self) -> dict[str, np.ndarray]:
        """Every column in ``data.csv`` order: t, references, inputs, outputs, derived."""
        cols = {"t": self.t, **self.references, **self.inputs, **self.outputs}
        cols.update(self.derived())
        return cols

    def derived(self) -> dict[str, np.ndarray]:
        """The plant's derived columns (:meth:`Plant.derived_columns`)."""
        if self._derived is None:
            base = {**self.references, **self.inputs, **self.outputs}
            self._derived = dict(self.plant.derived_columns(base)) if self.plant else {}
        return self._derived

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        for group in (self.references, self.inputs, self.outputs):
            if name in group:
                return group[name]
        derived = self.derived()
        if name in derived:
            return derived[name]
        raise AttributeError(f"LoopResult has no column {name!r}")

    def __len__(self) -> int:
        return len(next(iter(self.inputs.values()))) if self.inputs else 0

    def to_pandas(self):
        """DataFrame of :meth:`columns`."""
        import pandas as pd

        return pd.DataFrame(self.columns())


class PartialRun(RunError):
    """A part failed during a call; ``result`` and ``state`` hold what was computed before."""

    def __init__(self, message: str, result: LoopResult, state: LoopState) -> None:
        super().__init__(message)
        self.result = result
        self.state = state


# -- preparing a call ---------------------------------------------------------------------------
def _reference(r, n_ref: int) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    if r.ndim == 1:
        r = r.reshape(-1, 1)
    if r.ndim != 2 or r.shape[0] == 0 or r.shape[1] != n_ref:
        raise InputError(f"loop: the reference must have shape (n,) or (n, {n_ref}) with n > 0, "
                         f"got {np.shape(r)}")
    if not np.all(np.isfinite(r)):
        raise InputError("loop: the reference contains NaN or infinite values")
    return np.ascontiguousarray(r)


def previewed(ref: np.ndarray, ahead, p: int) -> np.ndarray:
    """The reference the controller is handed: ``r(k + p)`` (``Controller.preview``); the
    simulated loops and the paced rig loop alike.

    ``ahead``: the reference's samples after this call's last (the next chunk's first ones);
    missing samples hold the last value (the run ends here).
    """
    if p <= 0:
        return ref
    extra = np.zeros((0, ref.shape[1])) if ahead is None else _reference_rows(ahead, ref.shape[1])
    if extra.shape[0] < p:
        last = extra[-1] if extra.shape[0] else ref[-1]
        extra = np.vstack([extra, np.repeat(last[None, :], p - extra.shape[0], axis=0)])
    n = ref.shape[0]
    out = np.empty_like(ref)  # one copy: r(p), ..., r(n - 1), then the p samples ahead
    k = max(n - p, 0)
    out[:k] = ref[p:]
    out[k:] = extra[max(p - n, 0):p]
    return out


def _reference_rows(r, n_ref: int) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    if r.ndim == 1:
        r = r.reshape(-1, 1)
    if r.ndim != 2 or r.shape[1] != n_ref or not np.all(np.isfinite(r)):
        raise InputError(f"loop: ahead must be finite reference samples of shape (m,) or "
                         f"(m, {n_ref}), got {np.shape(r)}")
    return r


def _limits(plant, commands, limits, slew, dt):
    names = plant.input_names
    plim = plant.input_limits
    lo = np.array([plim[n][0] for n in names], dtype=float)
    hi = np.array([plim[n][1] for n in names], dtype=float)
    rate = np.full(len(names), np.inf)
    for name, (a, b) in (limits or {}).items():
        i = names.index(name)
        if a < lo[i] - 1e-12 or b > hi[i] + 1e-12:
            raise InputError(
                f"loop: controller limits ({a}, {b}) of {name} exceed the plant's limits "
                f"({lo[i]}, {hi[i]})"
            )
        lo[i], hi[i] = max(a, lo[i]), min(b, hi[i])
    for name, v in (slew or {}).items():
        rate[names.index(name)] = float(v) * dt
    return lo, hi, rate


def _exogenous(plant, exo, n: int, commanded: set[str]) -> np.ndarray:
    names = plant.input_names
    out = np.empty((n, len(names)))
    rest = plant.rest_input()
    exo = dict(exo or {})
    for i, name in enumerate(names):
        if name in exo:
            if name in commanded:
                raise InputError(f"loop: input {name!r} is commanded by the controller; it "
                                 "cannot also be given as a signal")
            v = np.asarray(exo.pop(name), dtype=float).ravel()
            if v.size != n or not np.all(np.isfinite(v)):
                raise InputError(f"loop: the signal of input {name!r} must have {n} finite "
                                 f"values, got {v.size}")
            out[:, i] = v
        elif name not in commanded:
            out[:, i] = rest[i]
        # a commanded input's column is overwritten by the command every sample (both loops):
        # it is left unfilled
    if exo:
        raise InputError(f"loop: the plant has no input(s) {', '.join(sorted(exo))}; its "
                         f"inputs: {', '.join(names)}")
    return out


def _bind(plant, controller, dt):
    from hystctl.signals.sampling import check_dt

    dt = check_dt(dt)
    if controller is None:
        return dt, (), ()
    commands = tuple(controller.commands)
    refs = tuple(controller.references)
    for name in commands:
        if name not in plant.input_names:
            raise InputError(f"loop: the controller commands {name!r}, which plant "
                             f"{plant.kind} does not have (inputs: "
                             f"{', '.join(plant.input_names)})")
    for name in refs:
        if name not in plant.output_names:
            raise InputError(f"loop: the controller tracks {name!r}, which plant {plant.kind} "
                             f"does not have (outputs: {', '.join(plant.output_names)})")
    controller.bind(dt)
    if hasattr(controller, "bind_plant"):
        controller.bind_plant(plant)
    return dt, commands, refs


def _controller_limits(controller, commands):
    if controller is None or getattr(controller, "limits", None) is None or not commands:
        return {}
    lim = controller.limits
    if isinstance(lim, dict):
        return {k: tuple(v) for k, v in lim.items()}
    return {commands[0]: tuple(lim)}


def loop_limits(plant, controller, dt: float, *, limits: dict | None = None,
                slew: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The range and the largest change per sample of every plant input, as :func:`simulate`
    applies them: the plant's limits tightened by the controller's and by ``limits``.

    Returns
    -------
    lo, hi, rate : ndarray, shape (n_inputs,)
        In input units; ``rate`` per sample (``inf``: no slew limit).
    """
    commands = tuple(controller.commands) if controller is not None else ()
    lim = dict(_controller_limits(controller, commands))
    lim.update(limits or {})
    return _limits(plant, commands, lim, slew, dt)


def loop_path(plant, controller, dt: float) -> tuple[str, CompiledPlant | None,
                                                         CompiledController | None]:
    """Which path :func:`simulate` takes, and the compiled parts when compiled.

    Returns
    -------
    path : str
        ``"compiled"``, or ``"python (...)"`` saying which part has no applicable compiled step.
    """
    from hystctl.controllers.base import PYTHON_STEPS

    cp = plant.compiled(dt) if compiled_steps_apply(plant, ("output", "update")) else None
    if cp is None:
        return f"python (plant {type(plant).__name__} has no compiled step)", None, None
    if controller is None:
        return "compiled", cp, CompiledController(null_step, NULL_PARAMS, reads_outputs=False)
    cc = (controller.compiled(plant, dt)
          if compiled_steps_apply(controller, PYTHON_STEPS) else None)
    if cc is None:
        return (f"python (controller {type(controller).__name__} has no compiled step of its "
                "own)"), None, None
    return "compiled", cp, cc


def _initial(plant, controller, state, seed):
    seed = int(seed)
    if state is None:
        cstate = controller.initial_state() if controller is not None else np.zeros(0)
        return LoopState(np.asarray(plant.initial_state(), dtype=float).copy(),
                         np.asarray(cstate, dtype=float).copy(), 0, seed,
                         np.asarray(plant.rest_input(), dtype=float).copy())
    if not isinstance(state, LoopState):
        raise InputError("loop: state must be the LoopState returned by an earlier call")
    if state.seed != seed:
        raise InputError(
            f"loop: the run was started with seed {state.seed}, this call passes seed {seed}"
        )
    if state.plant.shape != np.shape(plant.initial_state()):
        raise InputError("loop: the state's plant part does not fit this plant")
    if controller is not None and state.controller.shape != np.shape(
            controller.initial_state()):
        raise InputError("loop: the state's controller part does not fit this controller")
    u_last = state.u_last if state.u_last is not None else plant.rest_input()
    return LoopState(state.plant, state.controller, state.k, seed,
                     np.asarray(u_last, dtype=float))


def _result(plant, refs, ref, us, ys, dt, k0, path) -> LoopResult:
    n = us.shape[0]
    # columns as views (a (n, 1) array's column is contiguous): no copy of a long run
    if not refs:
        references = {}
    elif len(refs) == 1:
        references = {"r": ref[:n, 0]}
    else:
        references = {f"r_{name}": ref[:n, j] for j, name in enumerate(refs)}
    inputs = {name: us[:, i] for i, name in enumerate(plant.input_names)}
    outputs = {name: ys[:, i] for i, name in enumerate(plant.output_names)}
    return LoopResult(k0, dt, references, inputs, outputs, plant, path)


# -- the two paths ------------------------------------------------------------------------------
def _run(plant, controller, r, dt, *, seed, state, exo, limits, slew, force_python,
         ahead=None):
    dt, commands, refs = _bind(plant, controller, dt)
    n_ref = max(len(refs), 1)
    ref = _reference(r, n_ref) if controller is not None else np.zeros((_length(exo, r), 1))
    n = ref.shape[0]
    # what the controller is handed: r(k + preview), the reference known in advance
    ref_c = previewed(ref, ahead, int(getattr(controller, "preview", 0) or 0))
    exo_arr = _exogenous(plant, exo, n, set(commands))
    lim = dict(_controller_limits(controller, commands))
    lim.update(limits or {})
    lo, hi, rate = _limits(plant, commands, lim, slew, dt)
    cmd_idx = np.array([plant.input_names.index(c) for c in commands], dtype=np.int64)
    st = _initial(plant, controller, state, seed)
    noise = noise_matrix(st.seed, st.k, n, plant.n_noise)
    if force_python:
        path, cp, cc = "python (reference)", None, None
    else:
        path, cp, cc = loop_path(plant, controller, dt)
    if cp is not None:
        run = loop_for(cp.output, cp.update, cc.step, reads_outputs=cc.reads_outputs)
        with through_compiled():  # Ctrl-C / SIGTERM during the call: the run is INTERRUPTED
            us, ys, ps, cs, u_last = run(
                ref_c, exo_arr, noise, cmd_idx, lo, hi, rate, st.u_last, st.plant, cp.params,
                st.controller, cc.params, loop_sizes(exo_arr.shape[1], len(plant.output_names),
                                                     len(commands)),
                np.empty((n, exo_arr.shape[1])), np.empty((n, len(plant.output_names))),
            )
    else:
        us, ys, ps, cs, u_last, err = _python_loop(
            plant, controller, ref_c, exo_arr, noise, cmd_idx, lo, hi, rate, st, dt, refs)
        if err is not None:
            res = _result(plant, refs, ref, us, ys, dt, st.k, path)
            new = LoopState(ps, cs, st.k + us.shape[0], st.seed, u_last)
            raise PartialRun(err, res, new)
    res = _result(plant, refs, ref, us, ys, dt, st.k, path)
    return res, LoopState(ps, cs, st.k + n, st.seed, u_last)


def loop_sizes(n_in: int, n_out: int, n_cmd: int) -> tuple:
    """The ``sizes`` argument of the compiled loop (:func:`hystctl.loop.template.run`): tuples
    of ``n_in``, ``n_out`` and ``n_cmd`` items, whose lengths the loop is compiled for."""
    return ((0.0,) * n_in, (0.0,) * n_out, (0.0,) * n_cmd)


def _length(exo, r) -> int:
    for v in (exo or {}).values():
        return int(np.asarray(v).shape[0])
    if r is not None:
        return int(np.asarray(r).shape[0])
    raise InputError("loop: an open-loop run needs an input signal")


def _safe_value(plant, i: int) -> float:
    """The value input ``i`` rests at (:meth:`Plant.rest_input`): a simulated actuator's
    safe value."""
    try:
        return float(np.asarray(plant.rest_input(), dtype=float).ravel()[i])
    except Exception:  # noqa: BLE001 - a user's plant: the message must still be given
        return float("nan")


def _python_loop(plant, controller, ref, exo, noise, cmd_idx, lo, hi, rate, st, dt, refs):
    n, n_in = exo.shape
    n_out = len(plant.output_names)
    us = np.empty((n, n_in))
    ys = np.empty((n, n_out))
    ps = np.array(st.plant, dtype=float)
    cs = np.array(st.controller, dtype=float)
    u_last = np.array(st.u_last, dtype=float)
    one_ref = len(refs) <= 1
    for k in range(n):
        try:
            y = np.asarray(plant.output(ps, noise[k]), dtype=float).ravel()
            if y.size != n_out:
                raise InputError(f"plant {plant.kind}: output() returned {y.size} values, "
                                 f"expected {n_out} ({', '.join(plant.output_names)})")
            if not np.all(np.isfinite(y)):
                bad = int(np.argmax(~np.isfinite(y)))
                raise RunError(f"plant {plant.kind}: output() returned {float(y[bad])!r} for "
                               f"{plant.output_names[bad]}, not a finite measurement")
            u = exo[k].copy()
            if controller is not None and cmd_idx.size:
                out = controller.step(ref[k, 0] if one_ref else ref[k].copy(),
                                      y[0] if n_out == 1 else y.copy(), cs)
                if not (isinstance(out, tuple) and len(out) == 2):
                    raise InputError(f"controller {type(controller).__name__}: step() must "
                                     f"return (command(s), state), got {type(out).__name__}")
                c, cs_next = out
                c = np.asarray(c, dtype=float).ravel()
                if c.size != cmd_idx.size:
                    raise InputError(f"controller {type(controller).__name__}: step() returned "
                                     f"{c.size} commands, expected {cmd_idx.size}")
                if not np.all(np.isfinite(c)):
                    # never clipped into range as if it were a command: the run fails here,
                    # and this sample is not applied (the actuator stays at its safe value)
                    bad = int(np.argmax(~np.isfinite(c)))
                    raise RunError(
                        f"controller {type(controller).__name__}: step() returned "
                        f"{float(c[bad])!r} for {plant.input_names[cmd_idx[bad]]}, not a "
                        f"finite command; the actuator is left at its safe value "
                        f"{_safe_value(plant, cmd_idx[bad]):g}")
                u[cmd_idx] = c
            u = np.minimum(np.maximum(u, u_last - rate), u_last + rate)
            u = np.where(u >= lo, u, lo)  # a NaN command goes to the lower limit
            u = np.minimum(u, hi)
            ps = np.asarray(plant.update(u, ps, dt), dtype=float)
            if controller is not None and cmd_idx.size:
                cs = np.asarray(cs_next, dtype=float)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - reported with the samples so far
            from hystctl.errors import HystctlError

            what = exc.message if isinstance(exc, HystctlError) else f"{type(exc).__name__}: {exc}"
            if isinstance(exc, SystemExit):  # a part's own code ended itself: its failure
                what = f"a part's code called sys.exit({exc.code!r})"
            return us[:k], ys[:k], ps, cs, u_last, \
                f"sample {st.k + k} (t = {(st.k + k) * dt:g} s): {what}"
        us[k] = u
        ys[k] = y
        u_last = u
    return us, ys, ps, cs, u_last, None


def simulate(plant, controller, r, dt: float, *, seed: int = 0, state: LoopState | None = None,
             exo: dict[str, Any] | None = None, limits: dict | None = None,
             slew: dict | None = None, ahead=None) -> tuple[LoopResult, LoopState]:
    """Run a plant under a controller, compiled when both parts have compiled steps.

    Parameters
    ----------
    plant : Plant
    controller : Controller
        Its ``dt`` is bound to the loop's (or must equal it); its limits inside the plant's.
    r : array_like, shape (n,) or (n, n_references)
        References of the controller's ``references``, in the plant's output units (mm for
        the DEA twin).
    dt : float
        Sample time Ts in s.
    seed : int
        Sensor-noise seed (must equal ``state.seed`` when continuing).
    state : LoopState, optional
        Returned by an earlier call to continue the run; default: everything at rest.
    exo : dict, optional
        ``{input: array (n,)}`` for plant inputs the controller does not command (a load
        profile); the others rest at :meth:`Plant.rest_input`.
    limits : dict, optional
        ``{input: (lo, hi)}`` tighter than the plant's (a spec's actuator limits).
    slew : dict, optional
        ``{input: largest rate}`` in input units per second.
    ahead : array_like, optional
        For a controller with ``preview > 0`` (:mod:`hystctl.controllers.base`): the
        reference's samples after this call's last, when the run continues in another call
        (at least ``preview`` of them). Default: the last reference held (the run ends here).

    Returns
    -------
    result : LoopResult
    state : LoopState

    Raises
    ------
    PartialRun
        A Python part raised; the samples before it are in ``exc.result``.
    """
    return _run(plant, controller, r, dt, seed=seed, state=state, exo=exo, limits=limits,
                slew=slew, force_python=False, ahead=ahead)


def simulate_reference(plant, controller, r, dt: float, *, seed: int = 0,
                       state: LoopState | None = None, exo: dict[str, Any] | None = None,
                       limits: dict | None = None, slew: dict | None = None, ahead=None,
                       ) -> tuple[LoopResult, LoopState]:
    """:func:`simulate` on the plain Python path (the independent reference; slow)."""
    return _run(plant, controller, r, dt, seed=seed, state=state, exo=exo, limits=limits,
                slew=slew, force_python=True, ahead=ahead)


def respond(plant, u, dt: float, *, seed: int = 0, state=None, start: int = 0,
            reference: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop response of ``plant`` to applied inputs (:meth:`Plant.respond`).

    Parameters
    ----------
    u : array_like, shape (n,) or (n, n_inputs)
        Inputs; 1-D drives the first input.
    state : ndarray, optional
        The plant's state to continue from.
    start : int
        Index of the first sample in the run (selects the noise).
    reference : bool
        Take the plain Python path.

    Returns
    -------
    y : ndarray, shape (n,) or (n, n_outputs)
    state : ndarray
    """
    u = np.asarray(u, dtype=float)
    names = plant.input_names
    if u.ndim == 1:
        if u.size == 0:
            raise InputError(f"{plant.kind}.respond: expected a non-empty input")
        exo = {names[0]: u}
    elif u.ndim == 2 and u.shape[1] == len(names) and u.shape[0] > 0:
        exo = {name: u[:, i] for i, name in enumerate(names)}
    else:
        raise InputError(f"{plant.kind}.respond: expected shape (n,) or (n, {len(names)}), got "
                         f"{u.shape}")
    for name, v in exo.items():
        if not np.all(np.isfinite(v)):
            raise InputError(f"{plant.kind}.respond: the input {name!r} contains NaN or "
                             "infinite values")
    if state is not None:
        state = np.array(state, dtype=float)
        if state.shape != np.shape(plant.initial_state()):
            raise InputError(f"{plant.kind}.respond: state has shape {state.shape}, expected "
                             f"{np.shape(plant.initial_state())}")
        state = LoopState(state, np.zeros(0), int(start), int(seed), None)
    elif start:
        state = LoopState(np.asarray(plant.initial_state(), dtype=float), np.zeros(0),
                          int(start), int(seed), None)
    res, st = _run(plant, None, None, dt, seed=seed, state=state, exo=exo, limits=None,
                   slew=None, force_python=reference)
    ys = np.column_stack([res.outputs[n] for n in plant.output_names])
    return (ys[:, 0] if ys.shape[1] == 1 else ys), st.plant
