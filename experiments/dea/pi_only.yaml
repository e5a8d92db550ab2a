# DEA paper, Fig. 14: PI feedback alone (0.4 + 4/s, eq. 8) against DIHC and DIHC + PI at
# 0.1 Hz: PI removes the creep drift but not the hysteresis.
experiment: dea-pi-only
description: Fig. 14 - PI alone vs DIHC vs DIHC+PI at 0.1 Hz
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:                             # identified on the stable region, as identify.yaml
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: pi, kp: 0.4, ki: 4.0}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 0.1
  phase: -1.5707963267948966
preroll: {ramp: 2.0, hold: 30.0}   # the twin brought to r(0) and settled first: no step
duration: 60.0                     # 12 creep time constants: periodic steady state reached
score: {cycles: last}              # the last cycle, checked to be in steady state
sweep:
  controller:
    - {kind: pi, kp: 0.4, ki: 4.0}
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
