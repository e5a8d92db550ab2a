# DEA paper, Fig. 14: PI feedback alone (0.4 + 4/s, eq. 8) against DIHC and DIHC + PI at
# 0.1 Hz: PI removes the creep drift but not the hysteresis.
experiment: dea-pi-only
description: Fig. 14 - PI alone vs DIHC vs DIHC+PI at 0.1 Hz
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
controller: {kind: pi, kp: 0.4, ki: 4.0}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 0.1
  phase: -1.5707963267948966
cycles: 5
score: {cycles: last}
sweep:
  controller:
    - {kind: pi, kp: 0.4, ki: 4.0}
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
