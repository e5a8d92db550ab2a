# Monte-Carlo robustness of the DEA paper's controllers (docs/montecarlo.md):
# DIHC and DIHC + PI, designed on the nominal twin (the MPIM identified once from its 0.1 Hz
# staircase, as experiments/dea/tracking.yaml), tracking 0.2, 0.5 and 1 Hz on 200 plausible
# variations of the twin: creep, mode, sensor noise and each hysteresis weight (+- 2 %) drawn anew.
# Every controller meets the same 200 plants and the same noise (seeded per variation).
experiment: dea-robustness
description: DIHC vs DIHC+PI at 0.2-1 Hz on 200 drawn variations of the DEA twin
plant: {kind: dea_twin}          # the nominal: the calibrated twin (docs/twin.md)
seed: 2024
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: feedforward}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 0.5
  phase: -1.5707963267948966       # start at the minimum
preroll: {ramp: 2.0, hold: 10.0}
duration: 20.0
score: {cycles: last}
sweep:
  controller:
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
  reference.frequency: [0.2, 0.5, 1.0]
variations:
  n: 200
  seed: 7
  keep_data: {first: 1, worst: 1}    # data.csv of variation 0 and of the worst, per run
  draw:
    # +- about 1/6 of the calibrated 6 %, bounded to a physical fraction
    plant.params.creep_fraction: {truncnormal: [0.06, 0.01, 0.0, 0.3]}
    plant.params.creep_tau: {scale: {lognormal: [1.0, 0.2]}}
    plant.params.mode_hz: {uniform: [4.5, 5.5]}
    plant.params.mode_zeta: {uniform: [0.08, 0.12]}
    plant.params.noise_std: {scale: {lognormal: [1.0, 0.2]}}
    # each weight +- 2 %: beyond about 3 %, some drawn MPIMs no longer reach the full voltage
    # range, and the twin then holds its largest displacement at 3.5 kV (docs/montecarlo.md)
    plant.params.model.weights: {scale: {normal: [1.0, 0.02]}}
