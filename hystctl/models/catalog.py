"""The model kinds: every hysteresis model family, listed once, with its fitter."""

from __future__ import annotations

from hystctl.registry import Registry

__all__ = ["MODELS", "ModelRegistry"]


class ModelRegistry(Registry):
    """The model kinds; a kind may name its fitter (``fit="module:function"``), which
    ``hystctl identify`` and :func:`hystctl.identify.fit` call (tag ``"fit"``)."""

    def __init__(self, part: str, base: str) -> None:
        super().__init__(part, base)
        self._fitters: dict[str, str] = {}

    def add(self, kind: str, target: str, summary: str = "", *tags: str,
            fit: str | None = None) -> None:
        """Register ``kind``; ``fit`` names its fitter (takes :func:`hystctl.identify.fit`'s
        keywords it names, and the family's own options)."""
        super().add(kind, target, summary, *tags, *(("fit",) if fit and "fit" not in tags
                                                    else ()))
        if fit:
            self._fitters[kind] = fit

    def remove(self, kind: str) -> None:
        """Forget ``kind`` (a family registered for a while, as a test's)."""
        self._entries.pop(kind, None)
        self._fitters.pop(kind, None)

    def fitter_target(self, kind: str) -> str | None:
        """``"module:function"`` of the kind's own fitter, or None (the PI kinds: fit's own)."""
        return self._fitters.get(kind)


#: hysteresis models (model files; ``fit``: ``hystctl identify`` can identify the kind;
#: ``load``: the model also takes a load input F, ``identify``/``predict --load COLUMN``)
MODELS = ModelRegistry("model", "hystctl.models.base:HysteresisModel")
MODELS.add("pi", "hystctl.models.pi:PIModel", "classical Prandtl-Ishlinskii (piezo eq. 5)", "fit")
MODELS.add("mpim", "hystctl.models.mpim:MPIM", "modified PI: cubic + one-sided plays (DEA eq. 4)",
           "fit")
MODELS.add("rdpi", "hystctl.models.rdpi:RDPIModel", "rate-dependent PI (piezo eq. 6)", "fit")
MODELS.add("gpi", "hystctl.models.gpi:GPIModel",
           "generalized (asymmetric) PI: symmetric plays + polynomial input term",
           fit="hystctl.identify.gpi:fit_gpi")
MODELS.add("preisach", "hystctl.models.preisach:PreisachModel",
           "discrete Preisach: relay hysterons on a triangular grid, NNLS weights",
           fit="hystctl.identify.preisach:fit_keywords")
MODELS.add("bouc_wen", "hystctl.models.bouc_wen:BoucWenModel",
           "Bouc-Wen, rate-independent normalized form (or the classical one)",
           fit="hystctl.identify.bouc_wen:fit_bouc_wen")
MODELS.add("bouc_wen_oscillator", "hystctl.models.bouc_wen_oscillator:BoucWenOscillator",
           "Bouc-Wen hysteresis inside a mass-spring-damper (benchmark or piezo form)",
           fit="hystctl.identify.bouc_wen_oscillator:fit_keywords")
MODELS.add("lugre", "hystctl.models.lugre:LuGreModel",
           "LuGre friction (Dahl with fs = fc, sigma1 = 0): displacement -> force, rate "
           "dependent", fit="hystctl.identify.lugre:fit_lugre")
MODELS.add("inverse", "hystctl.inverse.model:InverseModel",
           "the inverse of another model (numerical or analytic)")
MODELS.add("coupling", "hystctl.models.network:CouplingNetwork",
           "voltage/load coupling network lambda(u, F) (piezo eq. 8)", "load")
MODELS.add("crpi", "hystctl.models.crpi:CRPIModel",
           "cross-coupling rate-dependent PI: H1[u] + H2[F] + lambda (piezo eq. 9)", "load")
MODELS.add("hammerstein", "hystctl.models.hammerstein:HammersteinModel",
           "a hysteresis model followed by linear dynamics (identify --dynamics)")
