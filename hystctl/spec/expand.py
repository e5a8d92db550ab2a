"""A spec's sweep expanded into runs: run ids, seeds, the product of the sweep's lists."""

from __future__ import annotations

import copy
import hashlib
import itertools
from typing import Any

from hystctl.errors import SpecError
from hystctl.files.yamlio import YamlDoc, validate
from hystctl.noise import derive_seed
from hystctl.resources import (
    check_sweep_size,
)
from hystctl.spec import recordings as spec_recordings
from hystctl.spec.checks import check_kinds, finite_problem, shape_problem
from hystctl.spec.schema import SPEC_ADAPTER, ExperimentSpec, LoadedSpec, RunSpec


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
    return expand_doc(doc)[1]


def expand_doc(doc: YamlDoc) -> tuple[ExperimentSpec, list[RunSpec]]:
    """The base spec and the runs of a spec document: kinds checked first, then every run
    validated (``file:line`` of the swept value in a message), sized and shape-checked."""
    raw = doc.data
    check_kinds(doc)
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
            run_spec = validate(SPEC_ADAPTER, run_doc, error=SpecError)
        except SpecError as exc:
            if not labels:
                raise
            which = ", ".join(f"{k}={v}" for k, v in labels.items())
            raise SpecError(f"{exc.message}\n  (in the sweep run {index}: {which})") from None
        problem = finite_problem(run_spec) or shape_problem(run_spec)
        if problem is not None:
            fpath, msg = problem
            field_name = ".".join(fpath) or "(top level)"
            raise SpecError(f"{run_doc.where(fpath)}: {field_name}: {msg}")
        spec_recordings.resolve(run_spec, run_doc)  # recorded signals, replay plants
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


