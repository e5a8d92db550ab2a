"""Experiment specs: YAML in, validated runs out.

A spec says which plant is driven, by which controller, along which reference, for how long,
how the run is scored, and which parameters are swept::

    experiment: dea-table2
    plant: {kind: dea_twin}            # + params: {<DEATwin field>: value}
    seed: 1
    common_noise: false                # true: every run of the sweep sees run 0's noise
    dt: 0.001                          # sample time Ts [s]
    limits: [0.5, 3.5]                 # actuator limits [kV]; default: the plant's
    model:                             # a file, an inline model, or an identification stage
      kind: identify
      excitation: {kind: staircase, frequency: 0.1}     # DEA eq. 1, voltage [kV]
      fit: {kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}
    controller: {kind: feedforward}    # none | feedforward | pi | combined
    reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 0.1}
    inputs: {F: {kind: sine, amplitude: 60, frequency: 2.5}}   # other plant inputs (a load)
    cycles: 5                          # or duration: [s]
    score: {cycles: last}              # which cycles e_rms / e_m are taken over
    chunk: 10.0                        # seconds simulated per data.csv write (default 10)
    sweep:                             # cartesian product, first key outermost
      controller: [{kind: none}, {kind: feedforward}, {kind: combined}]
      reference.frequency: [0.1, 0.2, 0.5]

``reference`` is a desired displacement (``units: normalized`` = fraction of the plant's
displacement range, the DEA paper's normalization, or ``mm``) fed to the controller; an
open-loop experiment gives ``drive`` instead: a voltage in kV applied to the plant as is (no
controller). ``inputs`` drives any other plant input by name (a load profile ``F`` [N]); the
plant and the controller may be a user's own classes (``kind: python``, ``target:
"package.module:Class"``, ``params: {...}``; docs/parts.md). ``model.kind`` is ``file``
(``path`` relative to the spec), ``identify``, or a model kind (``mpim``, ``pi``, ``rdpi``,
``gpi``, ``preisach``, ``bouc_wen``: an inline model, as in a model file; an ``identify``
stage's ``fit.options`` holds a family's own options). Every kind is read from
:mod:`hystctl.registry`.

Checks made before anything runs (each one ``file:line: field.path: message``, exit code 2):
unknown keys and kinds (the valid ones are listed), wrong types, frequencies <= 0, a sample
time that resolves the fastest reference component with fewer than
:data:`MIN_SAMPLES_PER_PERIOD` samples per period (20: that is ten times the Nyquist rate, the
least that keeps the sampled sine's peak error below 1.3 % of its amplitude), limits outside
the plant's amplifier range, a drive voltage or a feedforward voltage outside the limits, a
normalized reference outside [0, 1], a model that cannot be inverted on the reference's
range, and a scoring window outside the run. Measured data (a ``replay`` plant, ``recorded``
signals, a model's prediction as an open-loop run's score) is checked and attached when the
spec is loaded, by :mod:`hystctl.spec_recordings`.

Before any of those (which sample the signals), a spec is sized from its numbers alone
(:func:`size_spec`, :mod:`hystctl.limits`): ``.inf`` or ``.nan`` where a finite number is
needed, a sweep that expands to more runs than the limit (refused from the lists' lengths,
before the product is built), runs beyond the samples per run, samples in all or bytes of
data.csv, an identification stage with too many operators or too large a regressor. The
limits are raised with environment variables (the message names the one to set), not from
the spec: a spec is a file a user may have been sent, and ``validate`` must be safe on it.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, field_validator, model_validator

from hystctl import builders, spec_recordings
from hystctl.errors import HystctlError, SpecError
from hystctl.identification import CRPIStageSpec
from hystctl.limits import (
    BYTES_PER_VALUE,
    MIN_SAMPLES_PER_PERIOD,
    RunSize,
    check_fit_size,
    check_operators,
    check_runs_size,
    check_sweep_size,
    size_runs,
    size_signal,
)
from hystctl.registry import CONTROLLERS, MODELS, PLANTS, PYTHON_KIND, SIGNALS, STAGES
from hystctl.variations import VariationsSpec, prepare_variations
from hystctl.yamlio import YamlDoc, load_yaml, validate

__all__ = [
    "MIN_SAMPLES_PER_PERIOD",
    "ExperimentSpec",
    "RunSpec",
    "LoadedSpec",
    "load_spec",
    "expand",
    "derive_seed",
    "check_spec",
    "size_spec",
    "user_code",
    "locate_user_code",
]



class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- plants ------------------------------------------------------------------------------
class PlantSpec(_Strict):
    """A plant of :data:`hystctl.registry.PLANTS` (``params`` override its defaults), or
    ``kind: python`` with ``target: "package.module:Class"`` (docs/parts.md)."""

    kind: str
    target: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _target(self):
        if (self.kind == PYTHON_KIND) != (self.target is not None):
            raise ValueError("target: give target: 'package.module:Class' with kind: python "
                             "(and only then)")
        return self


# -- signals (references, drives, excitations: hystctl.registry.SIGNALS) ------------------
def _union(classes):
    classes = tuple(classes)
    return classes[0] if len(classes) == 1 else Union[classes]  # noqa: UP007


SignalSpec = Annotated[_union(SIGNALS.cls(k) for k in SIGNALS), Field(discriminator="kind")]


# -- models ------------------------------------------------------------------------------
class ModelFileRef(_Strict):
    """A model file; ``path`` is relative to the spec's folder."""

    kind: Literal["file"]
    path: str


#: model kinds a spec may fit or give inline (those ``hystctl identify`` can fit)
FIT_KINDS = tuple(sorted(MODELS.kinds("fit")))


class FitSpec(_Strict):
    """What :func:`hystctl.identify.fit` is asked to identify."""

    kind: Literal[FIT_KINDS]  # type: ignore[valid-type]
    direction: Literal["forward", "inverse"] = "inverse"
    thresholds: list[float] | None = None
    n_operators: int | None = Field(default=None, ge=1)
    method: Literal["lsq", "varpro", "multistart"] = "lsq"
    constraint: Literal["none", "nonneg", "invertible"] = "none"
    n_starts: int | None = Field(default=None, ge=1)
    max_iter: int = Field(default=1000, ge=1)
    options: dict[str, Any] = Field(
        default_factory=dict,
        description="a family's own options (preisach n_levels/smoothness, gpi degree, "
                    "bouc_wen n/substeps; hystctl.identify.families)",
    )


class IdentifyStageSpec(_Strict):
    """Excite the plant with a voltage, record, and fit a model before the runs (Fig. 7)."""

    kind: Literal["identify"]
    excitation: SignalSpec
    fit: FitSpec
    duration: float | None = Field(default=None, gt=0)
    cycles: str | int | list[int] | None = Field(
        default=None, description="cycles of the excitation used for the fit (default all)"
    )
    region: Literal["all", "stable"] = Field(
        default="all",
        description="stable: fit only the repetitions after the response stopped drifting "
        "(DEA Sec. II.C; hystctl.metrics.stable_region)",
    )
    drift_tol: float = Field(default=5e-4, gt=0, description="stable region: largest drift "
                             "between repetitions, fraction of the response range")
    # issue 10: a recording that starts mid-history (hystctl.identify.fit's warmup/initial_state)
    warmup: float = Field(default=0.0, ge=0, description="s at the start of the excitation "
                          "the model runs over but that are neither fitted nor scored")
    initial_state: Literal["zero", "input", "estimate"] = Field(
        default="zero", description="operator states before the first sample "
        "(hystctl.identify.initial)")

    @model_validator(mode="after")
    def _one_selection(self):
        if self.region == "stable" and self.cycles is not None:
            raise ValueError("give region: stable or cycles:, not both")
        return self


class InlineModelSpec(BaseModel):
    """An inline model mapping, as in a model file.

    Its keys are left open here only so that the model file's own strict schema
    (:func:`hystctl.modelfile.model_spec`, ``extra="forbid"``) reports them, with the spec's
    ``file:line``, when the model is built (by ``validate``, before anything runs).
    """

    model_config = ConfigDict(extra="allow")
    kind: Literal[FIT_KINDS]  # type: ignore[valid-type]


#: the spec classes of the model stages (:data:`hystctl.registry.STAGES`, one per stage kind;
#: ``tests/test_stages.py`` checks that both list the same kinds)
STAGE_SPECS = (IdentifyStageSpec, CRPIStageSpec)

ModelSourceSpec = Annotated[
    Union[(ModelFileRef, *STAGE_SPECS, InlineModelSpec)],  # noqa: UP007 - built from a tuple
    Field(discriminator="kind"),
]


# -- controllers (hystctl.registry.CONTROLLERS) ------------------------------------------
class PythonControllerSpec(_Strict):
    """A user's own controller: ``target: "package.module:Class"`` and its ``params``."""

    kind: Literal["python"]
    target: str
    name: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)


ControllerSpec = Annotated[
    _union([*(CONTROLLERS.cls(k).Spec for k in CONTROLLERS), PythonControllerSpec]),
    Field(discriminator="kind"),
]


class SettleSpec(_Strict):
    """The periodic steady-state test (:func:`hystctl.metrics.settling`)."""

    rel: float = Field(default=0.02, ge=0, description="band: fraction of the final e_rms")
    abs_pp: float = Field(default=0.01, ge=0, description="band: + percentage points")
    min_cycles: int = Field(default=3, ge=1)
    min_seconds: float = Field(default=10.0, ge=0)


class ScoreSpec(_Strict):
    """The metric window: which cycles of the reference e_rms and e_m are taken over, and the
    steady-state test they must pass (a run that never settles is flagged in summary.csv)."""

    cycles: str | int | list[int] = "last"
    settle: SettleSpec = Field(default_factory=SettleSpec)
    # issue 10: an open-loop run that names a model is scored by the model's prediction
    warmup: float = Field(default=0.0, ge=0, description="drive with model: s the model runs "
                          "over before its prediction is scored")
    initial_state: Literal["zero", "input", "estimate"] = Field(
        default="zero", description="drive with model: the model's operator states before "
        "the first sample (hystctl.identify.predict)")


class PrerollSpec(_Strict):
    """Bring the plant to the reference's first value before t = 0 (no start-up step).

    Before the recorded run the same controller tracks a reference that ramps from the plant's
    rest output to ``r(0)`` (half-cosine, ``ramp`` s) and holds it (``hold`` s); these samples
    are simulated, not written (``meta.json`` says what was done), with noise of their own.
    """

    ramp: float = Field(default=2.0, ge=0, description="s")
    hold: float = Field(default=0.0, ge=0, description="s")


class ExperimentSpec(_Strict):
    """One experiment; ``sweep`` expands it into runs (see :func:`expand`)."""

    experiment: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.+-]+$")
    description: str = ""
    plant: PlantSpec
    model: ModelSourceSpec | None = None
    controller: ControllerSpec | None = None
    reference: SignalSpec | None = None
    drive: SignalSpec | None = None
    inputs: dict[str, SignalSpec] = Field(
        default_factory=dict,
        description="signals of plant inputs the controller does not command (a load F)",
    )
    preroll: PrerollSpec | None = None
    dt: float = Field(default=0.001, gt=0, description="sample time Ts [s]")
    duration: float | None = Field(default=None, gt=0)
    cycles: int | None = Field(default=None, ge=1)
    score: ScoreSpec = Field(default_factory=ScoreSpec)
    limits: tuple[float, float] | None = None
    seed: int = Field(default=0, ge=0)
    common_noise: bool = Field(
        default=False,
        description="every run of the sweep gets run 0's seed: the same sensor noise for "
        "every controller (common random numbers), so their errors differ by the controllers "
        "alone, not by the noise each drew")
    chunk: float = Field(default=10.0, gt=0, description="seconds simulated per data.csv write")
    sweep: dict[str, list[Any]] = Field(default_factory=dict)
    #: a Monte-Carlo study (issue 12): the runs on ``n`` drawn plants (hystctl.variations)
    variations: VariationsSpec | None = None

    @field_validator("limits")
    @classmethod
    def _ordered(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"{list(v)} must be [u_min, u_max] in kV with u_min < u_max")
        return v

    @property
    def signal(self):
        """The reference, or the drive of an open-loop experiment."""
        return self.reference if self.reference is not None else self.drive

    @property
    def frequency(self) -> float | None:
        """The signal's frequency in Hz (``None`` for a sweep)."""
        return self.signal.frequency_hz

    @property
    def run_duration(self) -> float:
        """Simulated time in s."""
        sig = self.signal
        own = sig.own_duration()
        if own is not None:
            return own
        if self.duration is not None:
            return self.duration
        # whole samples covering every cycle: the last cycle is complete (and scored)
        n = math.ceil(self.cycles / (sig.frequency * self.dt) - 1e-9)
        return n * self.dt

    @property
    def n_cycles(self) -> int | None:
        """Whole reference cycles in the run (``None`` for a sweep)."""
        f = self.frequency
        if f is None:
            return None
        return int(math.floor(self.run_duration * f + 1e-9))


_SPEC = TypeAdapter(ExperimentSpec)


# -- runs --------------------------------------------------------------------------------
@dataclass
class RunSpec:
    """One run of an experiment: the spec with the sweep applied.

    Attributes
    ----------
    experiment : str
    index : int
        Position in :func:`expand`'s order (0-based).
    run_id : str
        Folder name, e.g. ``"003-feedforward-f0.4"``.
    seed : int
        Seed of this run, derived from the spec's seed and ``index``.
    spec : ExperimentSpec
        The resolved spec of this run (``sweep`` empty).
    labels : dict
        ``{sweep key: value label}`` of this run.
    source : str
        The spec file.
    """

    experiment: str
    index: int
    run_id: str
    seed: int
    spec: ExperimentSpec
    labels: dict[str, str] = field(default_factory=dict)
    source: str = ""

    @property
    def controller(self) -> str:
        """Controller label (its ``name`` or kind; ``open_loop`` for a drive)."""
        c = self.spec.controller
        if c is None:
            return "open_loop"
        return c.name or (c.kind if c.kind != PYTHON_KIND else c.target.rpartition(":")[2])

    @property
    def folder(self) -> Path | None:
        """The spec's folder (``kind: python`` targets are also imported from there)."""
        return Path(self.source).resolve().parent if self.source else None


@dataclass
class LoadedSpec:
    """A validated spec file: the base spec, its runs, and where it came from.

    ``size`` is what the runs will take (:func:`size_spec`), computed before anything was
    allocated.
    """

    spec: ExperimentSpec
    runs: list[RunSpec]
    doc: YamlDoc
    path: Path
    size: RunSize | None = None
    #: bytes the identification stage writes (its data files), estimated by :func:`size_spec`
    identify_bytes: float = 0.0
    #: a Monte-Carlo study's drawn variations (:func:`hystctl.variations.prepare_variations`)
    variations: Any = None

    def where(self, *field_path) -> str:
        """``file:line`` of a field."""
        return self.doc.where(tuple(field_path))


def derive_seed(seed: int, *key: int) -> int:
    """A 32-bit seed derived from ``seed`` and ``key`` (numpy ``SeedSequence`` spawn keys)."""
    ss = np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _label(value: Any) -> str:
    if isinstance(value, dict):
        return str(value.get("name") or value.get("kind") or "x")
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _set_path(data: dict, path: tuple[str, ...], value: Any) -> None:
    node = data
    for part in path[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise KeyError(part)
    node[path[-1]] = copy.deepcopy(value)


_SHORT = {"reference.frequency": "f", "drive.frequency": "f", "controller": ""}


def _run_id(index: int, labels: dict[str, str]) -> str:
    parts = [f"{index:03d}"]
    for key, lab in labels.items():
        short = _SHORT.get(key, key.split(".")[-1] + "=")
        parts.append(f"{short}{lab}")
    rid = "".join(c if c.isalnum() or c in "-_.=" else "_" for c in "-".join(parts))
    if len(rid.encode("utf-8")) > _RUN_ID_BYTES:
        # a folder name has at most 255 bytes: a long label (a 300-character controller
        # name) is cut, and the digest of the whole id keeps the ids of a sweep apart
        digest = hashlib.sha256(rid.encode("utf-8")).hexdigest()[:12]
        head = rid.encode("utf-8")[: _RUN_ID_BYTES - 13].decode("utf-8", errors="ignore")
        rid = f"{head}-{digest}"
    return rid


#: the longest run id [bytes of UTF-8]: a run's folder name, well within NAME_MAX (255)
_RUN_ID_BYTES = 120


def expand(spec: ExperimentSpec | LoadedSpec, *, doc: YamlDoc | None = None) -> list[RunSpec]:
    """Expand the spec's ``sweep`` into runs.

    The order is the cartesian product of the sweep lists in the order the keys are written,
    the first key outermost (so ``controller`` then ``reference.frequency`` gives all
    frequencies of the first controller first). Run ``i`` gets the seed
    ``derive_seed(spec.seed, 1, i)``, or run 0's for every run with ``common_noise: true``.

    Parameters
    ----------
    spec : ExperimentSpec or LoadedSpec
    doc : YamlDoc, optional
        The document the spec came from, for ``file:line`` in messages.

    Raises
    ------
    SpecError
        A sweep key that is not a spec field, or a swept value that makes the spec invalid.
    """
    if isinstance(spec, LoadedSpec):
        return list(spec.runs)
    if doc is None:
        doc = YamlDoc(spec.model_dump(mode="python", exclude_none=True), "<spec>", {})
    return _expand_raw(doc)[1]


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


def _shape_problem(s: ExperimentSpec) -> tuple[tuple, str] | None:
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


def _finite_problem(s: ExperimentSpec) -> tuple[tuple, str] | None:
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


def _check_kinds(doc: YamlDoc) -> None:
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


def _expand_raw(doc: YamlDoc) -> tuple[ExperimentSpec, list[RunSpec]]:
    raw = doc.data
    _check_kinds(doc)
    sweep = raw.get("sweep") or {}
    if not isinstance(sweep, dict):
        raise SpecError(f"{doc.where(('sweep',))}: sweep: expected a mapping of field: [values]")
    base = {k: v for k, v in raw.items() if k != "sweep"}
    keys = list(sweep)
    top = set(ExperimentSpec.model_fields) - {"sweep", "experiment", "seed", "chunk",
                                              "variations", "common_noise"}
    for key in keys:
        head = str(key).split(".")[0]
        if head not in top:
            raise SpecError(
                f"{doc.where(('sweep', key))}: sweep.{key}: {head!r} cannot be swept; "
                f"sweepable fields: {', '.join(sorted(top))} (dotted paths reach inside them)"
            )
        if not isinstance(sweep[key], list) or not sweep[key]:
            raise SpecError(
                f"{doc.where(('sweep', key))}: sweep.{key}: expected a non-empty list of values"
            )
    # sized from the list lengths before the product is built (a few lines can ask for 1e6)
    check_sweep_size({k: len(sweep[k]) for k in keys}, where=doc.where(("sweep",)),
                     error=SpecError)
    seed = raw.get("seed", 0)
    seed = seed if isinstance(seed, int) and seed >= 0 else 0
    runs: list[RunSpec] = []
    combos = itertools.product(*(range(len(sweep[k])) for k in keys)) if keys else [()]
    for index, combo in enumerate(combos):
        data = copy.deepcopy(base)
        lines = dict(doc.lines)
        labels: dict[str, str] = {}
        for key, j in zip(keys, combo, strict=True):
            path = tuple(key.split("."))
            value = sweep[key][j]
            try:
                _set_path(data, path, value)
            except KeyError:
                raise SpecError(
                    f"{doc.where(('sweep', key))}: sweep.{key}: {'.'.join(path[:-1])} is not a "
                    "mapping in this spec"
                ) from None
            src = ("sweep", key, j)
            for k in [k for k in lines if k[: len(path)] == path]:
                del lines[k]
            for k, line in doc.lines.items():
                if k[: len(src)] == src:
                    lines[path + k[len(src):]] = line
            labels[key] = _label(value)
        run_doc = YamlDoc(data, doc.source, lines)
        try:
            run_spec = validate(_SPEC, run_doc, error=SpecError)
        except SpecError as exc:
            if not labels:
                raise
            which = ", ".join(f"{k}={v}" for k, v in labels.items())
            raise SpecError(f"{exc.message}\n  (in the sweep run {index}: {which})") from None
        problem = _finite_problem(run_spec) or _shape_problem(run_spec)
        if problem is not None:
            fpath, msg = problem
            field_name = ".".join(fpath) or "(top level)"
            raise SpecError(f"{run_doc.where(fpath)}: {field_name}: {msg}")
        spec_recordings.resolve(run_spec, run_doc)  # issue 10: recordings, replay plants
        if run_spec.signal is None:
            return run_spec, []  # identification only
        runs.append(
            RunSpec(
                experiment=run_spec.experiment,
                index=index,
                run_id=_run_id(index, labels),
                seed=derive_seed(seed, 1, 0 if raw.get("common_noise") is True else index),
                spec=run_spec,
                labels=labels,
                source=doc.source,
            )
        )
    return runs[0].spec, runs


def _where_signal(doc: YamlDoc, run: RunSpec, name: str) -> str:
    field_name = "reference" if run.spec.reference is not None else "drive"
    return doc.where((field_name, name))


def _check_sampling(doc: YamlDoc, sig, dt: float, what: str, tag: str = "") -> None:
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


def _plant_of(loaded: LoadedSpec, s: ExperimentSpec, plant=None):
    if plant is not None:
        return plant
    return builders.build_plant(s.plant, where=loaded.doc.where(("plant",)),
                                search=loaded.path.resolve().parent)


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
        ``identify`` stage is checked after it has run (:mod:`hystctl.runner`).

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
        _check_sampling(doc, sig, s.dt, "signal", tag)
        p = _plant_of(loaded, s, plant)
        if getattr(p, "hardware", False):  # a real rig (issue 11): hystctl.rig.checks
            from hystctl.rig.checks import check_rig_run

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
                if m is not None and getattr(m, "n_inputs", 1) == 1:
                    check_model_for_reference(m, p, nz.y_to_n(r) if nz is not None else r,
                                              (lo, hi), where=doc.where(("model",)),
                                              run_id=run.run_id)
        _check_inputs(loaded, s, p, run)
        if s.frequency is not None and s.drive is None:
            _check_window(doc, s, run)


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
        _check_sampling(doc, sig, s.dt, f"{name} signal", f" [run {run.run_id}]")
        _, v = builders.build_signal(sig, s.run_duration, s.dt)
        lo, hi = lim[name]
        if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
            raise SpecError(f"{where}: inputs.{name}: spans [{v.min():.4g}, {v.max():.4g}] "
                            f"{unit}, outside the plant's range [{lo:g}, {hi:g}] {unit} "
                            f"[run {run.run_id}]")


def check_excitation(loaded: LoadedSpec, stage, plant=None) -> None:
    """The identification excitation: resolvable by dt, inside the limits (it is an input)."""
    doc, s = loaded.doc, loaded.spec
    sig = stage.excitation
    _check_sampling(doc, sig, s.dt, "excitation")
    if sig.needs_duration and stage.duration is None:
        raise SpecError(f"{doc.where(('model', 'excitation'))}: model.duration: a {sig.kind} "
                        "excitation needs duration: [s]")
    p = _plant_of(loaded, s, plant)
    lo, hi = s.limits if s.limits is not None else builders.plant_limits(p)
    _, v = builders.build_signal(sig, excitation_duration(stage), s.dt)
    unit = p.inputs[0].unit
    if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
        raise SpecError(
            f"{doc.where(('model', 'excitation'))}: model.excitation: the voltage spans "
            f"[{v.min():.4g}, {v.max():.4g}] {unit}, outside the limits [{lo:g}, {hi:g}] {unit}"
        )
    if stage.warmup > 0 and stage.warmup >= (v.size - 0.5) * s.dt:  # issue 10
        raise SpecError(
            f"{doc.where(('model', 'warmup'))}: model.warmup: {stage.warmup:g} s is not shorter "
            f"than the excitation ({v.size * s.dt:g} s); nothing would be fitted")


def excitation_duration(stage) -> float | None:
    """Length of an identification excitation in s: its own (a staircase), the stage's
    ``duration``, or five cycles of its frequency."""
    sig = stage.excitation
    if sig.own_duration() is not None:
        return None
    if stage.duration is not None:
        return stage.duration
    return 5.0 / sig.frequency_hz


def _check_window(doc: YamlDoc, s: ExperimentSpec, run: RunSpec) -> None:
    from hystctl.metrics import cycle_window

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
    from hystctl.inverse import check_invertible
    from hystctl.normalization import IDENTITY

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


#: columns of a run's data.csv before its ``inputs:`` (t, r, u, y and the DEA twin's r_n, u_n,
#: y_n): the size estimate's; a plant's own columns are known only once it is built
_BASE_COLUMNS = 7


def _length(s: ExperimentSpec) -> tuple[float, tuple[str, ...]]:
    """Simulated seconds of a run and the field that sets them, from the numbers alone (never
    from :attr:`ExperimentSpec.run_duration`, which a hostile spec can overflow)."""
    sig = s.signal
    name = "reference" if s.reference is not None else "drive"
    own = sig.own_duration()
    if own is not None:
        return float(own), (name, "repeats" if getattr(sig, "repeats", 1) > 1 else "frequency")
    if s.duration is not None:
        return float(s.duration), ("duration",)
    return s.cycles / sig.frequency, ("cycles",)


def size_spec(loaded: LoadedSpec, *, overrides=None) -> RunSize:
    """Size a spec's runs (and identification) from its numbers, and refuse past the limits.

    Nothing is sampled or allocated: the samples of each run are ``duration / dt`` (its
    ``duration``, ``cycles / frequency``, or the length a staircase fixes), the bytes of
    data.csv are samples x columns x :data:`hystctl.limits.BYTES_PER_VALUE`. The limits
    (:mod:`hystctl.limits`: samples per run, samples in all, GB written, operators and the
    fit's regressor of an ``identify`` stage) are raised with their environment variables,
    which the messages name. A spec cannot raise its own limits: a spec is a file a user may
    have been sent, and ``hystctl validate`` must be safe to run on it.

    Returns
    -------
    RunSize
        The runs' size (the identification's samples are checked, not added).

    Raises
    ------
    SpecError
        ``file:line: field: a run of N samples is beyond the limit of ...`` (exit code 2).
    """
    doc, base = loaded.doc, loaded.spec
    stage = base.model
    if stage is not None and stage.kind in STAGES:
        loaded.identify_bytes = STAGES.get(stage.kind).size(loaded, stage, overrides)
    if not loaded.runs:
        return RunSize(0, 0, _BASE_COLUMNS, 0, 0, 0)
    biggest, where, total, columns, lengths = None, "", 0.0, _BASE_COLUMNS, set()
    for run in loaded.runs:
        s = run.spec
        seconds, field_path = _length(s)
        cols = _BASE_COLUMNS + len(s.inputs)
        one = size_signal(seconds, s.dt, s.signal, columns=cols)
        if s.preroll is not None:  # simulated before the run, not written
            pre = size_runs(s.preroll.ramp + s.preroll.hold, s.dt)
            check_runs_size(pre, where=f"{doc.where(('preroll',))}: preroll",
                            overrides=overrides, error=SpecError)
        lengths.add(one.samples_per_run)
        if biggest is None or not one.samples_per_run <= biggest.samples_per_run:
            biggest, biggest_run = one, run.run_id
            where = f"{doc.where(field_path)}: {'.'.join(field_path)}"
        total += one.samples_per_run
        columns = max(columns, cols)
        if not math.isfinite(total):
            break
    if len(lengths) > 1:  # the sweep changes the length: say which run is the longest
        where += f" (run {biggest_run})"
    check_runs_size(biggest, where=where, overrides=overrides, error=SpecError)
    size = RunSize(
        samples_per_run=biggest.samples_per_run,
        runs=len(loaded.runs),
        columns=columns,
        total_samples=total,
        bytes_to_write=total * columns * BYTES_PER_VALUE,
        memory_bytes=biggest.memory_bytes,
    )
    at = doc.where(("sweep",)) + ": sweep" if base.sweep else where
    return check_runs_size(size, where=at, overrides=overrides, error=SpecError)


def size_identification(loaded: LoadedSpec, stage, overrides) -> float:
    """The excitation's samples and the fit's operators and regressor, before either exists;
    the bytes of its data.csv."""
    doc, s = loaded.doc, loaded.spec
    sig = stage.excitation
    own = sig.own_duration()
    if own is not None:
        key = "repeats" if getattr(sig, "repeats", 1) > 1 else "frequency"
        seconds, at = float(own), ("model", "excitation", key)
    elif stage.duration is not None:
        seconds, at = float(stage.duration), ("model", "duration")
    elif sig.frequency_hz:
        seconds, at = 5.0 / sig.frequency_hz, ("model", "excitation", "frequency")
    else:
        return 0.0  # a sweep without duration: refused by the spec checks
    size = size_signal(seconds, s.dt, sig, columns=6)
    check_runs_size(size, where=f"{doc.where(at)}: {'.'.join(at)}", overrides=overrides,
                    error=SpecError)
    fit = stage.fit
    n_ops = len(fit.thresholds) if fit.thresholds is not None else fit.n_operators
    if n_ops is not None:
        key = "thresholds" if fit.thresholds is not None else "n_operators"
        where = f"{doc.where(('model', 'fit', key))}: model.fit.{key}"
        check_operators(n_ops, where=where, overrides=overrides, error=SpecError)
        check_fit_size(int(size.samples_per_run), n_ops, where=where, overrides=overrides,
                       error=SpecError)
    return size.bytes_to_write


def _check_reach(model, nz, r_n, limits, where: str, tag: str) -> None:
    """A forward model's exact inverse on the reference: it must reproduce the reference and
    stay inside the limits (rate-dependent models are checked at run time)."""
    if getattr(model, "needs_dt", False):
        return
    # a Hammerstein model's dynamics have unit static gain: what it can reach in steady state
    # is what its static hysteresis reaches (the dynamics are inverted over the period by the
    # controller, hystctl.inverse.dynamics)
    model = getattr(model, "static", None) or model
    from hystctl.inverse import numerical_inverse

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


def load_spec(path: str | Path, *, check: bool = True) -> LoadedSpec:
    """Read, validate and expand a spec file.

    Parameters
    ----------
    path : str or Path
        The YAML spec.
    check : bool
        Also run :func:`check_spec` (sampling, limits, invertibility, window).

    Returns
    -------
    LoadedSpec
        ``.spec`` (the base spec), ``.runs`` (:func:`expand`'s list), ``.doc``, ``.path``.

    Raises
    ------
    SpecError
        Any problem, as ``file:line: field.path: message`` (exit code 2).
    """
    path = Path(path)
    doc = load_yaml(path, error=SpecError)
    if not isinstance(doc.data, dict):
        raise SpecError(
            f"{doc.where(())}: expected a mapping with experiment:, plant:, reference:, ..."
        )
    first, runs = _expand_raw(doc)
    spec = first.model_copy(update={"sweep": doc.data.get("sweep") or {}})
    loaded = LoadedSpec(spec=spec, runs=runs, doc=doc, path=path)
    loaded.size = size_spec(loaded)  # before check_spec samples a signal
    if spec.variations is not None:  # a Monte-Carlo study: sized, drawn, plants checked
        prepare_variations(loaded, check=check)
    if check:
        check_spec(loaded)
    return loaded


def user_code(loaded: LoadedSpec) -> list[tuple[str, str, str]]:
    """The user's own classes a spec names (``kind: python``), over all its runs.

    Returns
    -------
    list of (where, part, target)
        ``file:line`` of the part's ``kind``, ``"plant"`` or ``"controller"``, and the
        ``"package.module:Class"`` target; each distinct target once.
    """
    found: dict[tuple[str, str], str] = {}
    for run in loaded.runs or []:
        for part in ("plant", "controller"):
            ps = getattr(run.spec, part, None)
            if ps is not None and ps.kind == PYTHON_KIND:
                key = (part, str(getattr(ps, "target", "") or ""))
                found.setdefault(key, loaded.doc.where((part, "kind")))
    base = loaded.spec.plant
    if not loaded.runs and base is not None and base.kind == PYTHON_KIND:
        found.setdefault(("plant", str(getattr(base, "target", "") or "")),
                         loaded.doc.where(("plant", "kind")))
    return [(where, part, target) for (part, target), where in found.items()]


def locate_user_code(loaded: LoadedSpec) -> list[tuple[str, str, str]]:
    """:func:`user_code`, each target checked to exist without being imported
    (:func:`hystctl.registry.locate_target`): ``(where, part, module file)``.

    Raises
    ------
    SpecError
        A target that is malformed or whose module is not found.
    """
    from hystctl.registry import locate_target

    out = []
    for where, part, target in user_code(loaded):
        try:
            origin = locate_target(target, what=f"{part}.target",
                                   search=loaded.path.resolve().parent)
        except HystctlError as exc:
            raise SpecError(f"{where}: {exc.message}") from None
        out.append((where, part, origin))
    return out
