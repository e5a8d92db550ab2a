"""Plants: simulated (and real) actuators, named inputs and outputs, compiled steps.

=======================  ============================================================
:class:`Plant`           base: named ``inputs``/``outputs``, ``initial_state``,
                         ``output``/``update`` (Python), ``compiled(dt)``, ``respond``
:class:`DEATwin`         the DEA paper's conical DEA (MPIM-inverse hysteresis, creep,
                         mode, sensor noise, amplifier saturation)
:class:`HysteresisTwin`  one rate-independent model as the physics (gpi, preisach,
                         bouc_wen, pi), one-sample delay, sensor noise
``replay``               a recorded run played back, open loop
                         (:mod:`hystctl.plants.replay`)
=======================  ============================================================

The kinds are registered once, in :data:`hystctl.plants.PLANTS`.
"""

from hystctl.noise import sensor_noise
from hystctl.plants.base import Plant, check_dt
from hystctl.plants.dea_twin import DEATwin
from hystctl.plants.hysteresis_twin import HysteresisTwin
from hystctl.registry import Registry

__all__ = ["PLANTS", "Plant", "DEATwin", "HysteresisTwin", "make_plant", "sensor_noise", "check_dt"]


def make_plant(kind: str, **params) -> Plant:
    """Build a plant from its ``kind`` (:data:`hystctl.plants.PLANTS`) and parameters."""
    return PLANTS.cls(kind)(**params)

#: simulated and real actuators
PLANTS = Registry("plant", "hystctl.plants.base:Plant", python=True)
PLANTS.add("dea_twin", "hystctl.plants.dea_twin:DEATwin",
           "simulated conical DEA of the DEA paper (MPIM-inverse hysteresis, creep, mode, noise)")
PLANTS.add("piezo_twin", "hystctl.plants.piezo_twin:PiezoTwin",
           "simulated piezo stack of the piezo paper: voltage u and load F (Bouc-Wen, mode, noise)")
PLANTS.add("hysteresis_twin", "hystctl.plants.hysteresis_twin:HysteresisTwin",
           "a rate-independent hysteresis model as the physics (gpi, preisach, bouc_wen, pi)")
PLANTS.add("oscillator_twin", "hystctl.plants.oscillator_twin:OscillatorTwin",
           "a Bouc-Wen oscillator (hysteresis inside a mass-spring-damper) as the physics")
PLANTS.add("replay", "hystctl.plants.replay:Replay",
           "a recorded run (input and output columns of a data file) played back, open loop")
PLANTS.add("rig", "hystctl.plants.rig:RigPlant",
           "a real rig streaming over a serial port or socket (docs/rig_protocol.md)",
           "hardware")
