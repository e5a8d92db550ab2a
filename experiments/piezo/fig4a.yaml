# Piezo paper, Fig. 4a: u = 50 sin(2 pi f t), 0 <= t <= T/2, at 10, 100 and 200 Hz (open loop),
# repeated four times so that the loops are steady and closed: one half-sine from rest does not
# come back at 100 and 200 Hz (the amplifier's lag), and its branches overlap on a few volts
# only. The figure and its widths use the last period (hystctl.metrics.loops.last_closed_loop).
experiment: piezo-fig4a
description: Fig. 4a - loops at 10, 100, 200 Hz (length and width)
plant: {kind: piezo_twin}
seed: 41
dt: 0.0001
drive: {kind: multi_loop, amplitudes: [50, 50, 50, 50], frequency: 10}
sweep:
  drive.frequency: [10, 100, 200]
