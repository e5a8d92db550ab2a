"""Kind ``combined``: the DEA paper's two-level controller, DIHC + PI (Fig. 11)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

from hystctl.controllers.feedforward import Feedforward
from hystctl.controllers.pi import _check_gains

__all__ = ["Combined"]


class CombinedSpec(BaseModel):
    """Spec of ``controller: {kind: combined}``: DIHC feedforward + PI feedback (DEA Fig. 11)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["combined"]
    name: str | None = None
    kp: float = Field(default=0.4, ge=0)
    ki: float = Field(default=4.0, ge=0)


@dataclass
class Combined(Feedforward):
    """``u = DIHC(r) + PI(r - y)`` (DEA Fig. 11), in normalized units, clipped to the limits.

    The feedforward is :class:`~hystctl.controllers.feedforward.Feedforward`, the feedback is
    the PI of :class:`~hystctl.controllers.pi.PIController` (``0.4 + 4/s``, backward-Euler
    integral, conditional integration against windup: the saturation test uses the *total*
    command, feedforward included).

    Parameters
    ----------
    model : MPIM or PIModel
        The identified hysteresis model (normalized units).
    kp, ki : float
        PI gains (normalized voltage per normalized error; ``ki`` in 1/s).
    """

    kind: ClassVar[str] = "combined"
    Spec: ClassVar = CombinedSpec

    kp: float = 0.4
    ki: float = 4.0

    def _setup(self) -> None:
        super()._setup()
        _check_gains(self)
        self.use_pi = True

    def _params(self) -> dict[str, Any]:
        d = super()._params()
        d.update(kp=self.kp, ki=self.ki)
        return d
