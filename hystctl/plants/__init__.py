"""Plants: simulated (and real) actuators, named inputs and outputs, compiled steps.

=======================  ============================================================
:class:`Plant`           base: named ``inputs``/``outputs``, ``initial_state``,
                         ``output``/``update`` (Python), ``compiled(dt)``, ``respond``
:class:`DEATwin`         the DEA paper's conical DEA (MPIM-inverse hysteresis, creep,
                         mode, sensor noise, amplifier saturation)
:class:`HysteresisTwin`  one rate-independent model as the physics (gpi, preisach,
                         bouc_wen, pi), one-sample delay, sensor noise
=======================  ============================================================

The kinds are registered once, in :data:`hystctl.registry.PLANTS`.
"""

from hystctl.noise import sensor_noise
from hystctl.plants.base import Plant, check_dt
from hystctl.plants.dea_twin import DEATwin
from hystctl.plants.hysteresis_twin import HysteresisTwin
from hystctl.registry import PLANTS

__all__ = ["Plant", "DEATwin", "HysteresisTwin", "make_plant", "sensor_noise", "check_dt"]


def make_plant(kind: str, **params) -> Plant:
    """Build a plant from its ``kind`` (:data:`hystctl.registry.PLANTS`) and parameters."""
    return PLANTS.cls(kind)(**params)
