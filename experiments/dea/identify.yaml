# DEA paper, Table I and Fig. 8: identify the inverse MPIM (normalized displacement ->
# normalized voltage, eq. 4, five one-sided play operators) from the 0.1 Hz staircase (eq. 1)
# on its stable region (Sec. II.C): three staircases in a row; the repetitions before the
# response stops drifting are the creep's transition region, run as the fit's warm-up and not
# fitted (hystctl.metrics.tracking.stable_region; the region is recorded in fit.json).
# `hystctl identify experiments/dea/identify.yaml --out DIR` writes DIR/model.yaml and the
# excitation DIR/data.csv; `hystctl track` writes the same under DIR/identify/.
experiment: dea-identify
description: Table I / Fig. 8 - MPIM identified from the twin's 0.1 Hz staircase
plant: {kind: dea_twin}
seed: 2024
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 0.1, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}
  region: stable
