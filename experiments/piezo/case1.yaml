# Piezo paper, Case 1 (Fig. 6a, b; Table 3's RDPI column): u = A sin(2 pi f t), F = 0, held out
# (a new run: the models are identified by identify.yaml). First run: the paper's conditions.
experiment: piezo-case1
description: Case 1 - voltage only, held-out runs
plant: {kind: piezo_twin}
seed: 43
dt: 0.0001
drive: {kind: multi_loop, amplitudes: [50], frequency: 2.5}
sweep:
  drive.amplitudes: [[50], [40]]
