# Beyond the paper: the static inverse CRPI compensator (the paper's Fig. 8 identification
# and compensator, voltage only: crpi_ff with the measured load, here none) at 50-200 Hz on the
# references of experiments/piezo/oscillator_ff.yaml (sines of 10 -> 46 um, the same pre-roll,
# cycles and scoring), beside the baseline without compensator (u = z / g).
# scripts/piezo_dynamic_ff.py runs both specs and prints the comparison.
experiment: piezo-crpi-fast
description: the static CRPI inverse at 50-200 Hz (compare experiments/piezo/oscillator_ff.yaml)
plant: {kind: piezo_twin}
seed: 48
dt: 0.0001
model:                              # the paper's identification, as experiments/piezo/fig8.yaml
  kind: identify_crpi
  excitation: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}   # u = 50 sin(5 pi t) [V]
  duration: 0.2
  load: {kind: sine, amplitude: 60, frequency: 2.5, phase: 0}         # F = 60 sin(5 pi t) [N]
  coupling:
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
  thresholds: [0, 5, 10, 15, 20, 25, 45]
  load_thresholds: [0, 10, 20, 30, 40]
  network: {hidden: 6, training: lbfgs}
controller: {kind: crpi_ff, inverse: analytic}
reference: {kind: sine, units: um, amplitude: 18, offset: 28, frequency: 100}
cycles: 6
preroll: {ramp: 0.1, hold: 0}
common_noise: true
score: {cycles: last}
sweep:
  controller:
    - {kind: crpi_ff, name: none, inverse: linear}
    - {kind: crpi_ff, name: crpi, inverse: analytic}
    - {kind: crpi_ff, name: crpi_exact, inverse: exact}
  reference.frequency: [50, 100, 150, 200]
