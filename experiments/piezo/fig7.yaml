# Piezo paper, Fig. 7: compensation of Case 1 (F = 0) with the inverse of eq. 14 (RDPI, eqs.
# 19-21): the desired displacement 22 - 22 cos(5 pi t) (0 -> 44 -> 0 in 0.4 s), from rest.
experiment: piezo-fig7
description: Fig. 7 - inverse RDPI compensation of Case 1
plant: {kind: piezo_twin}
seed: 47
dt: 0.0001
model:                              # the paper's identification (hystctl.stages.crpi)
  kind: identify_crpi
  excitation: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}   # u = 50 sin(5 pi t) [V]
  duration: 0.2                      # 0 <= t < 0.2 s (the paper's "0 s << t << 0.2 s")
  load: {kind: sine, amplitude: 60, frequency: 2.5, phase: 0}         # F = 60 sin(5 pi t) [N]
  coupling:                          # lambda's data (Case 2 pairs; the held-out pair 50 V / 60 N is not among them)
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
  thresholds: [0, 5, 10, 15, 20, 25, 45]        # Table 2's
  load_thresholds: [0, 10, 20, 30, 40]
  network: {hidden: 6, training: lbfgs}
controller: {kind: crpi_ff, inverse: analytic}
reference: {kind: sine, units: um, amplitude: 22, offset: 22, frequency: 2.5}
cycles: 1
score: {cycles: last}
