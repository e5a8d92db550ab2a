"""Plants: simulated actuators driven by :mod:`hystctl.loop`.

=======================  ============================================================
:class:`Plant`           base: ``limits`` (kV), ``normalization``, ``respond(u, dt)``
:class:`DEATwin`         the DEA paper's conical DEA (MPIM-inverse hysteresis, creep,
                         mode, sensor noise, amplifier saturation)
:class:`Normalization`   kV/mm <-> the paper's normalized units
=======================  ============================================================
"""

from hystctl.errors import InputError
from hystctl.plants.base import Normalization, Plant, sensor_noise
from hystctl.plants.dea_twin import DEATwin

__all__ = ["Plant", "DEATwin", "Normalization", "PLANT_KINDS", "make_plant", "sensor_noise"]

#: registry: a spec's plant ``kind`` -> class
PLANT_KINDS: dict[str, type[Plant]] = {"dea_twin": DEATwin}


def make_plant(kind: str, **params) -> Plant:
    """Build a plant from its ``kind`` and parameters; unknown kinds list the valid ones."""
    if kind not in PLANT_KINDS:
        raise InputError(
            f"plant.kind: unknown plant {kind!r}; valid kinds: {', '.join(sorted(PLANT_KINDS))}"
        )
    return PLANT_KINDS[kind](**params)
