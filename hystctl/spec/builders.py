"""Builders: parts from spec data (plants, signals, models, controllers).

The one place where a validated spec section (:mod:`hystctl.spec.load`) becomes an object. It sits
below both the spec (which builds parts to check them: limits, ranges, invertibility) and the
runner (which builds them to run), and reads the registries (:mod:`hystctl.registry`) for
every kind, so neither of them lists kinds or knows a part's parameters.

Every failure is a :class:`~hystctl.errors.SpecError` naming the spec's ``file:line`` (the
``where`` argument) and the field.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.controllers import CONTROLLERS
from hystctl.errors import HystctlError, SpecError
from hystctl.inverse import check_invertible, numerical_inverse
from hystctl.models.catalog import MODELS
from hystctl.plants import PLANTS
from hystctl.registry import PYTHON_KIND
from hystctl.resources import MIN_SAMPLES_PER_PERIOD
from hystctl.units import IDENTITY

__all__ = [
    "build_plant",
    "plant_class",
    "build_signal",
    "build_model",
    "build_controller",
    "controller_class",
    "check_controller_params",
    "check_model_for_reference",
    "check_sampling",
    "default_units",
    "RunSignals",
    "build_signals",
    "plant_limits",
    "to_plant_units",
    "signal_units",
    "params_of",
]


def params_of(cls) -> list[str] | None:
    """Constructor parameter names of ``cls`` (None: it takes ``**kwargs``)."""
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init]
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return None
    return [n for n, p in sig.parameters.items()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def _check_numbers(cls, params: dict[str, Any], *, where: str, what: str) -> None:
    """A parameter whose default is a number must be given as a number (not ``"x"``, not
    ``true``), named in the message before the class sees it (a class's own checks would
    fail on the type with an error that names no field)."""
    if not dataclasses.is_dataclass(cls):
        return
    for f in dataclasses.fields(cls):
        if f.name not in params or isinstance(f.default, bool) or not isinstance(
                f.default, int | float):
            continue
        v = params[f.name]
        if v is None and "None" in str(f.type):  # ``mode_hz: null``: no such mode
            continue
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise SpecError(f"{where}: {what}.params.{f.name}: expected a number, got {v!r}")


def _at_param(message: str, what: str, params: dict[str, Any], where: str, locate) -> str:
    """``file:line`` of the parameter a message names (``plant.params.u ...``: the line of
    ``u:`` under ``params:``), else ``where``."""
    if locate is None:
        return where
    m = re.search(rf"\b{re.escape(what)}\.params\.(\w+)", message)
    if m is None or m.group(1) not in params:
        return where
    return locate(m.group(1)) or where


def _construct(cls, params: dict[str, Any], *, where: str, what: str, kind: str, locate=None):
    names = params_of(cls)
    if names is not None:
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise SpecError(
                f"{where}: {what}.params: unknown parameter(s) {', '.join(unknown)} of "
                f"{kind}; valid: {', '.join(names)}"
            )
    _check_numbers(cls, params, where=where, what=what)
    try:
        return cls(**params)
    except HystctlError as exc:
        at = _at_param(exc.message, what, params, where, locate)
        raise SpecError(f"{at}: {what}: {exc.message}") from None
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a user's class may raise anything
        raise SpecError(f"{where}: {what}.params: {type(exc).__name__}: {exc}") from None


# -- plants -------------------------------------------------------------------------------------
def plant_class(plant_spec, *, where: str = "plant", search: Path | None = None):
    """The class of a spec's ``plant:`` (a registered kind or ``kind: python``)."""
    try:
        return PLANTS.resolve(plant_spec.kind, getattr(plant_spec, "target", None),
                              search=search)
    except HystctlError as exc:
        raise SpecError(f"{where}: {exc.message}") from None


def build_plant(plant_spec, *, where: str = "plant", limits=None, search: Path | None = None,
                locate=None):
    """The plant of a spec; ``params`` are the plant class's constructor arguments.

    Parameters
    ----------
    plant_spec : hystctl.spec.schema.PlantSpec
    where : str
        ``file:line`` used in messages.
    limits : (float, float), optional
        Actuator limits of the first input that replace the plant's saturation (a simulated
        plant whose fields are ``u_min``/``u_max``).
    search : Path, optional
        Folder a ``kind: python`` target is also imported from (the spec's).
    locate : callable, optional
        ``locate(name)`` is the ``file:line`` of ``plant.params.name``: an error the plant
        raises about one of its parameters (a replay's column ``u`` not in the file) is
        reported at that parameter's line rather than at ``plant:``.

    Raises
    ------
    SpecError
        An unknown parameter (the valid ones are listed), a bad value, or a python target that
        cannot be imported or does not implement the plant interface.
    """
    from hystctl.files.modelfile import load_model, model_from_dict

    cls = plant_class(plant_spec, where=where, search=search)
    params = dict(plant_spec.params)
    names = params_of(cls)
    try:
        if names is not None and "model" in names and isinstance(params.get("model"), dict):
            params["model"] = model_from_dict(params["model"], source=f"{where} plant.params.model")
        elif names is not None and "model" in names and isinstance(params.get("model"), str):
            # a model file, as a controller's model may be: relative to the spec's folder
            path = Path(params["model"])
            if not path.is_absolute() and search is not None:
                path = Path(search) / path
            params["model"] = load_model(path)
    except HystctlError as exc:
        raise SpecError(f"{where}: plant: {exc.message}") from None
    if limits is not None and names is not None and {"u_min", "u_max"} <= set(names):
        params["u_min"], params["u_max"] = float(limits[0]), float(limits[1])
    # a plant that reads files (a replay's recording) finds relative paths from the spec's folder
    for key in getattr(cls, "file_params", ()):
        value = params.get(key)
        if isinstance(value, str) and value and search is not None \
                and not Path(value).is_absolute():
            params[key] = str(Path(search) / value)
    return _construct(cls, params, where=where, what="plant", kind=plant_spec.kind,
                      locate=locate)


def plant_limits(plant) -> tuple[float, float]:
    """The range of the plant's first input (its units, kV for the DEA twin)."""
    return tuple(float(x) for x in plant.limits)


def signal_units(plant, use: str) -> tuple[str, ...]:
    """The units a signal may be given in: ``use`` is ``"reference"`` or ``"drive"``.

    A reference is in the plant's (first) output unit, or ``normalized`` when the plant has a
    normalization; a drive in the first input's unit (or ``normalized``).
    """
    sig = plant.outputs[0] if use == "reference" else plant.inputs[0]
    units = [sig.unit] if sig.unit else []
    if plant.normalization is not None:
        units.append("normalized")
    return tuple(units)


def to_plant_units(plant, v: np.ndarray, units: str | None, *, use: str = "reference"):
    """A signal in ``units`` in the plant's physical units (``normalized`` mapped back)."""
    v = np.asarray(v, dtype=float)
    if units == "normalized":
        nz = plant.normalization
        return nz.y_from_n(v) if use == "reference" else nz.u_from_n(v)
    return v


# -- signals ------------------------------------------------------------------------------------
def build_signal(sig, duration: float | None, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample a signal spec (:mod:`hystctl.signals.kinds`): ``(t [s], values)``."""
    return sig.sample(duration, dt)


def default_units(plant) -> str | None:
    """A reference's units when the spec gives none: normalized for a normalized plant."""
    return "normalized" if plant.normalization is not None else None


def check_sampling(doc, sig, dt: float, what: str, tag: str = "") -> None:
    """Refuse a ``dt`` that resolves the signal's highest frequency with fewer than
    :data:`hystctl.resources.MIN_SAMPLES_PER_PERIOD` samples per period.

    Raises
    ------
    SpecError
        ``file:line: dt: ...`` with the largest ``dt`` that would do.
    """
    fmax = sig.max_frequency
    if fmax <= 0:
        return
    per_period = 1.0 / (fmax * dt)
    if per_period < MIN_SAMPLES_PER_PERIOD:
        raise SpecError(
            f"{doc.where(('dt',))}: dt: {dt:g} s resolves the {fmax:g} Hz {what} with "
            f"{per_period:.3g} samples per period; at least {MIN_SAMPLES_PER_PERIOD} are "
            f"needed (dt <= {1.0 / (fmax * MIN_SAMPLES_PER_PERIOD):.3g} s){tag}"
        )


# -- models -------------------------------------------------------------------------------------
def build_model(model_spec, spec_path: Path, doc):
    """The model of a ``file`` or inline ``model:`` (``None`` for a model stage, whose model
    exists only once it has run).

    Raises
    ------
    SpecError
        The model file is missing or invalid (its own message, prefixed with the spec's line).
    """
    from hystctl.files.modelfile import load_model
    from hystctl.files.modelfile import model_spec as inline_model

    if model_spec is None or (model_spec.kind != "file" and model_spec.kind not in MODELS):
        return None
    if model_spec.kind == "file":
        path = Path(model_spec.path)
        if not path.is_absolute():
            path = Path(spec_path).parent / path
        try:
            return load_model(path)
        except HystctlError as exc:
            raise SpecError(f"{doc.where(('model', 'path'))}: model.path: {exc.message}") from None
    try:
        return inline_model(doc, ("model",))
    except HystctlError as exc:
        raise SpecError(exc.message) from None


def check_model_for_reference(model, plant, r_n, limits, *, where: str, run_id: str = "") -> None:
    """Check that ``model`` can compensate the normalized reference ``r_n`` within ``limits``.

    An inverse-direction model (DIHC) is applied to the reference and must be invertible (it
    stands for the plant's inverse) and map the reference into the voltage limits; a forward
    model must be invertible on the reference's range, reach the reference (its exact inverse
    reproduces it) and need inputs inside the limits. ``r_n`` is in the plant's normalized
    units, or its output units for a plant without a normalization.

    Raises
    ------
    SpecError
        Not invertible (the message from :func:`hystctl.inverse.check_invertible`), a
        reference beyond the model's reach, or the feedforward voltage leaves ``limits``.
    """
    tag = f" [run {run_id}]" if run_id else ""
    nz = plant.normalization or IDENTITY
    rng = (float(np.min(r_n)), float(np.max(r_n)))
    try:
        check_invertible(model, input_range=rng if model.direction == "inverse" else None)
    except HystctlError as exc:
        raise SpecError(f"{where}: model: {exc.message}{tag}") from None
    if model.direction != "inverse":
        _check_reach(model, nz, np.asarray(r_n, dtype=float), limits, where, tag)
        return
    v_n, _ = model.predict(np.asarray(r_n, dtype=float))
    v = nz.u_from_n(v_n)
    lo, hi = limits
    if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
        raise SpecError(
            f"{where}: model: the feedforward voltage for this reference spans "
            f"[{v.min():.4g}, {v.max():.4g}] kV, outside the limits [{lo:g}, {hi:g}] kV; "
            f"reduce the reference's range or widen limits{tag}"
        )


def _check_reach(model, nz, r_n, limits, where: str, tag: str) -> None:
    """A forward model's exact inverse on the reference: it must reproduce the reference and
    stay inside the limits (rate-dependent models are checked at run time)."""
    if getattr(model, "needs_dt", False):
        return
    # a Hammerstein model's dynamics have unit static gain: what it can reach in steady state
    # is what its static hysteresis reaches (the dynamics are inverted over the period by the
    # controller, hystctl.inverse.dynamics)
    model = getattr(model, "static", None) or model
    try:
        u_n, _ = numerical_inverse(model, r_n)
    except HystctlError as exc:
        raise SpecError(f"{where}: model: {exc.message}{tag}") from None
    got, _ = model.predict(u_n)
    miss = float(np.max(np.abs(got - r_n)))
    if miss > 1e-6 * max(float(np.ptp(r_n)), float(np.max(np.abs(r_n))), 1e-12):
        raise SpecError(
            f"{where}: model: the reference spans [{r_n.min():.4g}, {r_n.max():.4g}] but the "
            f"model reaches only [{got.min():.4g}, {got.max():.4g}] along it (misses by up to "
            f"{miss:.4g}); reduce the reference's range{tag}"
        )
    u = nz.u_from_n(u_n)
    lo, hi = limits
    if u.min() < lo - 1e-9 or u.max() > hi + 1e-9:
        raise SpecError(
            f"{where}: model: the feedforward input for this reference spans "
            f"[{u.min():.4g}, {u.max():.4g}], outside the limits [{lo:g}, {hi:g}]; reduce the "
            f"reference's range or widen limits{tag}"
        )


# -- a run's signals ---------------------------------------------------------------------------
@dataclass
class RunSignals:
    """A run's signals in plant units, sampled once.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    r : ndarray or None
        The reference (closed loop), in the plant's output units.
    exo : dict
        ``{input name: values}`` of the inputs the controller does not command: the spec's
        ``inputs:`` and, open loop, the drive on the plant's first input.
    drive : ndarray or None
        The drive of an open-loop run, in the first input's units.
    """

    t: np.ndarray
    r: np.ndarray | None
    exo: dict[str, np.ndarray]
    drive: np.ndarray | None = None


def build_signals(run, plant) -> RunSignals:
    """A run's signals in ``plant``'s units (:class:`RunSignals`): the run engine's
    (:mod:`hystctl.engine.run`), a rig's and the identify stage's checks all sample them
    here."""
    s = run.spec
    t, v = build_signal(s.signal, s.run_duration, s.dt)
    exo = {name: build_signal(sig, s.run_duration, s.dt)[1]
           for name, sig in s.inputs.items()}
    if s.drive is not None:
        drive = to_plant_units(plant, v, s.drive.units, use="drive")
        exo[plant.input_names[0]] = drive
        return RunSignals(t, None, exo, drive)
    r = to_plant_units(plant, v, s.reference.units or default_units(plant))
    return RunSignals(t, r, exo)


# -- controllers --------------------------------------------------------------------------------
def controller_class(ctrl_spec, *, where: str = "controller", search: Path | None = None):
    """The class of a spec's ``controller:`` (a registered kind or ``kind: python``)."""
    try:
        return CONTROLLERS.resolve(ctrl_spec.kind, getattr(ctrl_spec, "target", None),
                                   search=search)
    except HystctlError as exc:
        raise SpecError(f"{where}: {exc.message}") from None


def uses_model(cls) -> bool:
    """Whether a controller class takes the spec's ``model:`` (a feedforward)."""
    return bool(getattr(cls, "uses_model", False))


def check_controller_params(ctrl_spec, cls, *, where: str = "controller") -> None:
    """A ``kind: python`` controller's ``params:`` checked against its class before anything
    runs: every name one of its constructor's, every number a number (:func:`_construct`
    checks the same when the run builds it)."""
    if ctrl_spec.kind != PYTHON_KIND:
        return  # a built-in kind's parameters are its spec schema's (checked when read)
    params = dict(ctrl_spec.params)
    names = params_of(cls)
    if names is not None:
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise SpecError(f"{where}: controller.params: unknown parameter(s) "
                            f"{', '.join(unknown)} of {ctrl_spec.target}; valid: "
                            f"{', '.join(names)}")
    _check_numbers(cls, params, where=where, what="controller")


def build_controller(ctrl_spec, *, model, plant, dt: float, limits, where: str = "controller",
                     search: Path | None = None):
    """The controller of a run.

    Built-in kinds get the spec's parameters, the sample time, the actuator limits and the
    plant's normalization (the units of the identified model); a ``kind: python`` class gets
    its ``params:`` plus ``dt`` and ``limits`` when its constructor takes them.
    """
    cls = controller_class(ctrl_spec, where=where, search=search)
    if ctrl_spec.kind == PYTHON_KIND:
        params = dict(ctrl_spec.params)
        names = params_of(cls)
        for key, value in (("dt", dt), ("limits", limits)):
            if names is None or key in names:
                params.setdefault(key, value)
        if uses_model(cls) and model is not None:
            params.setdefault("model", model)
        return _construct(cls, params, where=where, what="controller", kind=ctrl_spec.target)
    params = {k: v for k, v in ctrl_spec.model_dump().items() if k not in ("kind", "name")}
    params.update(dt=dt, limits=tuple(limits))
    if plant.normalization is not None:
        params["normalization"] = plant.normalization
    if uses_model(cls):
        params["model"] = model
    return _construct(cls, params, where=where, what="controller", kind=ctrl_spec.kind)
