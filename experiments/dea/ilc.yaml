# Issue 12: iterative learning control on the DEA twin. DIHC + PI (0.4 + 4/s, DEA eq. 8)
# wrapped by ILC: a table of one period, learned over 10 iterations of 3 periods each after
# the pre-roll, u_{j+1} = Q(u_j + gain P0^-1 e_j) (docs/learning.md), then the tracking
# protocol of tracking.yaml with the table fixed (60 s, the last cycle scored in periodic
# steady state). The twin is the calibrated one, noise and limits as they are.
# The per-iteration e_rms are in each run's meta.json (learning) and learning.csv; the table in
# ilc_table.csv. Gains and Q cut-offs are inside the convergence bound of each frequency
# (1 Hz: gain < 0.55 with q_hz 8; 0.5 Hz: gain < 0.43 with q_hz 5; `hystctl validate` prints
# the bound for a gain outside it).
experiment: dea-ilc
description: DIHC + PI + ILC at 0.5 and 1 Hz
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: ilc, base: {kind: combined, kp: 0.4, ki: 4.0}, iterations: 10, gain: 0.5,
             q_hz: 8.0}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}
preroll: {ramp: 2.0, hold: 30.0}
duration: 60.0
score: {cycles: last}
sweep:
  controller:
    - {kind: combined, kp: 0.4, ki: 4.0}
    - {kind: ilc, name: ilc, base: {kind: combined, kp: 0.4, ki: 4.0}, iterations: 10,
       gain: 0.5, q_hz: 8.0}
    - {kind: ilc, name: ilc_ff, base: {kind: feedforward}, iterations: 10, gain: 0.5, q_hz: 8.0}
