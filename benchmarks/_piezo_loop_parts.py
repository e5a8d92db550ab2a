"""Stand-in parts for ``breakdown_piezo_loop.py``'s breakdown of the piezo loop (not parts of
hystctl).

Each runs in the same generated loop (:func:`hystctl.loop.compiled.loop_for`) as the real pair
(the piezo twin's :func:`~hystctl.plants.piezo_twin.piezo_output` /
:func:`~hystctl.plants.piezo_twin.piezo_update` and the ``crpi_split`` compensator's
:func:`~hystctl.controllers.crpi_ff.crpi_ff_step`), with the same parameters, so that the
difference of two loops' times is the cost of what was swapped:

* :func:`replay_step`: a controller that commands ``ref[k, 0]``, ``ref[k, 1]`` (handed the
  inputs a real run applied: the twin sees the same inputs, bands and branches);
* :func:`plain_output`: the twin's output without the noise (no noise read);
* :func:`linear_update`: the twin's update without its two Preisach stages (limits,
  amplifier, ``q = d v (1 - c_uF P) - P / k``, creep + mode);
* :func:`voltage_stage_update`, :func:`load_stage_update`: the twin's update with one of its
  Preisach stages (the other's linear part only): in the loop, the two stages' costs are not
  additive (one stage alone costs less than its share of the two);
* :func:`no_update`: the inputs kept, nothing else.

They live in a module of their own because the generated loop imports its parts by name.
"""

from __future__ import annotations

from numba import njit

from hystctl.models.preisach_banded import AUX, banded_step_at

__all__ = ["replay_step", "plain_output", "linear_update", "no_update", "voltage_stage_update",
           "load_stage_update"]


@njit(inline="always", cache=True)
def replay_step(ref, k, y, state, params, out):
    """Command the recorded inputs ``ref[k, :2]`` (``u`` [V], ``F`` [N])."""
    out[0] = ref[k, 0]
    out[1] = ref[k, 1]


@njit(inline="always", cache=True)
def plain_output(state, params, noise, k, y):
    """The twin's state read as its outputs, without the noise."""
    y[0] = state[2] + state[3] + state[4]
    y[1] = state[1]


@njit(inline="always", cache=True)
def linear_update(u, state, params):
    """:func:`~hystctl.plants.piezo_twin.piezo_update` without its Preisach stages."""
    uc = min(max(u[0], params[21]), params[22])
    pc = min(max(u[1], params[23]), params[24])
    a = params[1]
    v = a * state[0] + (1.0 - a) * uc
    q = params[2] * v * (1.0 - params[17] * pc) - params[3] * pc
    ad = params[18]
    bd = params[19]
    x0 = state[2]
    x1 = state[3]
    x2 = state[4]
    state[2] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * q
    state[3] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * q
    state[4] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * q
    state[0] = v
    state[1] = pc


@njit(inline="always", cache=True)
def no_update(u, state, params):
    """Keep the applied inputs, nothing else."""
    state[0] = u[0]
    state[1] = u[1]


@njit(inline="always", cache=True)
def _update_with(u, state, params, voltage_stage, load_stage):
    """:func:`~hystctl.plants.piezo_twin.piezo_update` with either Preisach stage kept or
    replaced by its linear part (``x_v = d v``; ``x_F = -d_F P``)."""
    uc = min(max(u[0], params[21]), params[22])
    pc = min(max(u[1], params[23]), params[24])
    a = params[1]
    v = a * state[0] + (1.0 - a) * uc
    oa = params[31]
    hf = pc
    if load_stage:
        hf = banded_step_at(pc, params[11], params[12], 1.0, params[14], 0.0, state, params[16],
                            state, oa + AUX, params[30], params[13]) - params[15]
    xv = params[2] * v
    if voltage_stage:
        xv += banded_step_at(v, params[5], params[6], 1.0, params[8], 0.0, state, params[10],
                             state, oa, params[29], params[7]) - params[9]
    q = xv * (1.0 - params[17] * pc) - params[3] * ((1.0 - params[4]) * pc + params[4] * hf)
    ad = params[18]
    bd = params[19]
    x0 = state[2]
    x1 = state[3]
    x2 = state[4]
    state[2] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * q
    state[3] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * q
    state[4] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * q
    state[0] = v
    state[1] = pc


@njit(inline="always", cache=True)
def voltage_stage_update(u, state, params):
    """The twin's update with its voltage Preisach stage, the load's linear part only."""
    _update_with(u, state, params, True, False)


@njit(inline="always", cache=True)
def load_stage_update(u, state, params):
    """The twin's update with its load Preisach stage, the voltage's linear part only."""
    _update_with(u, state, params, False, True)
