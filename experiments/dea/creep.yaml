# DEA paper, Fig. 13: creep at 1 Hz from rest. DIHC alone cannot remove the slow drift of the
# response (the twin's creep, time constant ~20 s); DIHC + PI removes it. 60 cycles (60 s)
# show the drift settle.
experiment: dea-creep
description: Fig. 13 - DIHC vs DIHC+PI at 1 Hz from rest, 60 s
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
controller: {kind: feedforward}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 1.0
  phase: -1.5707963267948966
cycles: 60
score: {cycles: last}
sweep:
  controller:
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
