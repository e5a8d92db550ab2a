"""Helpers of the hostile-input tests (tests/system/test_hostile_input_loses_nothing.py,
test_hostile_input_bounded.py, test_hostile_input_refused_with_one_message.py): the specs and
the user's code they run, the one-message check, a port nothing listens on.

Plain functions and constants; each test module defines its own fixtures from them (and from
:mod:`support.faults`: ``cli``, ``write``, ``deadline``, ``can_mount``).
"""

from __future__ import annotations

import socket
import textwrap

#: a feedforward run of 2 s at 1 ms with Table I's model, inline
SMALL = """\
experiment: small
plant: {kind: dea_twin}
seed: 7
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""

#: a user's controller (docs/parts.md) that misbehaves after ``at`` samples
USER_CONTROLLER = textwrap.dedent('''
    import sys
    from dataclasses import dataclass

    import numpy as np
    from hystctl.controllers import Controller


    @dataclass
    class Bad(Controller):
        mode: str = "nan"
        at: int = 100

        def initial_state(self):
            return np.zeros(1)  # samples stepped

        def step(self, r, y, state):
            k = state[0] + 1
            if k > self.at:
                if self.mode == "nan":
                    return float("nan"), np.array([k])
                if self.mode == "inf":
                    return float("-inf"), np.array([k])
                if self.mode == "exit":
                    sys.exit(0)
            return 1.0, np.array([k])
''')

USER_SPEC = """\
experiment: user
plant: {kind: dea_twin}
seed: 7
dt: 0.001
controller: {kind: python, target: "userctl:Bad", params: {mode: MODE}}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""


def single_threaded(monkeypatch) -> None:
    """One BLAS/OpenMP thread in the processes a test starts."""
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")


def one_message(res, *needles: str) -> str:
    """Exit code 2, one ``error:`` line, no traceback, every needle in it."""
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    lines = [line for line in res.output.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1, res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def closed_port() -> int:
    """A free port on 127.0.0.1 that nothing listens on."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return port
