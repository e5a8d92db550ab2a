"""Kind ``none``: the uncompensated baseline, a fixed linear map reference -> voltage."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from hystctl.controllers.params import param, spec_model
from hystctl.controllers.two_level import TwoLevel
from hystctl.errors import InputError

__all__ = ["OpenLoop", "OpenLoopSpec", "OPEN_LOOP_MAPS"]

#: the documented maps: name -> description
OPEN_LOOP_MAPS = {
    "normalized": "V_n = r_n, i.e. u = u_zero + u_span r_n (0.5 + 3 r_n kV)",
    "no_bias": "u = u_span r_n (3 r_n kV): the 0.5 kV bias dropped, clipped at 0.5 kV",
}


@dataclass
class OpenLoop(TwoLevel):
    """No compensation: the normalized reference applied as voltage through a linear map.

    The DEA paper does not define its "without controller" column (27–28 % e_rms). Two maps
    are offered:

    ``map="normalized"`` (default)
        ``V_n = r_n``: the reference, in the normalized units of Table I, applied directly as
        normalized voltage, ``u = 0.5 + 3 r_n`` kV. This is the natural open-loop baseline for
        a model identified in those units; on the twin it leaves the hysteresis, creep and
        the MPIM's nonlinearity uncompensated (about 9–10 % e_rms).
    ``map="no_bias"``
        ``u = 3 r_n`` kV: the same map without the 0.5 kV offset (clipped at 0.5 kV), the
        reading that lands near the paper's 27 % (about 28–30 % e_rms on the twin).

    Parameters
    ----------
    map : {"normalized", "no_bias"}
    """

    kind: ClassVar[str] = "none"

    map: Literal["normalized", "no_bias"] = param(
        "normalized", description="normalized: u = 0.5 + 3 r_n kV; no_bias: u = 3 r_n kV "
        "(hystctl.controllers.OPEN_LOOP_MAPS)")

    def _setup(self) -> None:
        if self.map not in OPEN_LOOP_MAPS:
            raise InputError(
                f"none.map: unknown map {self.map!r}; valid: {', '.join(OPEN_LOOP_MAPS)}"
            )
        nz = self.normalization
        self.lin_gain = 1.0
        self.lin_offset = 0.0 if self.map == "normalized" else -nz.u_zero / nz.u_span
        self.use_pi = False

    def _params(self) -> dict[str, Any]:
        return {"map": self.map, "description": OPEN_LOOP_MAPS[self.map]}


OpenLoop.Spec = OpenLoopSpec = spec_model(OpenLoop, "OpenLoopSpec")
