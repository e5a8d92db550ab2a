"""Model files: YAML in, validated model out, and back (file I/O at the edge of the core).

A model file is plain YAML::

    kind: mpim                 # a kind of hystctl.models.catalog.MODELS: pi | mpim | rdpi | gpi |
                               #   preisach | bouc_wen | inverse
    direction: inverse         # forward (input -> output) or inverse (as DIHC)
    input:  {name: y, unit: normalized displacement}
    output: {name: V, unit: normalized voltage}
    thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
    weights: [0.0, -0.1067, -0.1150, -0.0415, -0.0435]
    poly: [-0.2657, 1.4658, 0.0012]     # mpim: [g1, g2, g3]
    fit: {...}                 # optional: how it was identified (kept, not used)
    notes: free text

Each kind's own keys are its class's ``Schema`` (``pi`` adds ``bias`` and ``input_bias``;
``rdpi`` has ``slopes`` (k_i) and ``offsets`` (a_i) instead of ``weights``, plus ``bias`` and
``rate_tau``; ``inverse`` wraps another model file: ``{kind: inverse, method:
numerical|analytic, model: {...}}``; ``gpi`` adds ``poly`` and ``input_range``; ``preisach``
has ``input_range``, ``transition``, ``bias`` and ``weights`` as the rows of its triangle and no
``thresholds``; ``bouc_wen`` has ``form`` and that form's parameters, ``bias``, ``substeps``;
``docs/families.md``). Unknown keys are errors, reported as ``file:line: field: message``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hystctl.errors import HystctlError, InputError, ModelFileError
from hystctl.files.yamlio import YamlDoc, dump_yaml, load_yaml, validate
from hystctl.models.base import HysteresisModel
from hystctl.models.catalog import MODELS

__all__ = ["load_model", "save_model", "model_text", "model_from_dict", "model_spec",
           "model_class"]


def model_class(kind: str, *, where: str = "") -> type[HysteresisModel]:
    """The class of a model ``kind`` (:data:`hystctl.models.catalog.MODELS`)."""
    try:
        return MODELS.cls(kind, where=where)
    except InputError as exc:
        raise ModelFileError(exc.message) from None


def _node(doc: YamlDoc, path: tuple) -> Any:
    data = doc.data
    for part in path:
        data = data[part]
    return data


def model_spec(doc: YamlDoc, path: tuple = ()) -> HysteresisModel:
    """Build a model from the mapping at ``path`` of a parsed document (used by specs too)."""
    data = _node(doc, path)
    if not isinstance(data, dict):
        raise ModelFileError(
            f"{doc.where(path)}: expected a mapping with 'kind', 'thresholds', ..."
        )
    kind = data.get("kind")
    if kind not in MODELS:
        where = doc.where((*path, "kind"))
        got = "missing" if kind is None else f"unknown kind {kind!r}"
        raise ModelFileError(f"{where}: kind: {got}; valid kinds: {MODELS.valid_text()}")
    _check_size(doc, path, data)
    cls = model_class(kind)
    spec = validate(cls.Schema, doc, error=ModelFileError, path=path)
    try:
        return cls.from_schema(spec, lambda key: model_spec(doc, (*path, key)))
    except ModelFileError:
        raise
    except HystctlError as exc:
        # value errors found by the model itself (e.g. unsorted thresholds) get the file name
        field = str(exc).split(":", 1)[0].split(".")[-1]
        raise ModelFileError(f"{doc.where((*path, field))}: {exc}") from None


#: per-model lists that are not one value per operator
_NOT_PER_OPERATOR = ("poly",)


def _check_size(doc: YamlDoc, path: tuple, data: dict) -> None:
    """Refuse a model with more operators than :func:`hystctl.resources.check_operators` allows,
    from its lists' lengths, before the schema builds anything from them (a model of 2 M
    operators took over 60 s and 1.7 GB)."""
    from hystctl.resources import check_operators

    longest = None
    for key, value in data.items():
        if isinstance(value, list) and key not in _NOT_PER_OPERATOR and (
                longest is None or len(value) > len(data[longest])):
            longest = key
    if longest is not None:
        check_operators(len(data[longest]), where=f"{doc.where((*path, longest))}: {longest}",
                        error=ModelFileError)


def model_text(model: HysteresisModel, *, fit: dict[str, Any] | None = None) -> str:
    """The model file's text for ``model`` (and optional fit information), as
    :func:`save_model` writes it."""
    data = model.to_dict()
    if fit:
        data["fit"] = fit
    return dump_yaml(data)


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
    """Write ``model`` (and optional fit information) as a model file, whole or not at all.

    The file is written through :func:`hystctl.safeio.atomic_write`: a temporary file of its
    own beside ``path``, fsync, rename; a symlink is written through, a device or FIFO is
    refused, and an OS error (disk full, read-only, permission) is one
    :class:`~hystctl.safeio.OutputError` naming ``path``, with no temporary file left. Whether
    ``path`` may be replaced at all is the caller's check, before the work
    (:func:`hystctl.rundir.guards.check_output_file`).
    """
    from hystctl.safeio import atomic_write

    atomic_write(Path(path), model_text(model, fit=fit))
