"""The spec's schema: pydantic classes for every section, and the expanded runs.

One class per section of a spec file (plant, signals, model, controller, score, pre-roll,
the experiment itself); :class:`RunSpec` is one run of the sweep and :class:`LoadedSpec` a
validated file with its runs. Reading is :mod:`hystctl.spec.load`, checking
:mod:`hystctl.spec.checks`, expanding the sweep :mod:`hystctl.spec.expand`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, field_validator, model_validator

from hystctl.controllers import CONTROLLERS
from hystctl.files.yamlio import YamlDoc
from hystctl.models.catalog import MODELS
from hystctl.registry import PYTHON_KIND
from hystctl.resources import (
    RunSize,
)
from hystctl.signals import SIGNALS
from hystctl.spec.variations import VariationsSpec
from hystctl.stages import STAGES


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- plants ------------------------------------------------------------------------------
class PlantSpec(_Strict):
    """A plant of :data:`hystctl.plants.PLANTS` (``params`` override its defaults), or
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


# -- signals (references, drives, excitations: hystctl.signals.SIGNALS) ------------------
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


class InlineModelSpec(BaseModel):
    """An inline model mapping, as in a model file.

    Its keys are left open here only so that the model file's own strict schema
    (:func:`hystctl.files.modelfile.model_spec`, ``extra="forbid"``) reports them, with the spec's
    ``file:line``, when the model is built (by ``validate``, before anything runs).
    """

    model_config = ConfigDict(extra="allow")
    kind: Literal[FIT_KINDS]  # type: ignore[valid-type]


#: the spec classes of the model stages: each stage's own (:data:`hystctl.stages.STAGES`)
STAGE_SPECS = tuple(STAGES.cls(k).spec for k in STAGES)

ModelSourceSpec = Annotated[
    Union[(ModelFileRef, *STAGE_SPECS, InlineModelSpec)],  # noqa: UP007 - built from a tuple
    Field(discriminator="kind"),
]


# -- controllers (hystctl.controllers.CONTROLLERS) ------------------------------------------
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
    """The periodic steady-state test (:func:`hystctl.metrics.tracking.settling`)."""

    rel: float = Field(default=0.02, ge=0, description="band: fraction of the final e_rms")
    abs_pp: float = Field(default=0.01, ge=0, description="band: + percentage points")
    min_cycles: int = Field(default=3, ge=1)
    min_seconds: float = Field(default=10.0, ge=0)


class ScoreSpec(_Strict):
    """The metric window: which cycles of the reference e_rms and e_m are taken over, and the
    steady-state test they must pass (a run that never settles is flagged in summary.csv)."""

    cycles: str | int | list[int] = "last"
    settle: SettleSpec = Field(default_factory=SettleSpec)
    # an open-loop run that names a model is scored by the model's prediction
    warmup: float = Field(default=0.0, ge=0, description="drive with model: s the model runs "
                          "over before its prediction is scored")
    initial_state: Literal["zero", "input", "estimate"] = Field(
        default="zero", description="drive with model: the model's operator states before "
        "the first sample (hystctl.identify.predict)")


class PrerollSpec(_Strict):
    """Bring the plant to the reference's first value before t = 0 (no start-up step).

    Before the recorded run the same controller tracks a reference that ramps from the plant's
    rest output to ``r(0)`` (``ramp`` s) and holds it (``hold`` s); these samples are simulated,
    not written (``meta.json`` says what was done), with noise of their own. ``join: value``
    ramps as a half-cosine and arrives at rest; ``join: slope`` enters the run at speed: the
    ramp leaves rest at zero velocity and arrives at ``r(0)`` with the reference's first slope,
    no hold, no reversal (:mod:`hystctl.signals.joins`), as ``preroll: {ramp: 0.1, hold: 0,
    join: slope}`` enters the piezo paper's Fig. 8 triangle (``experiments/piezo/fig8.yaml``).
    A ``join: slope`` it cannot make (a hold; a ramp shorter than ``2 |r(0) - rest| /
    |slope|``, the constant-acceleration ramp; a reference that starts flat, or back towards
    the rest value) is one message naming the field and what would be right: checked from
    the simulated plant's rest output before anything runs, and from a rig's measured
    ``y(0)`` when its run starts (nothing is commanded then).
    """

    ramp: float = Field(default=2.0, ge=0, description="s")
    hold: float = Field(default=0.0, ge=0, description="s (join: slope: 0)")
    join: Literal["value", "slope"] = Field(
        default="value",
        description="how the ramp meets r(0): value (half-cosine, arrives at rest) or slope "
        "(rest + (r(0) - rest) ((t + T) / T)^m, arrives with the reference's first slope; "
        "needs ramp >= 2 |r(0) - rest| / |slope| and hold: 0)")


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
    #: a Monte-Carlo study: the runs on ``n`` drawn plants (hystctl.spec.variations)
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


#: validates one run's mapping into an :class:`ExperimentSpec`
SPEC_ADAPTER = TypeAdapter(ExperimentSpec)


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
    #: a Monte-Carlo study's drawn variations (:func:`hystctl.spec.variations.prepare_variations`)
    variations: Any = None

    def where(self, *field_path) -> str:
        """``file:line`` of a field."""
        return self.doc.where(tuple(field_path))

