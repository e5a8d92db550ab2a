"""What a spec may ask of a real device: checked before anything runs.

:func:`check_rig_run` is part of the spec's checks (:func:`hystctl.spec.checks.check_spec`)
for every run whose plant declares ``hardware = True``; :func:`check_rig_spec` runs it over a
whole spec (:func:`hystctl.rig.session.run_rig_spec`, ``hystctl validate``). It knows the
rig plant (:class:`hystctl.plants.rig.RigPlant`), not the rig's link or loop, so it sits with
the spec's other checks, below the engine and the rig. The rig's own parameters (every input's
range, slew rate and safe value, every output's range) are checked when the plant is built;
here, what the rest of the spec asks of it.
"""

from __future__ import annotations

from hystctl.errors import HystctlError, SpecError
from hystctl.plants.rig import RigPlant
from hystctl.spec import builders
from hystctl.stages import STAGES

__all__ = ["check_rig_spec", "check_rig_run"]


def check_rig_spec(loaded, plant=None) -> None:
    """:func:`check_rig_run` of every run of ``loaded`` whose plant is a real device
    (``plant``: the spec's plant, when already built).

    Raises
    ------
    SpecError
        The first thing a rig cannot do, ``file:line: field: message``.
    """
    for run in loaded.runs:
        try:
            cls = builders.plant_class(run.spec.plant, search=run.folder)
        except HystctlError:
            continue  # the spec's own checks report it
        if not getattr(cls, "hardware", False):
            continue
        p = plant if plant is not None else builders.build_plant(
            run.spec.plant, where=loaded.where("plant"), search=loaded.path.resolve().parent)
        check_rig_run(loaded, run, p)


def check_rig_run(loaded, run, plant) -> None:
    """Refuse what a real rig cannot do (each one ``file:line: field: message``, exit 2).

    * a hardware plant that is not a :class:`~hystctl.plants.rig.RigPlant`: hystctl drives
      devices only through the rig protocol;
    * an identification stage (it excites the plant in a simulation);
    * several samples per frame (``batch``) with a controller: a closed loop needs every
      measurement before its next command.
    """
    doc = loaded.doc
    s = run.spec
    if not isinstance(plant, RigPlant):
        raise SpecError(f"{doc.where(('plant', 'kind'))}: plant: {type(plant).__name__} declares "
                        "hardware = True but is not a hystctl.plants.rig.RigPlant: hystctl drives "
                        "real devices through the rig protocol (docs/rig_protocol.md); derive "
                        "from RigPlant or use kind: rig")
    if s.model is not None and s.model.kind in STAGES:
        raise SpecError(f"{doc.where(('model', 'kind'))}: model.kind: {s.model.kind} excites a "
                        "simulated plant; on a real rig record a drive: run and identify its "
                        "data (hystctl identify --data RUN/data.csv), then give model: {kind: "
                        "file}")
    if s.controller is not None:
        cls = builders.controller_class(s.controller, search=run.folder)
        if getattr(cls, "learns", False) and getattr(s.controller, "iterations", 0):
            raise SpecError(
                f"{doc.where(('controller', 'iterations'))}: controller.iterations: "
                f"{s.controller.iterations}: {s.controller.kind} learns its table by iterating "
                "on a simulated plant; on a real rig it replays a table: learn it on the "
                "rig's twin (this spec with the twin as plant:), then give table: "
                "RUN/ilc_table.csv and iterations: 0 here")
    if plant.params.mode == "device":
        _check_device_mode(doc, s)
    if s.controller is not None and plant.params.batch > 1:
        raise SpecError(f"{doc.where(('plant', 'params', 'batch'))}: plant.params.batch: "
                        f"{plant.params.batch} samples per frame need an open-loop drive: a "
                        "controller needs every measurement before its next command (batch: 1)")


def _check_device_mode(doc, s) -> None:
    """``mode: device``: the device runs the controller on its own, from the references
    alone (docs/rig_protocol.md, device-side control)."""
    if s.controller is None:
        raise SpecError(f"{doc.where(('plant', 'params', 'mode'))}: plant.params.mode: device "
                        "runs the spec's controller on the device; an open-loop drive: runs "
                        "paced (mode: paced)")
    if s.preroll is not None:
        raise SpecError(f"{doc.where(('preroll',))}: preroll: a device-mode run streams one "
                        "reference; put the approach into the reference or run the pre-roll "
                        "paced (mode: paced)")
    if s.inputs:
        raise SpecError(f"{doc.where(('inputs',))}: inputs: a device in device-side control "
                        "holds the inputs its controller does not command at their safe "
                        "values; signals of them need mode: paced")
