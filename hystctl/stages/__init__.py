"""Model stages: a spec's ``model:`` fitted on the plant before the runs (:mod:`.base`)."""

from hystctl.registry import Registry

#: model stages: a spec's ``model:`` fitted on the plant before the runs
STAGES = Registry("model stage", "hystctl.stages.base:ModelStage")
STAGES.add("identify", "hystctl.stages.identify:IDENTIFY",
           "excite the plant, fit one model (DEA Fig. 7)")
STAGES.add("identify_crpi", "hystctl.stages.crpi:STAGE",
           "the piezo paper's PI, RDPI, H2, coupling network and CRPI (eq. 9)")
