"""Kind ``pi``: the DEA paper's PI feedback ``0.4 + 4/s`` (eq. 8) alone."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

from hystctl.controllers.two_level import TwoLevel
from hystctl.errors import InputError

__all__ = ["PIController"]


class PISpec(BaseModel):
    """Spec of ``controller: {kind: pi}``: PI feedback ``kp + ki/s`` (DEA eq. 8: 0.4 + 4/s)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["pi"]
    name: str | None = None
    kp: float = Field(default=0.4, ge=0)
    ki: float = Field(default=4.0, ge=0)


@dataclass
class PIController(TwoLevel):
    """PI feedback ``C(s) = kp + ki/s`` (DEA eq. 8: ``kp = 0.4``, ``ki = 4 1/s``).

    Units: normalized error ``e_n = r_n - y_n`` -> normalized voltage ``V_n``, the reading
    in which the paper's MPIM (Table I) is given; ``u = u_zero + u_span V_n`` kV.
    Discretized at ``Ts = dt`` with a backward-Euler integrator, ``I(k) = I(k-1) + ki Ts
    e_n(k)``; windup at the actuator limits is prevented by conditional integration (see
    :mod:`hystctl.controllers.base`). The integral starts at 0, so the first command is
    ``u_zero + u_span kp e_n(0)``.

    Parameters
    ----------
    kp : float
        Proportional gain (normalized voltage per normalized error).
    ki : float
        Integral gain in 1/s.
    """

    kind: ClassVar[str] = "pi"
    Spec: ClassVar = PISpec

    kp: float = 0.4
    ki: float = 4.0

    def _setup(self) -> None:
        _check_gains(self)
        self.use_pi = True

    def _params(self) -> dict[str, Any]:
        return {"kp": self.kp, "ki": self.ki}


def _check_gains(c: TwoLevel) -> None:
    if c.kp < 0 or c.ki < 0:
        raise InputError(f"{c.kind}: PI gains must be >= 0, got kp={c.kp}, ki={c.ki}")
