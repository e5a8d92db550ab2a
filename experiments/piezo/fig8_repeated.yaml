# Piezo paper, Fig. 8's triangle repeated: beyond the paper (fig8.yaml is the experiment as
# printed). The triangle 10 -> 46 -> 10 um in 0.15 s runs twice after a pre-roll to 10 (not
# recorded: a 0.1 s half-cosine ramp from rest, the same controller, no hold) and the second is
# scored (score: last), as a periodic triangle's steady state: it leaves the reversal at 10 um
# after 46 um, a branch the paper's identification from rest never shows (docs/piezo_twin.md);
# the first triangle is recorded in data.csv but not scored.
# Rows: without compensator (the linear map u = z / g, F = 0); the paper's Fig. 8, u and F both
# compensated (crpi_split: a load share of 2 % of z_d to the load, eq. 15; Fig. 8a, b) with the
# analytic inverse (eqs. 14-15, 19-21) and with the exact CRPI inverse; and the voltage alone
# with F = 0 (crpi_ff: the load is the measured one, here none), analytic and exact.
# common_noise: every run sees the same sensor noise, so the controllers' errors differ by the
# controllers alone (a max over 1500 noisy samples moves by ~0.03 with the noise).
experiment: piezo-fig8-repeated
description: Fig. 8 triangle repeated, the second scored (beyond the paper)
plant: {kind: piezo_twin}
seed: 48
dt: 0.0001
model:                              # the paper's identification (hystctl.stages.crpi)
  kind: identify_crpi
  excitation: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}   # u = 50 sin(5 pi t) [V]
  duration: 0.2                      # 0 <= t < 0.2 s (the paper's "0 s << t << 0.2 s")
  load: {kind: sine, amplitude: 60, frequency: 2.5, phase: 0}         # F = 60 sin(5 pi t) [N]
  coupling:                          # lambda's data (Case 2 pairs; the held-out pair 50 V / 60 N is not among them)
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 50, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}}
    - {u: {kind: sine, amplitude: 30, frequency: 2.5, phase: 0}, F: {kind: sine, amplitude: 90, frequency: 2.5, phase: 0}}
  thresholds: [0, 5, 10, 15, 20, 25, 45]        # Table 2's
  load_thresholds: [0, 10, 20, 30, 40]
  network: {hidden: 6, training: lbfgs}
controller: {kind: crpi_ff, inverse: analytic}
reference: {kind: triangle, units: um, low: 10, high: 46, period: 0.15, cycles: 2}
preroll: {ramp: 0.1, hold: 0}
common_noise: true
score: {cycles: last}
sweep:
  controller:
    - {kind: crpi_ff, name: none, inverse: linear}
    - {kind: crpi_split, name: crpi, inverse: analytic, load_share: 0.02}
    - {kind: crpi_split, name: crpi_exact, inverse: exact, load_share: 0.02}
    - {kind: crpi_ff, name: u_only, inverse: analytic}
    - {kind: crpi_ff, name: u_only_exact, inverse: exact}
