# Piezo paper, Fig. 8, as printed: the triangle z = 480 t + 10 on [0, 0.075] s, then
# -480 t + 82 on [0.075, 0.15] s (the paper's "+480 t + 82" is a typo), 10 -> 46 -> 10 um,
# once, scored over its 0.15 s. The paper's triangle starts at 10 on its slope after an
# identification from rest and prints no earlier triangle: a pre-roll (not recorded, the same
# controller) brings the twin from rest to 10 and joins the ramp at speed (join: slope: it
# leaves rest at zero velocity and arrives at t = 0 with the triangle's 480 um/s, no hold, no
# reversal before it; hystctl.signals.joins).
# Rows: without compensator (the linear map u = z / g, F = 0); the paper's Fig. 8, u and F both
# compensated (crpi_split: a load share of 2 % of z_d to the load, eq. 15; Fig. 8a, b) with the
# analytic inverse (eqs. 14-15, 19-21) and with the exact CRPI inverse; and the voltage alone
# with F = 0 (crpi_ff: the load is the measured one, here none), analytic and exact.
# common_noise: every run sees the same sensor noise, so the controllers' errors differ by the
# controllers alone (a max over 1500 noisy samples moves by ~0.03 with the noise).
# fig8_repeated.yaml runs the same triangle twice and scores the second (beyond the paper).
experiment: piezo-fig8
description: Fig. 8 as printed - one triangle entered at speed, with and without the inverse CRPI compensator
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
reference: {kind: triangle, units: um, low: 10, high: 46, period: 0.15, cycles: 1}
preroll: {ramp: 0.1, hold: 0, join: slope}
common_noise: true
score: {cycles: all}
sweep:
  controller:
    - {kind: crpi_ff, name: none, inverse: linear}
    - {kind: crpi_split, name: crpi, inverse: analytic, load_share: 0.02}
    - {kind: crpi_split, name: crpi_exact, inverse: exact, load_share: 0.02}
    - {kind: crpi_ff, name: u_only, inverse: analytic}
    - {kind: crpi_ff, name: u_only_exact, inverse: exact}
