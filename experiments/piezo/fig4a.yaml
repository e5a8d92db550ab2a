# Piezo paper, Fig. 4a: u = 50 sin(2 pi f t), 0 <= t <= T/2, at 10, 100 and 200 Hz (open loop).
experiment: piezo-fig4a
description: Fig. 4a - loops at 10, 100, 200 Hz (length and width)
plant: {kind: piezo_twin}
seed: 41
dt: 0.0001
drive: {kind: multi_loop, amplitudes: [50], frequency: 10}
sweep:
  drive.frequency: [10, 100, 200]
