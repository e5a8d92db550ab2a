"""Model files: YAML in, validated model out, and back.

A model file is plain YAML::

    kind: mpim                 # pi | mpim | rdpi | inverse
    direction: inverse         # forward (input -> output) or inverse (as DIHC)
    input:  {name: y, unit: normalized displacement}
    output: {name: V, unit: normalized voltage}
    thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
    weights: [0.0, -0.1067, -0.1150, -0.0415, -0.0435]
    poly: [-0.2657, 1.4658, 0.0012]     # mpim: [g1, g2, g3]
    fit: {...}                 # optional: how it was identified (kept, not used)
    notes: free text

``pi`` adds ``bias`` and ``input_bias``; ``rdpi`` has ``slopes`` (k_i) and ``offsets`` (a_i)
instead of ``weights``, plus ``bias`` and ``rate_tau``. ``inverse`` wraps one of them:
``{kind: inverse, method: numerical|analytic, model: {...}}``. Unknown keys are errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from hystctl.errors import HystctlError, ModelFileError
from hystctl.models.base import HysteresisModel, Signal
from hystctl.models.inverse_model import InverseModel
from hystctl.models.mpim import MPIM
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel
from hystctl.yamlio import YamlDoc, dump_yaml, load_yaml, validate

__all__ = ["MODEL_KINDS", "ModelSpec", "load_model", "save_model", "model_from_dict", "model_spec"]

#: registry: a model file's ``kind`` -> class
MODEL_KINDS: dict[str, type[HysteresisModel]] = {"pi": PIModel, "mpim": MPIM, "rdpi": RDPIModel}
# the inverse of one of the kinds above (engineer B): {kind: inverse, method: ..., model: {...}}
MODEL_KINDS["inverse"] = InverseModel


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SignalSpec(_Strict):
    name: str
    unit: str = ""


class _Common(_Strict):
    direction: Literal["forward", "inverse"] = "forward"
    input: SignalSpec = SignalSpec(name="u")
    output: SignalSpec = SignalSpec(name="y")
    thresholds: list[float] = Field(min_length=1)
    notes: str = ""
    fit: dict[str, Any] | None = None


class PISpec(_Common):
    kind: Literal["pi"]
    weights: list[float] = Field(min_length=1)
    bias: float = 0.0
    input_bias: float = 0.0


class MPIMSpec(_Common):
    kind: Literal["mpim"]
    weights: list[float] = Field(min_length=1)
    poly: list[float] = Field(min_length=3, max_length=3)


class RDPISpec(_Common):
    kind: Literal["rdpi"]
    slopes: list[float] = Field(min_length=1)
    offsets: list[float] = Field(min_length=1)
    bias: float = 0.0
    rate_tau: float = Field(default=0.0, ge=0.0)


_ForwardSpec = Annotated[PISpec | MPIMSpec | RDPISpec, Field(discriminator="kind")]


class InverseSpec(_Strict):
    kind: Literal["inverse"]
    method: Literal["numerical", "analytic"] = "numerical"
    model: _ForwardSpec
    notes: str = ""
    fit: dict[str, Any] | None = None


ModelSpec = Annotated[PISpec | MPIMSpec | RDPISpec | InverseSpec, Field(discriminator="kind")]


_MODEL_ADAPTER = TypeAdapter(ModelSpec)


def _build(spec: BaseModel) -> HysteresisModel:
    if isinstance(spec, InverseSpec):
        return InverseModel(of=_build(spec.model), method=spec.method, notes=spec.notes)
    common = dict(
        thresholds=spec.thresholds,
        direction=spec.direction,
        input=Signal(spec.input.name, spec.input.unit),
        output=Signal(spec.output.name, spec.output.unit),
        notes=spec.notes,
    )
    if isinstance(spec, PISpec):
        return PIModel(weights=spec.weights, bias=spec.bias, input_bias=spec.input_bias, **common)
    if isinstance(spec, MPIMSpec):
        return MPIM(weights=spec.weights, poly=spec.poly, **common)
    return RDPIModel(
        weights=spec.offsets, slopes=spec.slopes, bias=spec.bias, rate_tau=spec.rate_tau, **common
    )


def _check_kind(doc: YamlDoc, base: tuple = ()) -> None:
    data = doc.data
    for part in base:
        data = data[part]
    if not isinstance(data, dict):
        raise ModelFileError(
            f"{doc.where(base)}: expected a mapping with 'kind', 'thresholds', ..."
        )
    kind = data.get("kind")
    if kind not in MODEL_KINDS:
        where = doc.where((*base, "kind"))
        got = "missing" if kind is None else f"unknown kind {kind!r}"
        raise ModelFileError(f"{where}: kind: {got}; valid kinds: {', '.join(MODEL_KINDS)}")


def model_spec(doc: YamlDoc, path: tuple = ()) -> HysteresisModel:
    """Build a model from the mapping at ``path`` of a parsed document (used by specs too)."""
    _check_kind(doc, path)
    spec = validate(_MODEL_ADAPTER, doc, error=ModelFileError, path=path)
    try:
        return _build(spec)
    except HystctlError as exc:
        # value errors found by the model itself (e.g. unsorted thresholds) get the file name
        field = str(exc).split(":", 1)[0].split(".")[-1]
        raise ModelFileError(f"{doc.where((*path, field))}: {exc}") from None


def model_from_dict(data: dict[str, Any], *, source: str = "<model>") -> HysteresisModel:
    """Build a model from plain data (the same rules as a model file)."""
    return model_spec(YamlDoc(data, source, {}))


def load_model(path: str | Path) -> HysteresisModel:
    """Read and validate a model file.

    Raises
    ------
    ModelFileError
        Missing file, YAML error, unknown kind, missing or extra keys, bad values; the message
        names the file, the line and the field.
    """
    doc = load_yaml(Path(path), error=ModelFileError)
    if doc.data is None:
        raise ModelFileError(f"{path}: the file is empty; expected a model with 'kind: ...'")
    return model_spec(doc)


def save_model(
    model: HysteresisModel, path: str | Path, *, fit: dict[str, Any] | None = None
) -> None:
    """Write ``model`` (and optional fit information) as a model file, atomically."""
    data = model.to_dict()
    if fit:
        data["fit"] = fit
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dump_yaml(data), encoding="utf-8")
    tmp.replace(path)
