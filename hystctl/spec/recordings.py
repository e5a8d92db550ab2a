"""Measured data in a spec: recorded signals attached, replay plants driven by their recording.

:func:`resolve` is called by :mod:`hystctl.spec.load` for every run of a spec, right after the run's
fields are validated and before anything is built or run. It

1. refuses a controller (and a reference to track) in front of an *open-loop* plant, one that
   plays a fixed input back (:attr:`hystctl.plants.replay.Replay.open_loop`): its input is
   the recording's and cannot follow commands (``file:line: controller.kind: ...``);
2. requires a ``replay`` plant's drive and identification excitation to be the recording's
   own input, ``{kind: recorded}``: any other input would not be the one that produced the
   recorded output;
3. attaches every ``recorded`` signal's values (:class:`hystctl.signals.recorded.Recorded`):
   the replay plant's input column, or ``path:``/``column:`` of another file (from the spec's
   folder), after checking that the spec's ``dt`` is the recording's sample time;
4. checks the scoring: a recorded reference needs its ``period:`` (a tracking run is scored
   over cycles), and only a drive run that names a model is scored by the model's prediction
   (``score.warmup``, ``score.initial_state``), with a warm-up that leaves samples to score.

Every problem is one :class:`~hystctl.errors.SpecError` naming the spec's ``file:line`` and
the field; the files' own problems (a missing column, decimal commas read as points, a time
column that does not increase) keep their messages, prefixed with the field that names the
file.
"""

from __future__ import annotations

from pathlib import Path

from hystctl.errors import HystctlError, SpecError
from hystctl.plants import PLANTS
from hystctl.registry import PYTHON_KIND
from hystctl.spec import builders

__all__ = ["resolve", "signal_fields"]

#: relative difference between the spec's dt and a recording's sample time that is accepted
DT_TOL = 1e-6


def signal_fields(spec) -> list[tuple[tuple, object]]:
    """``(field path, signal)`` of every signal of a run's spec."""
    out = []
    for name in ("reference", "drive"):
        sig = getattr(spec, name)
        if sig is not None:
            out.append(((name,), sig))
    for name, sig in spec.inputs.items():
        out.append((("inputs", name), sig))
    stage = spec.model
    if stage is not None and getattr(stage, "kind", None) == "identify":
        out.append((("model", "excitation"), stage.excitation))
    return out


def _folder(doc) -> Path:
    """The spec's folder (relative paths are found from it); the working folder for a spec
    that is not a file."""
    src = Path(str(doc.source))
    return src.resolve().parent if src.is_file() else Path.cwd()


def _plant_class(spec):
    if spec.plant.kind == PYTHON_KIND or spec.plant.kind not in PLANTS:
        return None  # a user's class is checked when it is built (docs/parts.md)
    return PLANTS.cls(spec.plant.kind)


def resolve(spec, doc) -> None:
    """Check and attach the measured data of one run's validated spec (module docstring).

    Parameters
    ----------
    spec : hystctl.spec.schema.ExperimentSpec
        One run's spec (its recorded signals are attached in place).
    doc : hystctl.files.yamlio.YamlDoc
        The run's document, for ``file:line``.

    Raises
    ------
    SpecError
        The first problem, as ``file:line: field: message``.
    """
    cls = _plant_class(spec)
    _open_loop(spec, doc, cls)
    fields = signal_fields(spec)
    replay = getattr(cls, "kind", "") == "replay"
    if replay:
        _replay_inputs(spec, doc, fields)
    recorded = [(path, sig) for path, sig in fields if sig.kind == "recorded"]
    for path, sig in recorded:
        if path == ("reference",) and sig.period is None:
            raise SpecError(
                f"{doc.where(('reference', 'kind'))}: reference.period: a tracking run is "
                "scored over whole cycles of its reference (score.cycles); give the recorded "
                "reference's period: [s]")
    plant = None
    for path, sig in recorded:
        if sig.path is None:
            if not replay:
                raise SpecError(
                    f"{doc.where((*path, 'kind'))}: {'.'.join(path)}: a recorded signal without "
                    f"path: is the input of a replay plant, and plant {spec.plant.kind} is not "
                    "one; give path: FILE and column: NAME")
            if plant is None:
                plant = builders.build_plant(
                    spec.plant, where=doc.where(("plant",)), search=_folder(doc),
                    locate=lambda key: doc.where(("plant", "params", key)))
            _attach(spec, doc, path, sig, plant.recorded("u"), plant.dt, plant.recording.source,
                    what=f"the recording of plant replay ({plant.recording.source})")
        else:
            _attach_file(spec, doc, path, sig)
    _score(spec, doc)


def _open_loop(spec, doc, cls) -> None:
    if cls is None or not getattr(cls, "open_loop", False):
        return
    for name in ("controller", "reference"):
        if getattr(spec, name) is not None:
            raise SpecError(
                f"{doc.where((name, 'kind'))}: {name}: plant {spec.plant.kind} cannot follow "
                f"a controller: {cls.open_loop_reason}; remove controller: and reference:, and "
                "give drive: {kind: recorded}")


def _replay_inputs(spec, doc, fields) -> None:
    for path, sig in fields:
        if path[0] not in ("drive", "model"):
            continue
        what = "drive" if path[0] == "drive" else "excitation"
        if sig.kind != "recorded":
            raise SpecError(
                f"{doc.where((*path, 'kind'))}: {'.'.join(path)}: plant replay is driven by its "
                f"recorded input; give {'.'.join(path)}: {{kind: recorded}} (a {sig.kind} "
                f"{what} is not the input that produced the recorded output)")
        if sig.path is not None or sig.column is not None:
            key = "path" if sig.path is not None else "column"
            raise SpecError(
                f"{doc.where((*path, key))}: {'.'.join(path)}.{key}: plant replay is driven by "
                f"the input column of its own recording (plant.params.u); remove {key}:")


def _attach_file(spec, doc, path, sig) -> None:
    from hystctl.files.recording import read_recording, spec_terms

    file = Path(sig.path)
    if not file.is_absolute():
        file = _folder(doc) / file
    label = ".".join(path)
    try:
        rec = read_recording(file, {"v": sig.column}, time=sig.time,
                             sample_rate=sig.sample_rate,
                             labels={"v": f"{label}.column", "t": f"{label}.time"})
    except HystctlError as exc:
        raise SpecError(f"{doc.where((*path, 'path'))}: {label}.path: "
                        f"{spec_terms(exc.message)}") from None
    _attach(spec, doc, path, sig, rec.columns["v"], rec.dt, rec.source, what=str(file))


def _attach(spec, doc, path, sig, values, rec_dt, source, *, what: str) -> None:
    dt = spec.dt
    if rec_dt is not None and abs(dt - rec_dt) > DT_TOL * rec_dt:
        raise SpecError(
            f"{doc.where(('dt',))}: dt: {dt:g} s, but {what} is sampled every {rec_dt:.9g} s "
            f"({1.0 / rec_dt:.9g} Hz) and {'.'.join(path)} plays it sample for sample; set "
            f"dt: {rec_dt:.9g}")
    sig.attach(values, dt, source)


def _score(spec, doc) -> None:
    sc = spec.score
    asked = sc.warmup > 0 or sc.initial_state != "zero"
    if not asked:
        return
    key = "warmup" if sc.warmup > 0 else "initial_state"
    where = f"{doc.where(('score', key))}: score.{key}"
    if spec.drive is None:
        raise SpecError(
            f"{where}: a tracking run is scored over score.cycles; score.{key} is for an "
            "open-loop run (drive:) that names a model:, scored by the model's prediction")
    if spec.model is None:
        raise SpecError(
            f"{where}: this open-loop run names no model:; only a drive with a model is scored "
            "(by the model's prediction), and score.{key} says how".replace("{key}", key))
    if sc.warmup > 0 and sc.warmup >= spec.run_duration - 0.5 * spec.dt:
        raise SpecError(
            f"{where}: {sc.warmup:g} s is not shorter than the run ({spec.run_duration:g} s); "
            "nothing would be scored")
