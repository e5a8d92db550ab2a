# A DEA tracking run on a real rig (or on `hystctl emulate --plant dea_twin --port 5555`):
# DIHC (the identified MPIM, normalized units) + PI 0.4 + 4/s at 1 kHz, paced in real time.
# The rig's limits are required: every input's range, slew rate and safe value, every output's
# range (docs/rig_protocol.md). `hystctl validate` checks it without opening the port.
experiment: dea-rig
plant:
  kind: rig
  params:
    url: socket://127.0.0.1:5555       # /dev/ttyACM0 for the board (docs/rig_firmware.ino)
    inputs:
      - {name: u, unit: kV, range: [0.5, 3.5], slew: 30.0, safe: 0.5}   # amplifier output
    outputs:
      - {name: y, unit: mm, range: [-1.0, 6.0]}                         # laser sensor
    normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}
    timeout: 0.02            # s: a reply later than this after its command is a fault
    stuck_s: 0.5             # s of identical readings: a stuck sensor
    # realtime_priority: 50  # SCHED_FIFO for the paced loop (root or CAP_SYS_NICE)
    # cpu: 1                 # and its CPU (the emulator's --cpu: the same one)
    # mode: device           # the controller on the device, built from `hystctl codegen`
    #                        # (needs no preroll:); docs/rig_protocol.md, device-side control
seed: 1
dt: 0.001
model:                       # or {kind: file, path: model.yaml} from `hystctl identify --data`
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: combined, kp: 0.4, ki: 4.0}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 0.5,
            phase: -1.5707963267948966}
preroll: {ramp: 2.0, hold: 5.0}   # paced too, from the measured y(0); kept in preroll.csv
duration: 20.0
