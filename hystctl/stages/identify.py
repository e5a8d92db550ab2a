"""The ``identify`` model stage: the DEA paper's identification (Fig. 7) as a
:class:`hystctl.stages.base.ModelStage`.

``model: {kind: identify, excitation: ..., fit: ...}``
(:class:`hystctl.spec.schema.IdentifyStageSpec`)
drives the spec's plant open loop with one excitation and fits one model, in normalized units
where the plant has them (:func:`hystctl.engine.track.identify_excitation`); the spec checks its
excitation (:func:`hystctl.spec.checks.check_excitation`) and sizes it
(:func:`hystctl.spec.sizing.size_identification`) before anything runs.
"""

from __future__ import annotations

from hystctl.stages.base import ModelStage

__all__ = ["IdentifyStage", "IDENTIFY"]


class IdentifyStage(ModelStage):
    """``model: {kind: identify, excitation: ..., fit: ...}``: the DEA paper's identification
    (Fig. 7): the plant driven by one excitation, one model fitted (normalized units where the
    plant has them); its spec is :class:`hystctl.spec.schema.IdentifyStageSpec`, its run
    :func:`hystctl.engine.track.identify_excitation`."""

    kind = "identify"
    files = ("data.csv", "fit.json", "model.yaml")

    def signals(self, stage):
        return [(("model", "excitation"), stage.excitation)]

    def finite_fields(self, stage):
        return [(("model", "duration"), stage.duration),
                (("model", "drift_tol"), stage.drift_tol)]

    def size(self, loaded, stage, overrides) -> float:
        from hystctl.spec.sizing import size_identification

        return size_identification(loaded, stage, overrides)

    def check(self, loaded, stage, plant=None) -> None:
        from hystctl.spec.checks import check_excitation

        check_excitation(loaded, stage, plant)

    def run(self, loaded, *, plant=None, out=None):
        from hystctl.engine.track import identify_excitation

        return identify_excitation(loaded, plant=plant, out=out)

    def check_result(self, loaded, model) -> None:
        from hystctl.engine.track import check_identified

        check_identified(loaded, model)


#: the ``identify`` stage (registry entry)
IDENTIFY = IdentifyStage()
