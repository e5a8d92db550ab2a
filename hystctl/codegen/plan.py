"""What the generated C computes: a controller's compiled step and its limits, as plain numbers.

A :class:`Plan` is read from a controller built by the project (from a spec, or from a model
file), never from the spec text itself: the generated code then has the very parameters the
compiled loop runs with (:meth:`hystctl.controllers.two_level.TwoLevel.loop_params`,
:meth:`hystctl.controllers.crpi_ff.CRPICompensator.loop_params`). Two steps are generated:

``two_level``
    the DEA paper's structure (:mod:`hystctl.controllers.two_level`): kinds ``none``,
    ``feedforward`` (DIHC: an inverse-direction MPIM or PI model evaluated, or a forward one
    inverted exactly per sample), ``pi`` and ``combined``;
``crpi``
    the piezo paper's inverse CRPI compensator (:mod:`hystctl.controllers.crpi_ff`): kinds
    ``crpi_ff`` and ``crpi_split``, inverses ``analytic`` (eqs. 14, 19-21), ``exact`` and
    ``linear``, with the coupling network (eq. 8).

The limits are those of the loop that would drive the plant: the rig's declared ranges, slew
rates and safe values for a ``kind: rig`` plant (:class:`hystctl.rig.paced.PacedLoop`), the
plant's ranges tightened by the controller's for a simulated one (:func:`hystctl.loop.simulate`;
no slew limit, the safe value is the plant's rest input).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.errors import InputError

__all__ = ["Plan", "plan_for", "plan_from_file", "plan_from_model_file", "plan_from_spec",
           "PRECISIONS"]

#: ``--precision`` -> the C type
PRECISIONS = {"float64": "double", "float32": "float"}


@dataclass
class Plan:
    """The numbers of a generated controller (module docstring).

    Attributes
    ----------
    step : {"two_level", "crpi"}
        Which compiled step the C reproduces.
    params : dict
        The step's parameters by name (``ControllerParams.flat()`` or ``CRPIParams``'s fields).
    n_ref, n_out, n_cmd : int
        References handed to the step, the plant's outputs it reads, commands it returns.
    preview : int
        The step is handed ``r(k + preview)`` (:mod:`hystctl.controllers.base`).
    lo, hi, slew, safe : ndarray, shape (n_cmd,)
        Per command: the range, the largest change per *sample* (``inf``: none) and the safe
        value, in the command's units; ``safe`` is also where the slew limit starts.
    commands, outputs : tuple of str
        Names of the commands and of the plant's outputs (the order of ``u`` and ``y``).
    units : dict
        Unit of every command and output.
    controller : Controller
        The project's controller (its compiled step is the reference of the tests).
    plant : Plant or None
        The plant the step was bound to (its layout; None for a model file).
    dt : float
        Sample time ``Ts`` [s].
    compiled : CompiledController
        The project's compiled step and its parameters.
    source : dict
        Where it came from (file, SHA-256, kind, run), for the generated files' header.
    """

    step: str
    params: dict[str, Any]
    n_ref: int
    n_out: int
    n_cmd: int
    preview: int
    lo: np.ndarray
    hi: np.ndarray
    slew: np.ndarray
    safe: np.ndarray
    commands: tuple[str, ...]
    outputs: tuple[str, ...]
    units: dict[str, str]
    controller: Any
    plant: Any
    dt: float
    compiled: Any = None
    source: dict[str, Any] = field(default_factory=dict)

    def initial_state(self) -> np.ndarray:
        """The controller's initial state (the project's flat layout)."""
        return np.array(self.controller.initial_state(), dtype=float)

    def identity(self) -> int:
        """The controller's id: 24 bits of the SHA-256 of every number the step computes with
        (the step, its parameters, sizes, preview, limits, slew, safe values, ``Ts``).

        The generated header defines it (``NAME_ID``) and a device in device-side control
        reports it in its hello, so that the host can check, before anything moves, that the
        firmware was built from the controller the spec describes (24 bits: exact in a
        float32 frame value). The precision is not part of it (the hello says it apart).
        """
        import hashlib

        h = hashlib.sha256(self.step.encode())
        for key in sorted(self.params):
            h.update(key.encode())
            v = self.params[key]
            try:
                h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes())
            except (TypeError, ValueError):
                h.update(repr(v).encode())
        h.update(np.array([self.n_ref, self.n_out, self.n_cmd, self.preview, self.dt],
                          dtype=np.float64).tobytes())
        for a in (self.lo, self.hi, self.slew, self.safe):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return int.from_bytes(h.digest()[:3], "big")


class _LayoutPlant:
    """The little of a plant a controller's ``compiled`` reads: outputs, input limits."""

    kind = "model file"

    def __init__(self, outputs, limits) -> None:
        self.output_names = tuple(outputs)
        self.input_limits = dict(limits)
        self.input_names = tuple(limits)


def _check_limits(lo, hi, slew, safe, names, where: str) -> None:
    for i, name in enumerate(names):
        if not (np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] < hi[i]):
            raise InputError(f"{where}: the range of {name} must be finite with lo < hi, got "
                             f"[{lo[i]:g}, {hi[i]:g}]")
        if not slew[i] > 0:
            raise InputError(f"{where}: the slew limit of {name} must be > 0 (units per second), "
                             f"got {slew[i]:g}")
        if not lo[i] <= safe[i] <= hi[i]:
            raise InputError(f"{where}: the safe value of {name} ({safe[i]:g}) is outside its "
                             f"range [{lo[i]:g}, {hi[i]:g}]")


def plan_for(controller, plant, dt: float, *, lo=None, hi=None, slew=None, safe=None,
             source: dict | None = None) -> Plan:
    """The plan of a built ``controller`` driving ``plant`` at ``dt``.

    Parameters
    ----------
    controller : Controller
        A ``none``, ``feedforward``, ``pi``, ``combined``, ``crpi_ff`` or ``crpi_split``.
    plant : Plant
        Bound as the loops bind it; its outputs are the step's ``y``.
    dt : float
        Sample time [s].
    lo, hi, slew, safe : array_like, shape (n_cmd,), optional
        The limits per command (``slew`` in units per second); default: the loop's (module
        docstring).

    Raises
    ------
    InputError
        A controller whose step is not generated (named, with the kinds that are).
    """
    from hystctl.controllers.base import PYTHON_STEPS
    from hystctl.controllers.crpi_ff import crpi_ff_step
    from hystctl.controllers.two_level import two_level_step
    from hystctl.loop.compiled import compiled_steps_apply

    kind = getattr(controller, "kind", "") or type(controller).__name__
    controller.bind(dt)
    if hasattr(controller, "bind_plant"):
        controller.bind_plant(plant)
    cc = controller.compiled(plant, dt) if compiled_steps_apply(controller, PYTHON_STEPS) \
        else None
    if cc is not None and cc.step is two_level_step:
        step = "two_level"
    elif cc is not None and cc.step is crpi_ff_step:
        step = "crpi"
    else:
        raise InputError(
            f"codegen: controller {kind} has no generated C step; generated are none, "
            "feedforward and combined with an MPIM or PI model, pi, crpi_ff and crpi_split "
            "(a generalized PI, Preisach or Bouc-Wen feedforward, a learning or a Python "
            "controller runs on the host)")
    params = cc.params.flat() if step == "two_level" else cc.params._asdict()
    commands = tuple(controller.commands)
    n_cmd = len(commands)
    if lo is None or hi is None or slew is None or safe is None:
        d_lo, d_hi, d_slew, d_safe = _loop_limits(controller, plant, dt, commands)
        lo = d_lo if lo is None else lo
        hi = d_hi if hi is None else hi
        slew = d_slew if slew is None else np.asarray(slew, dtype=float) * dt
        safe = d_safe if safe is None else safe
    else:
        slew = np.asarray(slew, dtype=float) * dt
    lo, hi, slew, safe = (np.asarray(x, dtype=float).reshape(n_cmd) for x in (lo, hi, slew,
                                                                               safe))
    _check_limits(lo, hi, slew, safe, commands, "codegen")
    units = {sig.name: getattr(sig, "unit", "") or "" for sig in
             (*getattr(plant, "inputs", ()), *getattr(plant, "outputs", ()))
             if hasattr(sig, "name")}
    return Plan(step, params, len(controller.references), len(plant.output_names), n_cmd,
                int(getattr(controller, "preview", 0) or 0), lo, hi, slew, safe, commands,
                tuple(plant.output_names), units, controller, plant, float(dt), cc,
                dict(source or {}))


def _loop_limits(controller, plant, dt, commands):
    """Range, slew per sample and safe value per command, as the loop of ``plant`` has them."""
    names = list(plant.input_names)
    idx = [names.index(c) for c in commands]
    if getattr(plant, "hardware", False):
        lim = plant.input_limits
        lo = np.array([lim[c][0] for c in commands], dtype=float)
        hi = np.array([lim[c][1] for c in commands], dtype=float)
        slew = np.array([plant.slew[c] * dt for c in commands], dtype=float)
        safe = np.asarray(plant.safe, dtype=float)[idx]
        return lo, hi, slew, safe
    from hystctl.loop import loop_limits

    lo, hi, rate = loop_limits(plant, controller, dt)
    rest = np.asarray(plant.rest_input(), dtype=float)
    safe = np.clip(rest[idx], lo[idx], hi[idx])
    return lo[idx], hi[idx], rate[idx], safe


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def plan_from_model_file(path, *, dt: float, limits, safe: float, slew: float | None = None,
                         normalization=None) -> Plan:
    """The feedforward of a model file: the inverse of the model, as the project applies it.

    * an inverse-direction ``mpim`` or ``pi`` model (DIHC, the DEA paper) is evaluated on the
      reference;
    * a forward ``mpim`` is inverted exactly per sample (:func:`hystctl.inverse.kernels.
      solve_step`);
    * a forward ``pi`` model is inverted analytically (piezo eqs. 16-18,
      :func:`hystctl.inverse.pi_inverse`) and the inverse PI model evaluated.

    Parameters
    ----------
    path : str or Path
        The model file.
    dt : float
        Sample time [s].
    limits : (float, float)
        The command's range, in the model's input units (or kV with ``normalization``).
    safe : float
        The safe value, inside ``limits``.
    slew : float, optional
        Largest rate of change, units per second (default: none).
    normalization : Normalization, optional
        The units the model was identified in (the DEA paper's normalized units).
    """
    from hystctl.controllers.feedforward import Feedforward
    from hystctl.files.modelfile import load_model
    from hystctl.inverse import pi_inverse
    from hystctl.models import MPIM, PIModel
    from hystctl.units import IDENTITY

    path = Path(path)
    model = load_model(path)
    kind = getattr(model, "kind", "")
    if kind in ("crpi", "rdpi", "coupling"):
        raise InputError(f"{path}: kind: {kind}: the inverse CRPI compensator (eqs. 14-21) needs "
                         "the plant's layout (the load cell among its outputs, the load's range): "
                         "generate it from a spec whose controller is crpi_ff or crpi_split")
    if isinstance(model, PIModel) and getattr(model, "direction", "forward") == "forward":
        model = pi_inverse(model)  # eqs. 16-18: the inverse is again a PI model
        how = "pi inverse (eqs. 16-18), evaluated"
    elif isinstance(model, MPIM | PIModel) or kind == "inverse":
        how = ("evaluated (DIHC)" if getattr(model, "direction", "") == "inverse"
               else "inverted per sample (exact)")
    else:
        raise InputError(f"{path}: kind: {kind}: codegen generates the inverse of an mpim or pi "
                         "model (or a spec's crpi_ff controller)")
    try:
        lo, hi = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise InputError(f"--limits: expected LO,HI, got {limits!r}") from None
    ctrl = Feedforward(model=model, dt=dt, limits=(lo, hi),
                       normalization=normalization or IDENTITY)
    plant = _LayoutPlant(("y",), {"u": (lo, hi)})
    rate = np.inf if slew is None else float(slew)
    src = {"file": str(path), "sha256": _sha256(path), "model": kind, "how": how}
    return plan_for(ctrl, plant, dt, lo=[lo], hi=[hi], slew=[rate], safe=[float(safe)],
                    source=src)


def plan_from_spec(path, *, run: str | None = None) -> Plan:
    """The controller of one run of a spec (the first, or ``run``), with its loop's limits.

    A spec whose model is identified (``model: {kind: identify, ...}``) runs the
    identification first, as ``hystctl track`` does (nothing is written).
    """
    from hystctl.engine.track import identify_model
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec
    from hystctl.stages import STAGES

    path = Path(path)
    loaded = load_spec(path)
    runs = [r for r in loaded.runs if r.spec.controller is not None
            and r.spec.reference is not None]
    if not runs:
        raise InputError(f"{path}: no run of this spec has a controller (codegen generates a "
                         "controller's step)")
    if run is not None:
        chosen = [r for r in runs if r.run_id == run]
        if not chosen:
            raise InputError(f"--run {run}: no such run in {path}; its runs: "
                             f"{', '.join(r.run_id for r in runs)}")
        r = chosen[0]
    else:
        r = runs[0]
    s = r.spec
    model = None
    if s.model is not None:
        if s.model.kind in STAGES:
            model = identify_model(loaded).model_
        else:
            model = builders.build_model(s.model, loaded.path, loaded.doc)
    plant = builders.build_plant(s.plant, limits=s.limits, search=r.folder)
    controller = builders.build_controller(s.controller, model=model, plant=plant, dt=s.dt,
                                           limits=builders.plant_limits(plant),
                                           search=r.folder)
    src = {"file": str(path), "sha256": _sha256(path), "run": r.run_id,
           "controller": getattr(controller, "kind", ""), "plant": plant.kind}
    return plan_for(controller, plant, s.dt, source=src)


def plan_from_file(path, *, run: str | None = None, dt: float | None = None, limits=None,
                   safe: float | None = None, slew: float | None = None,
                   normalization=None) -> Plan:
    """A spec (it has a ``plant:``) or a model file (a ``kind:``): :func:`plan_from_spec` or
    :func:`plan_from_model_file`; a model file needs ``dt``, ``limits`` and ``safe``."""
    from hystctl.files.yamlio import load_yaml

    path = Path(path)
    data = load_yaml(path, error=InputError).data
    if isinstance(data, dict) and "plant" in data:
        given = [n for n, v in (("--dt", dt), ("--limits", limits), ("--safe", safe),
                                ("--slew", slew), ("--normalization", normalization))
                 if v is not None]
        if given:
            raise InputError(f"{', '.join(given)}: a spec's controller takes its sample time, "
                             f"limits and units from the spec ({path})")
        return plan_from_spec(path, run=run)
    if not (isinstance(data, dict) and "kind" in data):
        raise InputError(f"{path}: neither a spec (no plant:) nor a model file (no kind:)")
    if run is not None:
        raise InputError("--run: a model file has no runs (it is one model)")
    missing = [n for n, v in (("--dt", dt), ("--limits", limits), ("--safe", safe)) if v is None]
    if missing:
        raise InputError(f"{path} is a model file: give {', '.join(missing)} (the sample time in "
                         "s, the command's range LO,HI and its safe value; a model has no "
                         "actuator)")
    return plan_from_model_file(path, dt=dt, limits=limits, safe=safe, slew=slew,
                                normalization=normalization)
