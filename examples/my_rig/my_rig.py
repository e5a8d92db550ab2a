"""A user's own plant and controller (`kind: python`, docs/parts.md): a first-order stage, a PI.

``spec.yaml`` beside this file names them as ``my_rig:Stage`` and ``my_rig:PI``; hystctl
imports this module from the spec's folder. Both classes are plain Python: they run in
hystctl's Python loop (docs/parts.md, "Compiled steps").
"""

from dataclasses import dataclass

import numpy as np

from hystctl.controllers import Controller
from hystctl.models import Signal
from hystctl.plants import Plant


@dataclass
class Stage(Plant):
    """First-order stage driven by a voltage u and pushed back by a load F.

    ``y(k+1) = a y(k) + (1 - a) (gain u(k) - compliance F(k))`` with ``a = exp(-dt / tau)``:
    the exact discretization of ``tau dy/dt = gain u - compliance F - y`` under a
    zero-order hold.
    """

    inputs = (Signal("u", "V"), Signal("F", "N"))
    outputs = (Signal("y", "um"),)
    kind = "stage"

    gain: float = 2.0         # um / V
    compliance: float = 0.05  # um / N
    tau: float = 0.02         # s

    @property
    def input_limits(self):   # the admissible range of every input
        return {"u": (0.0, 10.0), "F": (-20.0, 20.0)}

    def initial_state(self):
        return np.zeros(1)

    def output(self, state, noise):          # y(k), shape (n_outputs,)
        return np.array([state[0]])

    def update(self, u, state, dt):          # state(k+1), a new array
        a = np.exp(-dt / self.tau)
        target = self.gain * u[0] - self.compliance * u[1]
        return np.array([a * state[0] + (1.0 - a) * target])


@dataclass
class PI(Controller):
    """A PI controller in physical units (V per um), integrator clipped with the command.

    ``i(k) = i(k-1) + ki dt e(k)``, ``u(k) = kp e(k) + i(k)``, ``e = r - y``. The integral is
    the controller's state: passed in and returned, never kept in the object, so a run
    continues from any state (chunk by chunk, after a pre-roll, on a rig).
    """

    kp: float = 0.5
    ki: float = 20.0

    def initial_state(self):                  # the integral, before the first sample
        return np.zeros(1)

    def step(self, r, y, state):              # floats here: one reference, one output
        e = r - y
        i = state[0] + self.ki * self.dt * e  # dt and limits are set by hystctl
        u = min(max(self.kp * e + i, self.limits[0]), self.limits[1])
        return u, np.array([i])               # the command and the next state (a new array)
