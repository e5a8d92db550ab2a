# Piezo paper, Fig. 8: the triangle z = 480 t + 10, then -480 t + 82 (the paper's "+480 t + 82"
# is a typo), 10 -> 46 -> 10 paper_um in 0.15 s, after one period held at 10 (from rest the
# first sample cannot be at 10); scored over the triangle. Without compensator (the linear
# map u = z / g), with the analytic inverse (eqs. 14, 19-21), the exact CRPI inverse, and the
# split rule (load share 2 %, eq. 15: u and F both commanded, Fig. 8a, b).
experiment: piezo-fig8
description: Fig. 8 - triangle with and without the inverse CRPI compensator
plant: {kind: piezo_twin}
seed: 48
dt: 0.0001
model:                              # the paper's identification (hystctl.identification)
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
reference: {kind: triangle, units: paper_um, low: 10, high: 46, period: 0.15, hold: 1}
score: {cycles: last}
sweep:
  controller:
    - {kind: crpi_ff, name: none, inverse: linear}
    - {kind: crpi_ff, name: analytic, inverse: analytic}
    - {kind: crpi_ff, name: exact, inverse: exact}
    - {kind: crpi_split, name: split, inverse: analytic, load_share: 0.02}
