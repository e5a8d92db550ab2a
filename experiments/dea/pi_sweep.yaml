# DEA paper, Fig. 14: the paper gives only "more than 12 %" for the e_m of PI feedback alone
# (0.4 + 4/s, eq. 8) and not the frequency. `pi_only.yaml` runs Fig. 14 at 0.1 Hz; this sweep
# runs the PI alone over Table II's frequencies so the report can say from which frequency on
# its e_m exceeds the paper's bound.
experiment: dea-pi-sweep
description: Fig. 14 bound - PI feedback alone, 0.1-1.0 Hz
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
  reference.frequency: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
