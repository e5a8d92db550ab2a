# DEA paper, Fig. 4: the open-loop response to a logarithmic sine sweep 0.01-10 Hz at the full
# voltage range (0.5-3.5 kV). 200 s keeps the run short while still starting with a complete
# slow cycle (the first decade takes 67 s) and 100 samples per period at 10 Hz.
experiment: dea-sweep
description: Fig. 4 - log sweep 0.01-10 Hz, open loop
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
drive: {kind: sweep, f0: 0.01, f1: 10.0, amplitude: 1.5, offset: 2.0}
duration: 200.0
