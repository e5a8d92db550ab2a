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
spec is loaded, by :mod:`hystctl.spec.recordings`.

Before any of those (which sample the signals), a spec is sized from its numbers alone
(:func:`size_spec`, :mod:`hystctl.resources`): ``.inf`` or ``.nan`` where a finite number is
needed, a sweep that expands to more runs than the limit (refused from the lists' lengths,
before the product is built), runs beyond the samples per run, samples in all or bytes of
data.csv, an identification stage with too many operators or too large a regressor. The
limits are raised with environment variables (the message names the one to set), not from
the spec: a spec is a file a user may have been sent, and ``validate`` must be safe on it.
"""

from __future__ import annotations

from pathlib import Path

from hystctl.errors import HystctlError, SpecError
from hystctl.files.yamlio import load_yaml
from hystctl.registry import PYTHON_KIND
from hystctl.spec.checks import check_spec
from hystctl.spec.expand import expand_doc
from hystctl.spec.schema import LoadedSpec
from hystctl.spec.sizing import size_spec
from hystctl.spec.variations import prepare_variations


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
    first, runs = expand_doc(doc)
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
