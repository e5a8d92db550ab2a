"""A spec's ``variations:`` section: plant parameters drawn from distributions, seeded.

A Monte-Carlo robustness study runs the spec's controller on ``n`` variations of its plant,
each with some parameters drawn anew (:mod:`hystctl.engine.study` runs them)::

    variations:
      n: 200                       # variations of the plant
      seed: 7                      # default: the spec's seed
      keep_data: {first: 3, worst: 2}   # data.csv of a few (default none; N = first N; all)
      draw:                        # plant.params.<name>[.<key>]: a distribution
        plant.params.creep_fraction: {truncnormal: [0.06, 0.01, 0.0, 0.2]}
        plant.params.mode_hz: {uniform: [4.5, 5.5]}
        plant.params.noise_std: {scale: {lognormal: [1.0, 0.2]}}
        plant.params.model.weights: {scale: {normal: [1.0, 0.05]}}   # each weight +- 5 %
        plant.params.model.poly: {scale: {normal: [1.0, 0.02]}, shared: true}

A draw is one of three forms (:mod:`hystctl.spec.distributions` for the distributions):

- ``{DIST: [...]}``: the parameter's value is drawn (a number);
- ``{scale: {DIST: [...]}}``: its nominal value times a drawn factor (``+- %``);
- ``{offset: {DIST: [...]}}``: its nominal value plus a drawn amount.

The nominal value is the spec's own (``plant.params``) or, where the spec gives none, the
plant's default (``DEATwin.creep_fraction``, the Table I model's weights). A list parameter
(a model's ``weights``) takes ``scale`` or ``offset``: one independent draw per element, or
one for all of them with ``shared: true``. The model the *controller* uses is never drawn: it
is designed (identified, or given) once, on the nominal plant.

Seeding
-------
Variation ``i`` draws parameter ``p`` from ``numpy.random.SeedSequence(seed, spawn_key=(7, i,
crc32(p)))`` (7 keeps these streams apart from the runs' noise keys, :func:`hystctl.spec.load.
derive_seed`). So a variation is a pure function of ``(seed, i)``: it does not depend on the
backend that runs it, the order, the batch, nor on which other parameters are drawn (adding a
parameter leaves the others' values as they were). Its sensor noise is seeded by
``derive_seed(seed, 8, i)``: variation ``i`` sees the same noise under every controller of a
sweep, so controllers are compared on the same plants (common random numbers).

Checks (each ``file:line: variations.field: message``, exit code 2, before anything runs): the
count is sized first (``n`` x the sweep's runs against ``HYSTCTL_MAX_RUNS``, their samples
against the sample limits), then every path must name a parameter of the plant (the valid ones
are listed) holding a number or a list of numbers, every distribution must be valid, and
every drawn plant is built, so that a draw the plant refuses (a negative creep fraction from a
wide normal) is reported with the variation and its values.
"""

from __future__ import annotations

import copy
import math
import zlib
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hystctl.errors import HystctlError, SpecError
from hystctl.resources import BYTES_PER_VALUE, RunSize, check_runs_size, limit
from hystctl.spec import builders
from hystctl.spec.distributions import DISTRIBUTIONS

__all__ = [
    "KeepData",
    "VariationsSpec",
    "Draw",
    "Variations",
    "prepare_variations",
    "DRAW_KEY",
    "NOISE_KEY",
    "MODES",
]

#: the first spawn key of the parameter draws and of the variations' noise seeds
DRAW_KEY, NOISE_KEY = 7, 8
#: the forms of a draw other than a value drawn as it is
MODES = ("scale", "offset")
#: bytes of one summary.csv row of a study, beside its drawn values (an estimate)
_ROW_BYTES = 320


class KeepData(BaseModel):
    """Which variations keep their ``data.csv``: the first ``first`` and the ``worst`` worst
    (by e_rms, re-simulated after the study: a variation is reproducible from its seed)."""

    model_config = ConfigDict(extra="forbid")
    first: int = Field(default=0, ge=0)
    worst: int = Field(default=0, ge=0)


class VariationsSpec(BaseModel):
    """The ``variations:`` section (module docstring)."""

    model_config = ConfigDict(extra="forbid")
    n: int = Field(ge=1, description="variations of the plant")
    seed: int | None = Field(default=None, ge=0, description="default: the spec's seed")
    draw: dict[str, Any] = Field(min_length=1, description="plant.params.<name>: distribution")
    keep_data: int | Literal["all", "none"] | KeepData = Field(
        default=0, description="data.csv kept: N (the first N), all, none, {first, worst}")
    batch: int | None = Field(default=None, ge=1, description="variations per task")

    @property
    def keep(self) -> KeepData | Literal["all"]:
        """``keep_data`` as :class:`KeepData`, or ``"all"``."""
        k = self.keep_data
        if k == "all":
            return "all"
        if k == "none":
            return KeepData()
        if isinstance(k, int):
            if k < 0:
                raise ValueError("keep_data: must be >= 0")
            return KeepData(first=k)
        return k


@dataclass(frozen=True)
class Draw:
    """One drawn parameter.

    Attributes
    ----------
    path : str
        As written: ``"plant.params.model.weights"``.
    keys : tuple of str
        The keys below ``plant.params``: ``("model", "weights")``.
    mode : {"value", "scale", "offset"}
    dist : hystctl.spec.distributions.Distribution
    shared : bool
        A list parameter takes one draw for all its elements.
    where : str
        ``file:line`` of the draw in the spec.
    """

    path: str
    keys: tuple[str, ...]
    mode: str
    dist: Any
    shared: bool
    where: str

    def numbers(self, i: int, seed: int, size: int) -> np.ndarray:
        """The ``size`` numbers variation ``i`` draws for this parameter (module docstring)."""
        ss = np.random.SeedSequence(int(seed), spawn_key=(DRAW_KEY, int(i),
                                                          zlib.crc32(self.path.encode())))
        return self.dist.sample(np.random.Generator(np.random.PCG64(ss)), size)

    def apply(self, nominal, numbers: np.ndarray):
        """The parameter's value from its nominal value and the drawn numbers."""
        if self.mode == "value":
            return float(numbers[0])
        if isinstance(nominal, list):
            x = np.asarray(nominal, dtype=float)
            d = np.full(x.size, numbers[0]) if self.shared else numbers
            return [float(v) for v in (x * d if self.mode == "scale" else x + d)]
        return float(nominal * numbers[0] if self.mode == "scale" else nominal + numbers[0])


@dataclass
class Variations:
    """The variations of a study: their draws and numbers, and each variation's plant.

    Attributes
    ----------
    spec : VariationsSpec
    seed : int
        The seed the draws and the noise derive from.
    draws : list of Draw
        In the order written.
    sizes : list of int
        Numbers each draw takes per variation (1, or a list parameter's length).
    lengths : dict
        ``{path: length}`` of the list parameters (their nominal's length).
    numbers : list of ndarray, shape (n, size)
        The drawn numbers of every variation, per draw.
    """

    spec: VariationsSpec
    seed: int
    draws: list[Draw]
    sizes: list[int]
    lengths: dict[str, int] = field(default_factory=dict)
    numbers: list[np.ndarray] = field(default_factory=list)

    @property
    def n(self) -> int:
        """Number of variations."""
        return self.spec.n

    def noise_seed(self, i: int) -> int:
        """Sensor-noise seed of variation ``i`` (the same under every run of a sweep)."""
        ss = np.random.SeedSequence(int(self.seed), spawn_key=(NOISE_KEY, int(i)))
        return int(ss.generate_state(1, dtype=np.uint32)[0])

    def values(self, plant_spec, plant, i: int) -> dict[str, float | list[float]]:
        """``{path: value}`` of variation ``i`` on a run whose plant is ``plant_spec``
        (``plant``: that plant built, for the defaults)."""
        out = {}
        for d, nums in zip(self.draws, self.numbers, strict=True):
            nominal = _nominal(plant_spec.params, plant, d.keys)
            out[d.path] = d.apply(nominal, nums[i])
        return out

    def plant_spec(self, plant_spec, plant, i: int):
        """The plant spec of variation ``i``: ``plant_spec`` with its drawn parameters set."""
        params = copy.deepcopy(dict(plant_spec.params))
        for d, value in zip(self.draws, self.values(plant_spec, plant, i).values(), strict=True):
            head = d.keys[0]
            if len(d.keys) > 1 and not isinstance(params.get(head), dict):
                params[head] = _as_data(getattr(plant, head))
            node = params
            for k in d.keys[:-1]:
                node = node[k]
            node[d.keys[-1]] = value
        return plant_spec.model_copy(update={"params": params})

    def columns(self) -> list[str]:
        """The summary.csv columns of the drawn values: a path, or ``path[j]`` per element."""
        cols = []
        for d in self.draws:
            n = self.lengths.get(d.path)
            cols += [d.path] if n is None else [f"{d.path}[{j}]" for j in range(n)]
        return cols

    def flat(self, values: dict[str, Any]) -> dict[str, float]:
        """:meth:`values` spread into :meth:`columns`."""
        out = {}
        for path, v in values.items():
            if isinstance(v, list):
                out.update({f"{path}[{j}]": x for j, x in enumerate(v)})
            else:
                out[path] = v
        return out

    def to_dict(self) -> dict[str, Any]:
        """What ``study.json`` records: n, seed, and every draw with its distribution."""
        return {
            "n": self.n,
            "seed": self.seed,
            "draw": {d.path: ({d.mode: d.dist.to_dict(), **({"shared": True} if d.shared
                                                              else {})}
                              if d.mode != "value" else d.dist.to_dict())
                     for d in self.draws},
            "keep_data": self.spec.keep if self.spec.keep == "all"
            else self.spec.keep.model_dump(),
            "seeding": "SeedSequence(seed, spawn_key=(7, i, crc32(path))) per parameter; "
                       "noise derive_seed(seed, 8, i)",
        }


# -- nominal values ------------------------------------------------------------------------
def _as_data(value: Any) -> Any:
    """A plant attribute as spec data: a model as its dict, an array as a list."""
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


def _nominal(params: dict, plant, keys: tuple[str, ...]):
    head = keys[0]
    node = params[head] if head in params else _as_data(getattr(plant, head))
    for k in keys[1:]:
        node = _as_data(node)[k]
    return _as_data(node)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.number) and not isinstance(v, bool)


# -- parsing -----------------------------------------------------------------------------------
def _distribution(value: Any, where: str, field_name: str):
    valid = ", ".join(DISTRIBUTIONS.kinds())
    if not isinstance(value, dict) or len(value) != 1:
        raise SpecError(f"{where}: {field_name}: expected one distribution as {{kind: "
                        f"[parameters]}}, e.g. {{normal: [mean, std]}}; got {value!r}; valid "
                        f"kinds: {valid}")
    ((kind, args),) = value.items()
    if kind not in DISTRIBUTIONS:
        raise SpecError(f"{where}: {field_name}: unknown distribution {kind!r}; valid "
                        f"distributions: {valid}")
    cls = DISTRIBUTIONS.cls(kind)
    try:
        if isinstance(args, dict):
            return cls(**{str(k): v for k, v in args.items()})
        if isinstance(args, list):
            return cls(*args)
        raise HystctlError(f"{kind}: expected its parameters as a list [{', '.join(cls.params)}] "
                           f"or a mapping, got {args!r}")
    except HystctlError as exc:
        raise SpecError(f"{where}: {field_name}: {exc.message}") from None


def _draw(path: str, value: Any, where: str) -> Draw:
    field_name = f"variations.draw.{path}"
    parts = str(path).split(".")
    if parts[:2] != ["plant", "params"] or len(parts) < 3 or not all(parts):
        raise SpecError(f"{where}: {field_name}: only plant parameters are drawn; write "
                        "plant.params.<name> (or plant.params.<name>.<key>, e.g. "
                        "plant.params.model.weights)")
    keys = tuple(parts[2:])
    if isinstance(value, dict) and set(value) & set(MODES):
        modes = [m for m in MODES if m in value]
        extra = sorted(set(value) - {*MODES, "shared"})
        if len(modes) != 1 or extra:
            unknown = f"; unknown {', '.join(extra)}" if extra else ""
            raise SpecError(f"{where}: {field_name}: give one of scale: or offset: (and "
                            f"optionally shared: true){unknown}")
        shared = value.get("shared", False)
        if not isinstance(shared, bool):
            raise SpecError(f"{where}: {field_name}.shared: expected true or false, got "
                            f"{shared!r}")
        mode = modes[0]
        dist = _distribution(value[mode], where, f"{field_name}.{mode}")
        return Draw(path, keys, mode, dist, shared, where)
    if isinstance(value, dict) and "shared" in value:
        raise SpecError(f"{where}: {field_name}.shared: only with scale: or offset:")
    return Draw(path, keys, "value", _distribution(value, where, field_name), False, where)


def _check_path(d: Draw, plant_spec, plant, kind: str) -> int | None:
    """Check a draw against the nominal plant; the length of a list parameter, or None."""
    field_name = f"variations.draw.{d.path}"
    head = d.keys[0]
    names = builders.params_of(type(plant))
    if names is not None and head not in names:
        raise SpecError(f"{d.where}: {field_name}: plant {kind} has no parameter {head!r}; "
                        f"its parameters: {', '.join(names)}")
    if head not in plant_spec.params and not hasattr(plant, head):
        raise SpecError(f"{d.where}: {field_name}: plant {kind} has no attribute {head!r} to "
                        "take a nominal value from; give plant.params." + head)
    node = plant_spec.params[head] if head in plant_spec.params else getattr(plant, head)
    for j, k in enumerate(d.keys[1:], start=1):
        data = _as_data(node)
        if not isinstance(data, dict) or k not in data:
            at = "plant.params." + ".".join(d.keys[:j])
            keys = f"; its keys: {', '.join(map(str, data))}" if isinstance(data, dict) else \
                f" (it is {type(node).__name__}, not a mapping)"
            raise SpecError(f"{d.where}: {field_name}: {at} has no {k!r}{keys}")
        node = data[k]
    nominal = _as_data(node)
    if isinstance(nominal, list):
        if not nominal or not all(_is_number(v) for v in nominal):
            raise SpecError(f"{d.where}: {field_name}: the nominal value {nominal!r} is not a "
                            "list of numbers")
        if d.mode == "value":
            raise SpecError(f"{d.where}: {field_name}: a list parameter ({len(nominal)} "
                            "values) takes {scale: DIST} or {offset: DIST} (one draw per "
                            "element; shared: true for one draw for all)")
        return len(nominal)
    if d.shared:
        raise SpecError(f"{d.where}: {field_name}.shared: only for a list parameter")
    if d.mode == "value":
        if nominal is not None and not _is_number(nominal):
            raise SpecError(f"{d.where}: {field_name}: the parameter holds {nominal!r}, not "
                            "a number")
        return None
    if not _is_number(nominal):
        what = "no nominal value (null)" if nominal is None else f"{nominal!r}, not a number"
        raise SpecError(f"{d.where}: {field_name}: {d.mode}: the parameter has {what} to "
                        f"{d.mode}; draw its value instead ({{normal: [mean, std]}})")
    return None


# -- the section, checked ---------------------------------------------------------------------
def _size(loaded, vs: VariationsSpec) -> RunSize:
    """The study's size from its numbers, before anything is drawn (:mod:`hystctl.resources`)."""
    doc = loaded.doc
    base = loaded.size
    runs = len(loaded.runs)
    total_runs = vs.n * runs
    cap = limit("runs", error=SpecError)
    where = f"{doc.where(('variations', 'n'))}: variations.n"
    if total_runs > cap:
        raise SpecError(
            f"{where}: {vs.n:,} variations x {runs:,} run(s) are {total_runs:,} runs, beyond "
            f"the limit of {cap:,.0f} runs; draw fewer variations, or raise the limit with "
            f"HYSTCTL_MAX_RUNS={total_runs} if this is intended")
    keep = vs.keep
    kept = total_runs if keep == "all" else min(vs.n, keep.first + keep.worst) * runs
    per_run = base.samples_per_run
    size = RunSize(
        samples_per_run=per_run,
        runs=total_runs,
        columns=base.columns,
        total_samples=base.total_samples * vs.n,
        bytes_to_write=kept * per_run * base.columns * BYTES_PER_VALUE
        + total_runs * (_ROW_BYTES + 20 * 8 * len(vs.draw)),
        memory_bytes=base.memory_bytes,
    )
    return check_runs_size(size, where=where, error=SpecError)


def prepare_variations(loaded, *, check: bool = True) -> Variations:
    """Size, parse and draw a spec's ``variations:``; with ``check``, build every drawn plant.

    Parameters
    ----------
    loaded : hystctl.spec.schema.LoadedSpec
        A spec with ``variations:`` (its runs expanded and sized).
    check : bool
        Build each variation's plant (the plant's own checks of its parameters).

    Returns
    -------
    Variations
        Also stored as ``loaded.variations``; ``loaded.size`` becomes the study's size.

    Raises
    ------
    SpecError
        ``file:line: variations.field: message`` (module docstring).
    """
    doc, base = loaded.doc, loaded.spec
    vs = base.variations
    if not loaded.runs:
        raise SpecError(f"{doc.where(('variations',))}: variations: a study needs runs (a "
                        "reference: and a controller:); this spec only identifies a model")
    if any(r.spec.reference is None for r in loaded.runs):
        raise SpecError(f"{doc.where(('variations',))}: variations: a study scores a "
                        "controller tracking a reference; this spec drives the plant open "
                        "loop (drive:), which has no tracking error to compare")
    loaded.size = _size(loaded, vs)
    seed = base.seed if vs.seed is None else vs.seed
    draws = [_draw(str(p), v, doc.where(("variations", "draw", p))) for p, v in vs.draw.items()]
    # every distinct plant of the runs (a sweep may change it): paths checked on each
    plants = _plants(loaded)
    if any(getattr(p, "hardware", False) for _, p in plants):
        raise SpecError(f"{doc.where(('variations',))}: variations: plant {plants[0][0].kind} "
                        "is a real device; a study draws variations of a simulated plant")
    lists: dict[str, int] = {}
    for plant_spec, plant in plants:
        for d in draws:
            length = _check_path(d, plant_spec, plant, plant_spec.kind)
            if length is not None:
                if lists.setdefault(d.path, length) != length:
                    raise SpecError(f"{d.where}: variations.draw.{d.path}: its length "
                                    "changes across the sweep's runs")
    sizes = [1 if (d.mode == "value" or d.shared) else lists.get(d.path, 1) for d in draws]
    var = Variations(vs, int(seed), draws, sizes, lists)
    var.numbers = [np.stack([d.numbers(i, var.seed, s) for i in range(vs.n)])
                   for d, s in zip(draws, sizes, strict=True)]
    for d, nums in zip(draws, var.numbers, strict=True):
        if not np.all(np.isfinite(nums)):  # pragma: no cover - finite parameters, finite draws
            raise SpecError(f"{d.where}: variations.draw.{d.path}: a draw is not finite")
    if check:
        for plant_spec, plant in plants:
            _build_all(loaded, var, plant_spec, plant)
    loaded.variations = var
    return var


def _plants(loaded) -> list[tuple[Any, Any]]:
    """``(plant spec, plant)`` of every distinct plant of the runs."""
    out: list[tuple[Any, Any]] = []
    seen = []
    search = loaded.path.resolve().parent
    for run in loaded.runs:
        ps = run.spec.plant
        if ps in seen:
            continue
        seen.append(ps)
        out.append((ps, builders.build_plant(ps, where=loaded.where("plant"),
                                             limits=run.spec.limits, search=search)))
    return out


def _build_all(loaded, var: Variations, plant_spec, plant) -> None:
    """Build every variation's plant; a refused draw names the variation and its values."""
    search = loaded.path.resolve().parent
    limits = loaded.spec.limits
    for i in range(var.n):
        ps = var.plant_spec(plant_spec, plant, i)
        try:
            builders.build_plant(ps, where="", limits=limits, search=search)
        except HystctlError as exc:
            values = var.values(plant_spec, plant, i)
            msg = exc.message.removeprefix(": ").removeprefix("plant: ")
            blame = next((d for d in var.draws if d.keys[-1] in msg), None)
            where = blame.where if blame is not None else loaded.where("variations", "draw")
            name = f"variations.draw.{blame.path}" if blame is not None else "variations.draw"
            shown = ", ".join(f"{p.removeprefix('plant.params.')} = {_show(v)}"
                              for p, v in values.items())
            raise SpecError(f"{where}: {name}: variation {i} draws {shown}, which plant "
                            f"{plant_spec.kind} refuses: {msg}; narrow or bound the "
                            "distribution (truncnormal: [mean, std, low, high])") from None


def _show(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}" if math.isfinite(v) else str(v)
