"""The model kinds: every hysteresis model family, listed once."""

from hystctl.registry import Registry

__all__ = ["MODELS"]

#: hysteresis models (model files; ``fit``: ``hystctl identify`` can identify the kind;
#: ``load``: the model also takes a load input F, ``identify``/``predict --load COLUMN``)
MODELS = Registry("model", "hystctl.models.base:HysteresisModel")
MODELS.add("pi", "hystctl.models.pi:PIModel", "classical Prandtl-Ishlinskii (piezo eq. 5)", "fit")
MODELS.add("mpim", "hystctl.models.mpim:MPIM", "modified PI: cubic + one-sided plays (DEA eq. 4)",
           "fit")
MODELS.add("rdpi", "hystctl.models.rdpi:RDPIModel", "rate-dependent PI (piezo eq. 6)", "fit")
MODELS.add("gpi", "hystctl.models.gpi:GPIModel",
           "generalized (asymmetric) PI: symmetric plays + polynomial input term", "fit")
MODELS.add("preisach", "hystctl.models.preisach:PreisachModel",
           "discrete Preisach: relay hysterons on a triangular grid, NNLS weights", "fit")
MODELS.add("bouc_wen", "hystctl.models.bouc_wen:BoucWenModel",
           "Bouc-Wen, rate-independent normalized form (or the classical one)", "fit")
MODELS.add("bouc_wen_oscillator", "hystctl.models.bouc_wen_oscillator:BoucWenOscillator",
           "Bouc-Wen hysteresis inside a mass-spring-damper (benchmark or piezo form)", "fit")
MODELS.add("lugre", "hystctl.models.lugre:LuGreModel",
           "LuGre friction (Dahl with fs = fc, sigma1 = 0): displacement -> force, rate "
           "dependent", "fit")
MODELS.add("inverse", "hystctl.inverse.model:InverseModel",
           "the inverse of another model (numerical or analytic)")
MODELS.add("coupling", "hystctl.models.network:CouplingNetwork",
           "voltage/load coupling network lambda(u, F) (piezo eq. 8)", "load")
MODELS.add("crpi", "hystctl.models.crpi:CRPIModel",
           "cross-coupling rate-dependent PI: H1[u] + H2[F] + lambda (piezo eq. 9)", "load")
MODELS.add("hammerstein", "hystctl.models.hammerstein:HammersteinModel",
           "a hysteresis model followed by linear dynamics (identify --dynamics)")
