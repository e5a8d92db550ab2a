"""Kind ``combined``: the DEA paper's two-level controller, DIHC + PI (Fig. 11)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from hystctl.controllers.feedforward import Feedforward
from hystctl.controllers.params import spec_model
from hystctl.controllers.pi import PIGains, check_gains

__all__ = ["Combined", "CombinedSpec"]


@dataclass
class Combined(PIGains, Feedforward):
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

    def _setup(self) -> None:
        super()._setup()
        check_gains(self)
        self.use_pi = True

    def _params(self) -> dict[str, Any]:
        d = super()._params()
        d.update(kp=self.kp, ki=self.ki)
        return d


Combined.Spec = CombinedSpec = spec_model(Combined, "CombinedSpec")
