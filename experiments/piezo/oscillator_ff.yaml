# Beyond the paper: the Bouc-Wen oscillator's per-sample inverse (controller kind oscillator_ff)
# on the piezo twin at 50-200 Hz, sines of 10 -> 46 um (the range of the paper's Fig. 8). The
# model (piezo form: the mode driven by d u - h, eqs. O3-O4) is identified first, by output
# error, on the twin's open-loop response to a 5 -> 400 Hz log sine sweep of 15 -> 65 V (1 s,
# the twin's sensor noise included; the step to 15 V at t = 0 is simulated, not fitted); the
# tracking runs never see the twin's parameters. experiments/piezo/crpi_fast.yaml runs the
# static CRPI inverse on the same references; scripts/piezo_dynamic_ff.py runs both (and the
# same on triangles) and prints the comparison.
# Each run: a 0.1 s half-cosine pre-roll from rest to the reference's first value (not
# recorded), then 6 cycles; the last is scored (mean and max |r - y|, um).
experiment: piezo-oscillator-ff
description: per-sample inverse of an identified Bouc-Wen oscillator, 50-200 Hz
plant: {kind: piezo_twin}
seed: 48
dt: 0.0001
model:
  kind: identify
  excitation: {kind: sweep, f0: 5, f1: 400, amplitude: 25, offset: 40}   # u [V], 15 -> 65 V
  duration: 1.0
  warmup: 0.05                      # the step to 15 V at t = 0: simulated, not scored
  fit: {kind: bouc_wen_oscillator, direction: forward, options: {form: piezo, interpolation: hold}}
controller: {kind: oscillator_ff}
reference: {kind: sine, units: um, amplitude: 18, offset: 28, frequency: 100}
cycles: 6
preroll: {ramp: 0.1, hold: 0}
common_noise: true
score: {cycles: last}
sweep:
  reference.frequency: [50, 100, 150, 200]
