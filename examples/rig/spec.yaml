# A DEA tracking run on a rig served by `hystctl emulate` on 127.0.0.1:5555 (README.md here):
# DIHC (the paper's Table I MPIM as feedforward, normalized units) + PI 0.4 + 4/s at 1 kHz,
# paced in real time, two 1 Hz cycles. twin.yaml is the same experiment on the simulated twin.
# The rig's limits are required: every input's range, slew rate and safe value, every output's
# range (docs/rig_protocol.md); `hystctl validate` checks them without opening the port.
experiment: dea-rig-example
plant:
  kind: rig
  params:
    url: socket://127.0.0.1:5555       # /dev/ttyACM0 for a board (docs/rig_firmware.ino)
    inputs:
      - {name: u, unit: kV, range: [0.5, 3.5], slew: 1000.0, safe: 0.5} # kV/s; amplifier output
    outputs:
      - {name: y, unit: mm, range: [-1.0, 6.0]}                         # laser sensor
    normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}
    timeout: 0.5             # s: a reply later than this after its command is a fault
    connect_timeout: 5.0     # s to connect and exchange the hello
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
