# DEA paper, Fig. 13: creep at 1 Hz from rest. DIHC alone cannot remove the slow drift of the
# response (the twin's creep, time constant 5 s: docs/twin.md); DIHC + PI removes it. 60
# cycles (60 s) show the drift settle. The twin is ramped to the reference's first value in
# 1 s without a hold (no step at t = 0, the creep still to come).
experiment: dea-creep
description: Fig. 13 - DIHC vs DIHC+PI at 1 Hz from rest, 60 s
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:                             # identified on the stable region, as identify.yaml
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: feedforward}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 1.0
  phase: -1.5707963267948966
preroll: {ramp: 1.0, hold: 0.0}
cycles: 60
score: {cycles: last}
sweep:
  controller:
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
