"""The checks a spec passes before anything runs: shapes, kinds, finite numbers, sampling,
units, the reach of the feedforward within the limits; each failure is one ``file:line``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hystctl.controllers import CONTROLLERS
from hystctl.errors import HystctlError, SpecError
from hystctl.files.yamlio import YamlDoc
from hystctl.plants import PLANTS
from hystctl.registry import PYTHON_KIND
from hystctl.signals import SIGNALS, joins
from hystctl.spec import builders
from hystctl.spec.hardware import check_rig_run
from hystctl.spec.schema import FIT_KINDS, ExperimentSpec, LoadedSpec, RunSpec
from hystctl.stages import STAGES

#: where a spec has a ``kind:`` and the valid kinds there (from the registries)
KINDS: dict[tuple[str, ...], tuple[str, ...]] = {
    ("plant",): (*PLANTS.kinds(), PYTHON_KIND),
    ("controller",): (*CONTROLLERS.kinds(), PYTHON_KIND),
    ("reference",): tuple(SIGNALS.kinds()),
    ("drive",): tuple(SIGNALS.kinds()),
    ("model",): ("file", *STAGES.kinds(), *FIT_KINDS),
    ("model", "excitation"): tuple(SIGNALS.kinds()),
    ("model", "fit"): FIT_KINDS,
}

#: how a kind list reads in messages (a python target's form said once)
_PYTHON_TEXT = f"{PYTHON_KIND} (target: 'package.module:Class')"


def shape_problem(s: ExperimentSpec) -> tuple[tuple, str] | None:
    """The first structural problem of a validated spec: ``(field path, message)``."""
    if s.reference is None and s.drive is None:
        if s.model is not None and s.model.kind in STAGES:
            return None  # an identification-only spec: no runs, just the model
        return ((), "give reference: (a displacement the controller tracks) or drive: (a "
                "voltage in kV applied open loop)")
    if s.reference is not None and s.drive is not None:
        return (("drive",), "give reference: or drive:, not both")
    if s.drive is not None and s.controller is not None:
        return (("controller",), "drive: is open loop; remove controller: or use reference:")
    if s.reference is not None and s.controller is None:
        return (("reference",), "a reference needs a controller: {kind: none|feedforward|pi|"
                "combined}")
    if s.preroll is not None and s.preroll.join == "slope":
        if s.preroll.hold > 0:
            return (("preroll", "hold"), "join: slope enters the reference at speed; a hold at "
                    "r(0) would stop the plant there: give hold: 0 (or join: value)")
        if s.preroll.ramp <= 0:
            return (("preroll", "ramp"), "join: slope needs a ramp: give ramp > 0 s")
    sig = s.signal
    name = "reference" if s.reference is not None else "drive"
    own = sig.problem()
    if own is not None:
        return ((name, *own[0]), own[1])
    if sig.fixed_length:
        if s.duration is not None or s.cycles is not None:
            key = "duration" if s.duration is not None else "cycles"
            return ((key,), f"{sig.length_reason}; remove {key}:")
    elif sig.needs_duration:
        if s.duration is None:
            return ((name,), f"a {sig.kind} needs duration: [s] (cycles: has no meaning for it)")
    elif s.duration is None and s.cycles is None:
        return ((name,), "give duration: [s] or cycles: N")
    elif s.duration is not None and s.cycles is not None:
        return (("cycles",), "give duration: or cycles:, not both")
    return None


def _signals_of(s: ExperimentSpec) -> list[tuple[tuple[str, ...], Any]]:
    """Every signal of a spec with its field path (reference/drive, inputs, excitation)."""
    out: list[tuple[tuple[str, ...], Any]] = []
    for name in ("reference", "drive"):
        if getattr(s, name) is not None:
            out.append(((name,), getattr(s, name)))
    out += [(("inputs", k), v) for k, v in s.inputs.items()]
    if s.model is not None and s.model.kind in STAGES:
        out += STAGES.get(s.model.kind).signals(s.model)
    return out


def finite_problem(s: ExperimentSpec) -> tuple[tuple, str] | None:
    """A number YAML spells ``.inf`` or ``.nan`` where a spec needs a finite one.

    Checked before anything is derived from it: ``frequency: .inf`` once passed ``> 0`` and
    was then blamed on ``dt`` ("0 samples per period, dt <= 0 s").
    """
    fields: list[tuple[tuple, Any]] = [(("dt",), s.dt), (("duration",), s.duration),
                                       (("chunk",), s.chunk)]
    fields += [(("score", "settle", k), v) for k, v in s.score.settle]
    if s.preroll is not None:
        fields += [(("preroll", k), v) for k, v in s.preroll]
    if s.model is not None and s.model.kind in STAGES:
        fields += STAGES.get(s.model.kind).finite_fields(s.model)
    for path, sig in _signals_of(s):
        for name, value in sig:
            values = value if isinstance(value, list) else [value]
            for i, v in enumerate(values):
                at = (*path, name) if not isinstance(value, list) else (*path, name, i)
                fields.append((at, v))
    for path, v in fields:
        if isinstance(v, float) and not math.isfinite(v):
            return (path, f"{v} is not a finite number; give a finite value"
                    + (" in Hz (> 0)" if path[-1] in ("frequency", "f0", "f1") else ""))
    return None


def _check_kind_at(doc: YamlDoc, value: Any, where: tuple, name: str, valid) -> None:
    if not isinstance(value, dict):
        return  # pydantic reports the wrong type
    kind = value.get("kind")
    if kind in valid:
        return
    got = "missing" if kind is None else f"unknown kind {kind!r}"
    at = (*where, "kind") if "kind" in value else where
    text = ", ".join(_PYTHON_TEXT if k == PYTHON_KIND else k for k in valid)
    raise SpecError(f"{doc.where(at)}: {name}.kind: {got}; valid kinds: {text}")


def check_kinds(doc: YamlDoc) -> None:
    """Unknown or missing ``kind:`` first, with the valid kinds (clearer than a union error)."""
    raw = doc.data
    for path, valid in KINDS.items():
        node: Any = raw
        for part in path:
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None:
            _check_kind_at(doc, node, path, ".".join(path), valid)
    inputs = raw.get("inputs")
    if isinstance(inputs, dict):
        for name, value in inputs.items():
            _check_kind_at(doc, value, ("inputs", name), f"inputs.{name}", KINDS[("reference",)])
    sweep = raw.get("sweep")
    if isinstance(sweep, dict):
        for key, values in sweep.items():
            valid = KINDS.get(tuple(str(key).split(".")))
            if valid and isinstance(values, list):
                for i, v in enumerate(values):
                    _check_kind_at(doc, v, ("sweep", key, i), str(key), valid)


def _where_signal(doc: YamlDoc, run: RunSpec, name: str) -> str:
    field_name = "reference" if run.spec.reference is not None else "drive"
    return doc.where((field_name, name))


def _plant_of(loaded: LoadedSpec, s: ExperimentSpec, plant=None):
    if plant is not None:
        return plant
    doc = loaded.doc
    return builders.build_plant(s.plant, where=doc.where(("plant",)),
                                search=loaded.path.resolve().parent,
                                locate=lambda key: doc.where(("plant", "params", key)))


def _units_ok(doc: YamlDoc, plant, sig, use: str, where: tuple) -> str:
    """The signal's units (default: normalized for a normalized plant's reference)."""
    valid = builders.signal_units(plant, use)
    default = "normalized" if (use == "reference" and "normalized" in valid) else (
        valid[0] if valid else None)
    units = sig.units or default
    if units not in valid and not (units is None and not valid):
        what = "a displacement" if use == "reference" else "an input"
        raise SpecError(
            f"{doc.where((*where, 'units'))}: {'.'.join(where)}.units: a {use} is {what} of "
            f"plant {plant.kind}; use {' or '.join(valid)}"
        )
    return units


def check_spec(loaded: LoadedSpec, *, plant=None, model=None) -> None:
    """The checks that need numbers: sampling, limits, ranges, invertibility, the window.

    Parameters
    ----------
    loaded : LoadedSpec
    plant : object, optional
        A ``hystctl.plants`` plant (built from the spec when omitted).
    model : HysteresisModel, optional
        The controller's model; when omitted, a ``file`` or inline model is loaded and an
        ``identify`` stage is checked after it has run (:mod:`hystctl.engine.track`).

    Raises
    ------
    SpecError
        The first problem found, as ``file:line: field: message``.
    """
    doc = loaded.doc
    stage = loaded.spec.model
    search = loaded.path.resolve().parent
    if stage is not None and stage.kind in STAGES:
        STAGES.get(stage.kind).check(loaded, stage, _plant_of(loaded, loaded.spec, plant))
    static_model = None
    for run in loaded.runs:
        s = run.spec
        sig = s.signal
        tag = f" [run {run.run_id}]"
        builders.check_sampling(doc, sig, s.dt, "signal", tag)
        p = _plant_of(loaded, s, plant)
        if getattr(p, "hardware", False):  # a real device (hystctl.spec.hardware)
            check_rig_run(loaded, run, p)
        hw_lo, hw_hi = builders.plant_limits(p)
        unit = p.inputs[0].unit
        lo, hi = s.limits if s.limits is not None else (hw_lo, hw_hi)
        if lo < hw_lo - 1e-12 or hi > hw_hi + 1e-12:
            raise SpecError(
                f"{doc.where(('limits',))}: limits: [{lo:g}, {hi:g}] {unit} exceed the plant's "
                f"amplifier range [{hw_lo:g}, {hw_hi:g}] {unit}"
            )
        _, v = builders.build_signal(sig, s.run_duration, s.dt)
        vmin, vmax = float(v.min()), float(v.max())
        if s.drive is not None:
            units = _units_ok(doc, p, sig, "drive", ("drive",))
            u = builders.to_plant_units(p, v, units, use="drive")
            if u.min() < lo - 1e-9 or u.max() > hi + 1e-9:
                raise SpecError(
                    f"{_where_signal(doc, run, 'kind')}: drive: the {p.inputs[0].name} spans "
                    f"[{vmin:.4g}, {vmax:.4g}] {units}, outside the limits [{lo:g}, {hi:g}] "
                    f"{unit}{tag}"
                )
        else:
            units = _units_ok(doc, p, sig, "reference", ("reference",))
            r = builders.to_plant_units(p, v, units)
            nz = p.normalization
            if nz is not None:
                yn = nz.y_to_n(r)
                if yn.min() < -1e-9 or yn.max() > 1 + 1e-9:
                    raise SpecError(
                        f"{_where_signal(doc, run, 'kind')}: reference: spans "
                        f"[{vmin:.4g}, {vmax:.4g}] {units}, outside the plant's displacement "
                        f"range (normalized [0, 1]){tag}"
                    )
            ctrl_cls = builders.controller_class(s.controller, where=doc.where(("controller",)),
                                                 search=search)
            builders.check_controller_params(s.controller, ctrl_cls,
                                             where=doc.where(("controller",)))
            check_run = getattr(ctrl_cls, "check_run", None)
            if check_run is not None:  # the kind's own checks (ilc: period, gain bound)
                check_run(s.controller, plant=p, dt=s.dt, frequency=s.frequency, reference=r,
                          folder=search, where=doc.where)
            if builders.uses_model(ctrl_cls):
                m = model
                if m is None and s.model is None:
                    raise SpecError(
                        f"{doc.where(('controller', 'kind'))}: controller: "
                        f"{s.controller.kind} needs a model: (file, inline or identify)"
                    )
                if m is None and s.model.kind not in ("identify", "identify_crpi"):
                    if static_model is None:
                        static_model = builders.build_model(s.model, loaded.path, doc)
                    m = static_model
                # a model of two inputs (the piezo paper's CRPI: voltage and load) has no
                # one-input reach to check; its compensator splits the command itself and the
                # loop clips every command to the plant's limits (hystctl.loop.limits)
                own_check = getattr(ctrl_cls, "check_model", None)
                own = m is not None and own_check is not None and own_check(
                    m, where=doc.where(("model",)))
                if m is not None and getattr(m, "n_inputs", 1) == 1 and not own:
                    builders.check_model_for_reference(m, p, nz.y_to_n(r) if nz is not None else r,
                                              (lo, hi), where=doc.where(("model",)),
                                              run_id=run.run_id)
            if s.preroll is not None and not getattr(p, "hardware", False):
                _check_preroll(doc, s, p, r, tag)
        _check_inputs(loaded, s, p, run)
        if s.frequency is not None and s.drive is None:
            _check_window(doc, s, run)


def _check_preroll(doc: YamlDoc, s: ExperimentSpec, plant, r: np.ndarray, tag: str) -> None:
    """``preroll:`` joins the reference from the simulated plant's rest output (a rig's rest
    is its measured ``y(0)``, checked when the run starts: :mod:`hystctl.rig.session`)."""
    rest = float(np.asarray(plant.output(plant.initial_state(),
                                         np.zeros(max(plant.n_noise, 1))))[0])
    try:
        joins.ramp_to(r, s.dt, ramp=s.preroll.ramp, hold=s.preroll.hold, rest=rest,
                      join=s.preroll.join)
    except joins.JoinError as exc:
        raise SpecError(f"{doc.where(('preroll', exc.field))}: preroll.{exc.field}: "
                        f"{exc.message}{tag}") from None


def _check_inputs(loaded: LoadedSpec, s: ExperimentSpec, plant, run: RunSpec) -> None:
    """``inputs:``: plant inputs by name, not commanded, sampled, within the plant's range."""
    doc = loaded.doc
    commanded = set()
    if s.controller is not None:
        cls = builders.controller_class(s.controller, search=loaded.path.resolve().parent)
        commanded = set(getattr(cls, "commands", ("u",)))
    elif s.drive is not None:
        commanded = {plant.input_names[0]}
    lim = plant.input_limits
    if s.controller is not None:
        # a controller that needs plant signals the plant lacks (a load, a load cell)
        cls = builders.controller_class(s.controller, search=loaded.path.resolve().parent)
        for what, needed, have in (("input", (*getattr(cls, "commands", ()),
                                              *getattr(cls, "needs_inputs", ())),
                                    plant.input_names),
                                   ("output", getattr(cls, "needs_outputs", ()),
                                    plant.output_names)):
            missing = [n for n in needed if n not in have]
            if missing:
                raise SpecError(f"{doc.where(('controller', 'kind'))}: controller.kind: "
                                f"{s.controller.kind} needs the plant {what}(s) "
                                f"{', '.join(missing)}; plant {plant.kind} has "
                                f"{', '.join(have)}")
    for name, sig in s.inputs.items():
        where = doc.where(("inputs", name))
        if name not in plant.input_names:
            raise SpecError(f"{where}: inputs.{name}: plant {plant.kind} has no input {name!r}; "
                            f"its inputs: {', '.join(plant.input_names)}")
        if name in commanded:
            what = "the controller commands it" if s.controller is not None else (
                "the drive drives it")
            raise SpecError(f"{where}: inputs.{name}: {what}; remove it from inputs:")
        unit = plant.inputs[plant.input_names.index(name)].unit
        if sig.units not in (None, unit):
            raise SpecError(f"{doc.where(('inputs', name, 'units'))}: inputs.{name}.units: "
                            f"input {name} is in {unit or 'no unit'}; use {unit}")
        builders.check_sampling(doc, sig, s.dt, f"{name} signal", f" [run {run.run_id}]")
        _, v = builders.build_signal(sig, s.run_duration, s.dt)
        lo, hi = lim[name]
        if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
            raise SpecError(f"{where}: inputs.{name}: spans [{v.min():.4g}, {v.max():.4g}] "
                            f"{unit}, outside the plant's range [{lo:g}, {hi:g}] {unit} "
                            f"[run {run.run_id}]")


def _check_window(doc: YamlDoc, s: ExperimentSpec, run: RunSpec) -> None:
    from hystctl.metrics.tracking import cycle_window

    t = np.arange(int(round(s.run_duration / s.dt))) * s.dt
    try:
        mask = np.asarray(cycle_window(t, s.frequency, s.score.cycles))
    except HystctlError as exc:
        raise SpecError(f"{doc.where(('score', 'cycles'))}: score.cycles: {exc.message}") from None
    except (ValueError, TypeError, IndexError) as exc:
        raise SpecError(f"{doc.where(('score', 'cycles'))}: score.cycles: {exc}") from None
    n = int(mask.sum()) if mask.dtype == bool else len(t[mask])
    if n == 0:
        raise SpecError(
            f"{doc.where(('score', 'cycles'))}: score.cycles: {s.score.cycles!r} selects no "
            f"samples of the {s.n_cycles} cycles of run {run.run_id}"
        )
