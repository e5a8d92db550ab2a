# DEA paper, Table II "Without": the paper does not define its uncompensated baseline. The
# tracking experiment's `none` runs drop the 0.5 kV bias (map `no_bias`, near the paper's ~27 %);
# these runs apply the normalized reference directly as normalized voltage (map `normalized`,
# u = 0.5 + 3 r_n kV), the honest uncompensated reading in Table I's units. The report's index
# quotes their errors beside the table; they are not part of Table II.
experiment: dea-baseline
description: Table II "Without" under the other reading - map normalized, 0.1-1.0 Hz
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
controller: {kind: none, name: none, map: normalized}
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
