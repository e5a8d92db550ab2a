"""Plants: simulated (and real) actuators, named inputs and outputs, compiled steps.

=======================  ============================================================
:class:`Plant`           base: named ``inputs``/``outputs``, ``initial_state``,
                         ``output``/``update`` (Python), ``compiled(dt)``, ``respond``
:class:`DEATwin`         the DEA paper's conical DEA (MPIM-inverse hysteresis, creep,
                         mode, sensor noise, amplifier saturation)
``replay``               a recorded run played back, open loop
                         (:mod:`hystctl.plants.replay`)
=======================  ============================================================

The kinds are registered once, in :data:`hystctl.registry.PLANTS`.
"""

from hystctl.noise import sensor_noise
from hystctl.plants.base import Plant, check_dt
from hystctl.plants.dea_twin import DEATwin
from hystctl.registry import PLANTS

__all__ = ["Plant", "DEATwin", "make_plant", "sensor_noise", "check_dt"]


def make_plant(kind: str, **params) -> Plant:
    """Build a plant from its ``kind`` (:data:`hystctl.registry.PLANTS`) and parameters."""
    return PLANTS.cls(kind)(**params)
