# Piezo paper, Fig. 4b: 50 sin(10 pi t) on [0, 0.1] s, 30 sin(10 pi (t - 0.1)), 20 sin(...).
experiment: piezo-fig4b
description: Fig. 4b - multi-hysteresis loops 50, 30, 20 V at 5 Hz
plant: {kind: piezo_twin}
seed: 42
dt: 0.0001
drive: {kind: multi_loop, amplitudes: [50, 30, 20], frequency: 5}
