# Piezo paper, Table 2 and Fig. 5: the classical PI (eq. 5) and the rate-dependent PI (eq. 6)
# from u = 50 sin(5 pi t), the load hysteresis H2 (eq. 7) from F = 60 sin(5 pi t), the coupling
# network lambda (eq. 8) from the Case 2 pairs, and the CRPI (eq. 9), all on the piezo twin
# (docs/piezo_twin.md). network.compare trains the paper's steepest descent (lr 0.01) too.
experiment: piezo-identify
description: Table 2 / Fig. 5 - PI, RDPI, H2, lambda and CRPI identified on the twin
plant: {kind: piezo_twin}
seed: 909
dt: 0.0001                           # 10 kHz: 50 samples per period at 200 Hz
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
  network: {hidden: 6, training: lbfgs, compare: true}
