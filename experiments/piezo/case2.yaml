# Piezo paper, Case 2 (Fig. 6a, c; Table 3's CRPI column): u = A sin(2 pi f t) and
# F = B sin(2 pi f t), held out (not among the coupling pairs of identify.yaml). First run: the
# paper's conditions (50 V, 60 N, 2.5 Hz); the others move the amplitudes.
experiment: piezo-case2
description: Case 2 - voltage and load, held-out runs
plant: {kind: piezo_twin}
seed: 44
dt: 0.0001
drive: {kind: multi_loop, amplitudes: [50], frequency: 2.5}
inputs:
  F: {kind: multi_loop, amplitudes: [60], frequency: 2.5}
sweep:
  drive.amplitudes: [[50], [40]]
  inputs.F.amplitudes: [[60], [45]]
