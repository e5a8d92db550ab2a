"""The ``identify`` model stage: the DEA paper's identification (Fig. 7).

``model: {kind: identify, excitation: ..., fit: ...}`` (:class:`IdentifyStageSpec`) drives
the spec's plant open loop with one excitation and fits one model, in normalized units where
the plant has them; written to its folder: ``data.csv`` (the excitation and the response),
``fit.json`` and ``model.yaml`` (all three or none). The stage checks its excitation
(:func:`check_excitation`) and sizes it (:func:`size_identification`) before anything runs;
after the fit, :func:`check_identified` checks the model against the runs' references.

This module is the whole stage (spec, checks, sizing, run): it imports the spec's builders
and the maths, never the spec's loader or the engine, so the registry (:data:`STAGES
<hystctl.stages.STAGES>`) lists it without a cycle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hystctl.errors import HystctlError, SpecError
from hystctl.files.modelfile import model_text
from hystctl.identify import fit
from hystctl.identify.window import fit_window
from hystctl.interrupts import deferred
from hystctl.metrics.tracking import cycle_window, stable_region
from hystctl.models import Signal
from hystctl.models.catalog import MODELS
from hystctl.noise import derive_seed
from hystctl.resources import check_fit_size, check_operators, check_runs_size, size_signal
from hystctl.rundir.folder import format_block, json_text
from hystctl.safeio import atomic_write_all, io_errors
from hystctl.signals import SIGNALS
from hystctl.spec import builders
from hystctl.stages.base import ModelStage

__all__ = ["FitSpec", "IdentifyStageSpec", "IdentifyStage", "IDENTIFY", "IDENTIFY_FILES",
           "identify_excitation", "check_excitation", "check_identified",
           "excitation_duration", "size_identification"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


_kinds = tuple(SIGNALS.cls(k) for k in SIGNALS)
_Signal = Annotated[_kinds[0] if len(_kinds) == 1 else Union[_kinds],  # noqa: UP007
                    Field(discriminator="kind")]

#: model kinds the stage can fit (those ``hystctl identify`` can fit)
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
    excitation: _Signal
    fit: FitSpec
    duration: float | None = Field(default=None, gt=0)
    cycles: str | int | list[int] | None = Field(
        default=None, description="cycles of the excitation used for the fit (default all)"
    )
    region: Literal["all", "stable"] = Field(
        default="all",
        description="stable: fit only the repetitions after the response stopped drifting "
        "(DEA Sec. II.C; hystctl.metrics.tracking.stable_region)",
    )
    drift_tol: float = Field(default=5e-4, gt=0, description="stable region: largest drift "
                             "between repetitions, fraction of the response range")
    # a recording that starts mid-history (hystctl.identify.fit's warmup/initial_state)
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


# -- before anything runs ----------------------------------------------------------------
def excitation_duration(stage) -> float | None:
    """Length of an identification excitation in s: its own (a staircase), the stage's
    ``duration``, or five cycles of its frequency."""
    sig = stage.excitation
    if sig.own_duration() is not None:
        return None
    if stage.duration is not None:
        return stage.duration
    return 5.0 / sig.frequency_hz


def check_excitation(loaded, stage, plant=None) -> None:
    """The identification excitation: resolvable by dt, inside the limits (it is an input).

    Raises
    ------
    SpecError
        ``file:line: field: message``.
    """
    doc, s = loaded.doc, loaded.spec
    sig = stage.excitation
    builders.check_sampling(doc, sig, s.dt, "excitation")
    if sig.needs_duration and stage.duration is None:
        raise SpecError(f"{doc.where(('model', 'excitation'))}: model.duration: a {sig.kind} "
                        "excitation needs duration: [s]")
    p = plant if plant is not None else builders.build_plant(
        s.plant, where=loaded.where("plant"), search=loaded.path.resolve().parent)
    lo, hi = s.limits if s.limits is not None else builders.plant_limits(p)
    _, v = builders.build_signal(sig, excitation_duration(stage), s.dt)
    unit = p.inputs[0].unit
    if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
        raise SpecError(
            f"{doc.where(('model', 'excitation'))}: model.excitation: the voltage spans "
            f"[{v.min():.4g}, {v.max():.4g}] {unit}, outside the limits [{lo:g}, {hi:g}] {unit}"
        )
    if stage.warmup > 0 and stage.warmup >= (v.size - 0.5) * s.dt:
        raise SpecError(
            f"{doc.where(('model', 'warmup'))}: model.warmup: {stage.warmup:g} s is not shorter "
            f"than the excitation ({v.size * s.dt:g} s); nothing would be fitted")


def size_identification(loaded, stage, overrides) -> float:
    """The excitation's samples and the fit's operators and regressor, before either exists
    (refused past :mod:`hystctl.resources`); the bytes of its data.csv."""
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
    fs = stage.fit
    n_ops = len(fs.thresholds) if fs.thresholds is not None else fs.n_operators
    if n_ops is not None:
        key = "thresholds" if fs.thresholds is not None else "n_operators"
        where = f"{doc.where(('model', 'fit', key))}: model.fit.{key}"
        check_operators(n_ops, where=where, overrides=overrides, error=SpecError)
        check_fit_size(int(size.samples_per_run), n_ops, where=where, overrides=overrides,
                       error=SpecError)
    return size.bytes_to_write


# -- the stage's run -----------------------------------------------------------------------
def _excite(plant, stage, dt: float, seed: int):
    """Drive the plant open loop with the stage's excitation; ``(t, u, y)`` in s and the
    first input's and output's units (kV, mm for the DEA twin)."""

    if stage.excitation.needs_duration and stage.duration is None:
        raise SpecError(f"model.duration: a {stage.excitation.kind} excitation needs duration: "
                        "[s]")
    t, u = builders.build_signal(stage.excitation, excitation_duration(stage), dt)
    y, _ = plant.respond(u, dt, seed=seed)
    if y.ndim > 1:
        y = y[:, 0]
    return t, u, y


#: the files an ``identify`` stage writes in its folder, in the order they are put in place
IDENTIFY_FILES = ("data.csv", "fit.json", "model.yaml")
_IDENTIFY_COLUMNS = ("t", "u", "y", "u_n", "y_n", "used")


def _identify(loaded, plant=None):
    """Excite the plant and fit: ``(FitResult, the excitation's columns, the region used)``."""

    spec = loaded.spec
    stage = loaded.spec.model
    if plant is None:
        plant = builders.build_plant(spec.plant, where=loaded.where("plant"), limits=spec.limits,
                                     search=loaded.path.resolve().parent)
    seed = derive_seed(spec.seed, 0)
    t, u, y = _excite(plant, stage, spec.dt, seed)
    norm = plant.normalization
    # a plant without normalized units (a replay of a recording) is identified in its own
    u_n, y_n = (norm.u_to_n(u), norm.y_to_n(y)) if norm is not None else (u, y)
    mask = np.ones(t.size, dtype=bool)
    region = {"kind": "all", "t_start_s": float(t[0]), "t_end_s": float(t[-1] + spec.dt)}
    if stage.cycles is not None:
        f = stage.excitation.frequency_hz
        try:
            mask = cycle_window(t, f, stage.cycles)
        except HystctlError as exc:
            raise SpecError(f"{loaded.where('model', 'cycles')}: model.cycles: {exc.message}") \
                from None
        region = {"kind": "cycles", "cycles": stage.cycles}
    elif stage.region == "stable":
        mask, region = _stable_mask(loaded, stage, t, y_n, spec.dt)
    fs = stage.fit
    if norm is not None:
        v_sig = Signal("V", "normalized voltage")
        d_sig = Signal("y", "normalized displacement")
    else:
        v_sig, d_sig = plant.inputs[0], plant.outputs[0]
    # DIHC (DEA Fig. 7): the inverse model maps displacement to voltage, so fit y_n -> V_n
    uin, uout = (y_n, u_n) if fs.direction == "inverse" else (u_n, y_n)
    sin, sout = (d_sig, v_sig) if fs.direction == "inverse" else (v_sig, d_sig)
    # a contiguous window after a transition (or the stage's warm-up) is fitted with what
    # comes before it as warm-up: the model runs over it, nothing there is fitted or scored
    win = _fit_window(loaded, stage, t, mask)
    if win.warmup:
        region["warmup_samples"] = win.warmup
        region.pop("note", None)
    region["scored"] = {"first": win.first, "last": win.last, "n": win.n,
                        "t_first_s": float(t[win.first]), "t_last_s": float(t[win.last]),
                        "warmup_s": float(stage.warmup), "initial_state": stage.initial_state}
    mask = win.fitted
    region["samples_used"] = win.n
    try:
        result = fit(
            fs.kind, uin[win.selection], uout[win.selection], thresholds=fs.thresholds,
            n_operators=fs.n_operators, method=fs.method, constraint=fs.constraint,
            dt=spec.dt, seed=seed, n_starts=fs.n_starts, max_iter=fs.max_iter, input=sin,
            output=sout, direction=fs.direction, warmup=win.warmup,
            initial_state=stage.initial_state, options=fs.options or None,
        )
    except HystctlError as exc:
        msg = exc.message
        key = ("initial_state" if msg.startswith(("warmup/initial_state", "initial_state"))
               else "warmup" if msg.startswith("warmup:") else "fit")
        raise SpecError(f"{loaded.where('model', key)}: model.{key}: {exc.message}") from None
    table = {"t": t, "u": u, "y": y}
    if norm is not None:  # a plant in its own units (a replay) has no normalized columns
        table.update(u_n=u_n, y_n=y_n)
    table["used"] = mask
    return result, table, region


def _write_identification(out: Path, result, table, region) -> None:
    """``model.yaml``, ``fit.json`` and ``data.csv`` of an identification, all three or none.

    Each goes to a temporary file of its own beside its destination
    (:func:`hystctl.safeio.atomic_open`); only when all three are written are they renamed into
    place, ``model.yaml`` last. A full disk or a read-only folder is one message and leaves no
    temporary file and no half result (an old result stays as it was).
    """

    with io_errors(out, "create the folder"):
        out.mkdir(parents=True, exist_ok=True)
    cols = [c for c in _IDENTIFY_COLUMNS if c in table]  # no u_n, y_n in a plant's own units
    block = np.column_stack([np.asarray(table[c], dtype=float) for c in cols])
    data = (",".join(cols) + "\n").encode() + format_block(block)
    fit = {**result.to_dict(), "region": region}
    texts = {"data.csv": data, "fit.json": json_text(fit),
             "model.yaml": model_text(result.model_, fit=fit)}
    with deferred():  # model.yaml renamed last; a stop request waits for all three
        atomic_write_all(out, {name: texts[name] for name in IDENTIFY_FILES})


def identify_excitation(loaded, *, plant=None, out: Path | None = None):
    """The ``identify`` stage (:data:`IDENTIFY`): excite the plant, fit, and
    write :data:`IDENTIFY_FILES` to ``out`` (all or none) when given."""
    result, table, region = _identify(loaded, plant)
    if out is not None:
        _write_identification(Path(out), result, table, region)
    return result


def _fit_window(loaded, stage, t, region):
    """The identification's fit window (:func:`hystctl.identify.window.fit_window`) after the
    stage's ``warmup`` seconds (the first sample at or after ``t[0] + warmup``, as ``hystctl
    identify --warmup``)."""

    warm = int(np.searchsorted(t, t[0] + stage.warmup, side="left")) if stage.warmup else 0
    try:
        return fit_window(region, warmup=warm, lsq=stage.fit.method == "lsq")
    except HystctlError as exc:
        raise SpecError(f"{loaded.where('model', 'warmup')}: model.warmup: {stage.warmup:g} s: "
                        f"{exc.message.removeprefix('warmup: ')}") from None


def _stable_mask(loaded, stage, t, y, dt):
    """The samples of the stable region of a repeated excitation (DEA Sec. II.C, Fig. 5B).

    Returns the mask and a description for ``fit.json``: the repetition period, the drift of
    every repetition against the one before (:func:`hystctl.metrics.tracking.stable_region`), the
    first
    stable repetition and the time window used.
    """

    period_s = stage.excitation.period_s
    where = loaded.where("model", "region")
    if period_s is None:
        raise SpecError(f"{where}: model.region: stable needs a repeating excitation (a "
                        f"staircase with repeats, a sine); {stage.excitation.kind} does not repeat")
    period = int(round(period_s / dt))
    sr = stable_region(y, period, drift_tol=stage.drift_tol)
    if sr["repetitions"] < 2:
        raise SpecError(f"{where}: model.region: stable needs at least two repetitions of the "
                        f"excitation to compare (got {sr['repetitions']}); add repeats: 3")
    if sr["first_stable"] is None:
        drifts = ", ".join(f"{d:.2e}" for d in sr["drift"][1:])
        raise SpecError(f"{where}: model.region: the response still drifts at the last "
                        f"repetition (drifts {drifts} of the range; tolerance "
                        f"{stage.drift_tol:g}); add repeats or raise drift_tol")
    start = sr["first_stable"] * period
    stop = sr["repetitions"] * period
    mask = np.zeros(t.size, dtype=bool)
    mask[start:stop] = True
    return mask, {
        "kind": "stable",
        "period_s": float(period_s),
        "repetitions": sr["repetitions"],
        "first_stable": sr["first_stable"],
        "drift": [None if not np.isfinite(d) else float(d) for d in sr["drift"]],
        "rms_change": [None if not np.isfinite(d) else float(d) for d in sr["rms_change"]],
        "drift_tol": float(stage.drift_tol),
        "t_start_s": float(t[start]),
        "t_end_s": float(t[stop - 1] + dt),
        "note": "fitted on the stable samples alone, the model's operators starting from zero "
                "at the first of them (the identification method takes no warm-up)",
    }


def check_identified(loaded, model) -> None:
    """The spec checks an identified model can only get after identification (exit 2): it
    serves every run's reference whose controller uses a model
    (:func:`hystctl.spec.builders.check_model_for_reference`, or the controller's own
    ``check_model``)."""
    for run in loaded.runs:
        s = run.spec
        if s.reference is None:
            continue
        cls = builders.controller_class(s.controller, search=run.folder)
        if not builders.uses_model(cls):
            continue
        own_check = getattr(cls, "check_model", None)
        if own_check is not None and own_check(model, where=loaded.where("model")):
            continue
        plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
        if plant.normalization is None:
            continue
        r = builders.build_signals(run, plant).r
        builders.check_model_for_reference(model, plant, plant.normalization.y_to_n(r),
                                           builders.plant_limits(plant),
                                           where=loaded.where("model"), run_id=run.run_id)


class IdentifyStage(ModelStage):
    """``model: {kind: identify, excitation: ..., fit: ...}`` (module docstring) as a
    :class:`hystctl.stages.base.ModelStage`: its registry entry is :data:`IDENTIFY`."""

    kind = "identify"
    spec = IdentifyStageSpec
    files = IDENTIFY_FILES

    def signals(self, stage):
        return [(("model", "excitation"), stage.excitation)]

    def finite_fields(self, stage):
        return [(("model", "duration"), stage.duration),
                (("model", "drift_tol"), stage.drift_tol)]

    def size(self, loaded, stage, overrides) -> float:
        return size_identification(loaded, stage, overrides)

    def check(self, loaded, stage, plant=None) -> None:
        check_excitation(loaded, stage, plant)

    def run(self, loaded, *, plant=None, out=None):
        return identify_excitation(loaded, plant=plant, out=out)

    def check_result(self, loaded, model) -> None:
        check_identified(loaded, model)


#: the ``identify`` stage (registry entry)
IDENTIFY = IdentifyStage()
