# Acceptance: on the twin mode that IS Table 2's classical PI (no amplifier, mode, creep or
# noise), the classical identification must recover the published weights (to 1e-6).
experiment: piezo-table2-pi
description: the classical identification on the Table-2-PI twin mode
plant:
  kind: piezo_twin
  params: {hysteresis: table2_pi, amp_hz: null, mode_hz: null, noise_std: 0.0, load_noise_std: 0.0}
seed: 909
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
