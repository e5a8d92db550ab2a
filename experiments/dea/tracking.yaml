# DEA paper, Table II and Figs. 10, 12: sinusoidal tracking at 0.1, 0.2, ..., 1.0 Hz without
# compensation, with the DIHC feedforward, and with DIHC + PI (two-level, Fig. 11).
# The controllers' MPIM is identified from the twin's own 0.1 Hz staircase (eq. 1) first;
# the twin's parameters are never given to the controllers.
experiment: dea-tracking
description: Table II / Figs. 10, 12 - none vs DIHC vs DIHC+PI, 0.1-1.0 Hz
plant: {kind: dea_twin}          # the calibrated twin's defaults (docs/twin.md)
seed: 2024
dt: 0.001                         # 1 ms, as the paper's dSPACE loop
model:                             # identified on the stable region, as identify.yaml
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: feedforward}
reference:                         # normalized displacement, 0.1-0.9 of the range
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 0.1
  phase: -1.5707963267948966       # start at the minimum
preroll: {ramp: 2.0, hold: 30.0}   # the twin brought to r(0) and settled first: no step
duration: 60.0                     # 12 creep time constants: periodic steady state reached
score: {cycles: last}              # the last cycle, checked to be in steady state
sweep:
  controller:
    # "without controller": the paper does not define it; u = 3 r_n kV (no 0.5 kV bias) is
    # the reading that gives the paper's ~27 % (see hystctl.controllers.OPEN_LOOP_MAPS)
    - {kind: none, name: none, map: no_bias}
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}    # DIHC + PI 0.4 + 4/s (eq. 8)
  reference.frequency: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
