# A quick start: the DEA twin identified by the paper's procedure (the eq. 1 staircase, stable
# region), then tracked at 0.5 Hz with the DIHC feedforward alone and with DIHC + PI 0.4 + 4/s.
# Short on purpose (about a minute of simulated time): the Python tutorial (docs/tutorial.ipynb)
# and the README tour run it. For Table II itself use experiments/dea/tracking.yaml.
experiment: dea-quickstart
description: DIHC and DIHC + PI at 0.5 Hz on the DEA twin, 20 s each
plant: {kind: dea_twin}
seed: 7
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 0.5,
            phase: -1.5707963267948966}
preroll: {ramp: 2.0, hold: 5.0}
duration: 20.0
score: {cycles: last}
sweep:
  controller:
    - {kind: feedforward}
    - {kind: combined, kp: 0.4, ki: 4.0}
