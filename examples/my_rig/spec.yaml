# The user's stage and PI of my_rig.py tracking a 2 Hz sine against a 0.5 Hz load
# (docs/parts.md). From the repository root:
#   hystctl validate --import-user-code examples/my_rig/spec.yaml
#   hystctl track examples/my_rig/spec.yaml --out runs/my_rig
experiment: my-rig
plant: {kind: python, target: "my_rig:Stage", params: {gain: 2.5}}
controller: {kind: python, target: "my_rig:PI", name: mypi, params: {kp: 0.3}}
reference: {kind: sine, amplitude: 4.0, offset: 10.0, frequency: 2.0}   # um
inputs:
  F: {kind: sine, amplitude: 15.0, offset: 0.0, frequency: 0.5}         # N, not commanded
dt: 0.001
cycles: 4
score: {cycles: last}
