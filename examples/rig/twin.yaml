# The experiment of spec.yaml on the simulated DEA twin instead of the rig (README.md here):
# DIHC (the paper's Table I MPIM as feedforward, normalized units) + PI 0.4 + 4/s at 1 kHz,
# two 1 Hz cycles, simulated: the reference the rig run is compared with.
experiment: dea-rig-example
plant: {kind: dea_twin}           # the simulated twin `hystctl emulate --plant dea_twin` serves
seed: 1
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: combined, kp: 0.4, ki: 4.0}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}
cycles: 2
