# DEA paper, eq. 8 and Fig. 14: the paper gives its PI as 0.4 + 4/s without the units of its
# input and output. Our reading is normalized error -> normalized voltage (gain factor 1);
# the other readings scale both gains by a factor (at y_range 5 mm and 0.5-3.5 kV): 1/3
# normalized error -> kV (or sensor V -> dSPACE V), 1/2 sensor V -> normalized voltage, 5/3
# mm -> kV, 10/3 mm -> dSPACE V (amplifier gain 2000). PI alone at 0.1 Hz under each reading:
# how much the "maximum tracking error more than 12 %" check of Fig. 14 depends on it.
experiment: dea-pi-units
description: Fig. 14 under each reading of the PI's units - PI alone, 0.1 Hz, gains x 1/3 .. 10/3
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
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
    - {kind: pi, name: pi-x0.333, kp: 0.13333333333333333, ki: 1.3333333333333333}
    - {kind: pi, name: pi-x0.5, kp: 0.2, ki: 2.0}
    - {kind: pi, name: pi-x1, kp: 0.4, ki: 4.0}
    - {kind: pi, name: pi-x1.667, kp: 0.6666666666666666, ki: 6.666666666666667}
    - {kind: pi, name: pi-x3.333, kp: 1.3333333333333333, ki: 13.333333333333334}
