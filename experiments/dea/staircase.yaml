# DEA paper, Fig. 5: the open-loop response to the staircase voltage of eq. 1 (five cycles of
# growing amplitude, 0.5-3.5 kV), three staircases in a row, at 0.1 to 1 Hz: transition
# (creep) and stable (hysteresis) regions, and the near rate-independence of the loops.
experiment: dea-staircase
description: Fig. 5 - open-loop response to eq. 1 at 0.1, 0.2, 0.5, 1.0 Hz
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
drive: {kind: staircase, frequency: 0.1, repeats: 3}     # kV, applied as is (open loop)
sweep:
  drive.frequency: [0.1, 0.2, 0.5, 1.0]
