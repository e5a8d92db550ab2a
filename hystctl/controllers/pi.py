"""Kind ``pi``: the DEA paper's PI feedback ``0.4 + 4/s`` (eq. 8) alone."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from hystctl.controllers.params import param, spec_model
from hystctl.controllers.two_level import TwoLevel
from hystctl.errors import InputError

__all__ = ["PIController", "PIGains", "PISpec", "check_gains"]


@dataclass
class PIGains:
    """The gains of the PI feedback ``kp + ki/s`` (DEA eq. 8: 0.4 + 4/s), declared once for
    the kinds that feed back (``pi``, ``combined``)."""

    kp: float = param(0.4, ge=0, description="proportional gain (normalized voltage per "
                      "normalized error)")
    ki: float = param(4.0, ge=0, description="integral gain [1/s]")


@dataclass
class PIController(PIGains, TwoLevel):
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

    def _setup(self) -> None:
        check_gains(self)
        self.use_pi = True

    def _params(self) -> dict[str, Any]:
        return {"kp": self.kp, "ki": self.ki}


PIController.Spec = PISpec = spec_model(PIController, "PISpec")


def check_gains(c: TwoLevel) -> None:
    """Refuse negative PI gains (the loop would feed back positively)."""
    if c.kp < 0 or c.ki < 0:
        raise InputError(f"{c.kind}: PI gains must be >= 0, got kp={c.kp}, ki={c.ki}")
