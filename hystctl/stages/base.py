"""Model stages: a spec's ``model: {kind: ...}`` that makes the runs' model from the plant.

A spec's ``model:`` is a model file (``kind: file``), an inline model (a model kind), or a
*stage*: an open-loop experiment on the spec's plant, run before the runs, whose fitted model
the runs' controllers use (``hystctl identify SPEC`` runs it alone). Each stage kind is one
entry of :data:`hystctl.stages.STAGES` naming an instance of a :class:`ModelStage`
subclass; the spec checks, the sizing, the runner and ``identify SPEC`` ask the stage, never
its kind:

===================  ========================================================================
``identify``         the DEA paper's (Fig. 7): one excitation, one fit
                     (:data:`hystctl.stages.identify.IDENTIFY`; its spec
                     :class:`hystctl.stages.identify.IdentifyStageSpec`)
``identify_crpi``    the piezo paper's: PI, RDPI, H2, the coupling network, CRPI
                     (:data:`hystctl.stages.crpi.STAGE`)
===================  ========================================================================

A new stage is one module: a pydantic spec class with ``kind: Literal["..."]``, a
:class:`ModelStage` instance whose :attr:`~ModelStage.spec` is that class, and its registry
line. The spec's ``model:`` union is built from the registry
(:data:`hystctl.spec.schema.STAGE_SPECS`), so the stage is listed once.

This module is the interface only and imports nothing of hystctl: the stages' modules derive
from it, and the spec and the runner reach them through the registry.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["ModelStage"]


class ModelStage:
    """What a spec's checks and the runner need of a model stage (module docstring).

    Attributes
    ----------
    kind : str
        The ``model.kind`` it is registered under.
    spec : type
        Its pydantic spec class (``kind: Literal[kind]``), a member of the spec's ``model:``
        union.
    files : tuple of str
        The files :meth:`run` writes in its folder (``identify SPEC --out DIR`` checks them
        before anything runs; they are replaced only with ``--force``).
    """

    kind: str = ""
    spec: type | None = None
    files: tuple[str, ...] = ()

    def signals(self, stage) -> list[tuple[tuple, Any]]:
        """The stage's signals with their field paths (checked as the runs' signals are)."""
        return []

    def finite_fields(self, stage) -> list[tuple[tuple, Any]]:
        """Its numbers that must be finite, with their field paths (besides its signals')."""
        return []

    def size(self, loaded, stage, overrides) -> float:
        """Size the stage before anything is sampled (refusing past the limits with
        ``file:line``); the bytes it writes."""
        return 0.0

    def check(self, loaded, stage, plant=None) -> None:
        """The stage's checks before anything runs (``plant``: the spec's, when built)."""

    def run(self, loaded, *, plant=None, out: Path | None = None):
        """Run the stage on ``plant`` (default: the spec's); write :attr:`files` to ``out``
        (all or none) when given; return the :class:`hystctl.identify.result.FitResult` whose
        ``model_`` the runs use."""
        raise NotImplementedError

    def check_result(self, loaded, model) -> None:
        """Checks only the fitted model allows (after :meth:`run`, before the runs)."""
