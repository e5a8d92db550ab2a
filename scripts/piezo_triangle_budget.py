"""Where the Fig. 8 triangle's remaining error comes from (docs/piezo_twin.md, "Fig. 8").

The issue asks the inverse compensator to cut the triangle's *maximum* error by >= 90 %
(paper: 91 %). On the twin it does not; this script measures why, on the twin and model of
``experiments/piezo/fig8.yaml`` (its identification stage, its pre-roll, its noise seed):

1. **Where the maximum sits and whether it is a start-up transient**: the analytic
   compensator's error along the pre-roll's hold at 10 um and at the triangle's start.
2. **What the identification excitation covers**: the stage's single half-sine 0 -> 50 -> 0 V
   at 2.5 Hz from rest reaches 44.5 um, the triangle 46; on the rising branch its rate
   is a function of the voltage, so the RDPI's offsets a_i (its zero-rate curve) and slopes
   k_i (eq. 6) cannot be told apart: its zero-rate curve is compared with the twin's static
   curve (a 0.25 Hz ramp).
3. **Other identifications of H1** (H2 and the network kept): 55 V (covering the triangle),
   55 V plus a slow 0.25 Hz half-sine (the paper's "low-frequency" data for eq. 5, so that the
   zero-rate curve is identified), the classical PI of eq. 5.
4. **Floors no PI-type feedforward passes on this twin**: the exact static inverse of the
   twin's own hysteresis (its Bouc–Wen stage, known here, not identified) without and with the
   exact inverse of its amplifier; and the RDPI identified on the triangle's own voltage
   path, an oracle no experiment has.

Every row is the triangle of Fig. 8 after the same pre-roll, scored as the report scores it,
with the same noise; the reduction is against the row "none" of the same run.

Usage: ``.venv/bin/python scripts/piezo_triangle_budget.py`` (about a minute).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.controllers.crpi_ff import CRPICompensator
from hystctl.identify import fit
from hystctl.loop import simulate
from hystctl.models import CRPIModel, RDPIModel
from hystctl.plants.bouc_wen import bw_step_py
from hystctl.plants.piezo_twin import PiezoTwin
from hystctl.runner import identify_model, preroll
from hystctl.spec import derive_seed, load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "experiments" / "piezo" / "fig8.yaml"
DT = 1e-4


def half_sine(twin, amp, f, seed):
    """``(u(k), y(k+1))`` of ``amp sin(2 pi f t)`` on ``[0, 1/(2f)]`` from rest."""
    n = int(round(0.5 / f / DT))
    u = amp * np.sin(2 * np.pi * f * np.arange(n + 1) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT, seed=seed)
    return u[:-1], y[1:, 0]


def rdpi_joint(records, thresholds):
    """RDPI by least squares on several records from rest (regressors stacked; minimum norm
    where an operator never moves on them, as on the triangle's own path)."""
    from hystctl.identify.regressors import design

    A = np.vstack([design("rdpi", u, np.asarray(thresholds, float), dt=DT, check=False).A
                   for u, _ in records])
    b = np.concatenate([y for _, y in records])
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    m = len(thresholds)
    return RDPIModel(thresholds=thresholds, weights=x[:m], slopes=x[m:2 * m], bias=x[-1])


def triangle_errors(twin, model, r, pre, seed, inverse="analytic"):
    """Max and mean |r - y| of the compensated triangle after the spec's pre-roll."""
    c = CRPICompensator(model=model, inverse=inverse,
                        limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    st, _ = preroll(twin, c, r, DT, ramp=pre.ramp, hold=pre.hold, seed=seed)
    res, _ = simulate(twin, c, r, DT, seed=seed, state=st)
    e = np.abs(r - res.y)
    return float(e.max()), float(e.mean()), int(np.argmax(e))


def static_inverse_commands(twin, r, with_amplifier):
    """The exact inverse of the twin's static voltage hysteresis ``d v - h(v)`` (Bouc–Wen),
    aimed at ``r(k+1)``; optionally through the exact inverse of its first-order amplifier."""
    a_bw = twin.alpha * twin.d
    v, h, vs = 0.0, 0.0, []
    for target in np.append(r[1:], r[-1]):
        lo, hi = -30.0, 150.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if twin.d * mid - bw_step_py(h, mid - v, a_bw, twin.beta, twin.gamma) < target:
                lo = mid
            else:
                hi = mid
        h = bw_step_py(h, lo - v, a_bw, twin.beta, twin.gamma)
        v = lo
        vs.append(v)
    vs = np.array(vs)
    if not with_amplifier:
        return vs
    a = twin.amp_coefficient(DT)
    u = np.empty_like(vs)
    prev = 0.0
    for k, target in enumerate(vs):
        u[k] = (target - a * prev) / (1.0 - a)  # v(k+1) = a v(k) + (1 - a) u(k)
        prev = target
    return u


def open_loop_errors(twin, r, pre_r, with_amplifier, seed):
    """The twin under the static inverse of ``pre_r`` (the way to r(0)) and then of ``r``;
    errors over ``r``'s part (the commands computed in one pass, the state carried)."""
    u = static_inverse_commands(twin, np.concatenate([pre_r, r]), with_amplifier)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT, seed=seed)
    e = np.abs(r - y[pre_r.size:, 0])
    return float(e.max()), float(e.mean()), int(np.argmax(e))


def main() -> None:
    loaded = load_spec(SPEC)
    run = loaded.runs[0]
    spec = run.spec
    seed = run.seed
    twin = PiezoTwin()
    model = identify_model(loaded).model_
    from hystctl import builders

    _, r = builders.build_signal(spec.reference, spec.run_duration, spec.dt)
    pre = spec.preroll
    thr = list(model.h1.thresholds)

    print("1. the maximum and the start")
    c = CRPICompensator(model=model, inverse="analytic",
                        limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    n_ramp, n_hold = int(round(pre.ramp / DT)), int(round(pre.hold / DT))
    rise = 10.0 * 0.5 * (1 - np.cos(np.pi * np.arange(n_ramp) / n_ramp))
    ref_pre = np.concatenate([rise, np.full(n_hold, 10.0), r])
    res, _ = simulate(twin, c, ref_pre, DT, seed=seed)
    e = ref_pre - res.y
    hold = slice(n_ramp + 20, n_ramp + n_hold)
    print(f"   error r - y along the hold at 10 (2 ms after the ramp to its end): mean "
          f"{e[hold].mean():+.3f}, range [{e[hold].min():+.3f}, {e[hold].max():+.3f}]; at the "
          f"triangle's start {e[n_ramp + n_hold]:+.3f} um: a steady offset, not a "
          "transient")

    print("2. the identification excitation")
    ramp_u = np.linspace(0.0, 60.0, 24001)  # 25 V/s: quasi-static for the twin
    quiet = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    ys, _ = quiet.respond(np.column_stack([ramp_u, np.zeros_like(ramp_u)]), DT)
    z_static = ys[1:, 0]
    z_zero_rate = RDPIModel(thresholds=model.h1.thresholds, weights=model.h1.weights,
                            slopes=np.zeros(len(thr)), bias=model.h1.bias
                            ).predict(ramp_u, dt=DT)[0][:-1]
    for volts in (5.0, 10.0, 12.0, 20.0, 40.0, 50.0):
        k = int(np.argmin(np.abs(ramp_u[:-1] - volts)))
        print(f"   rising branch at {volts:4.0f} V: twin (static) {z_static[k]:6.2f}, identified "
              f"RDPI at zero rate {z_zero_rate[k]:6.2f} ({z_zero_rate[k] - z_static[k]:+.2f})")
    u_id, y_id = half_sine(twin, 50.0, 2.5, derive_seed(loaded.spec.seed, 0, 0))
    print(f"   the excitation's peak {y_id.max():.2f} um (50 V); the triangle's 46.00 "
          f"needs {ramp_u[np.argmax(z_static >= 46.0)]:.1f} V on the static curve")

    print("3. other identifications of H1 (H2 and lambda as identified; F = 0 here)")
    rows = {}
    rows["none (u = z_d / g)"] = triangle_errors(twin, model, r, pre, seed, inverse="linear")
    rows["as the report: RDPI, 50 V at 2.5 Hz"] = triangle_errors(twin, model, r, pre, seed)
    fast55 = half_sine(twin, 55.0, 2.5, 11)
    slow55 = half_sine(twin, 55.0, 0.25, 12)
    for label, h1 in (
            ("RDPI, 55 V at 2.5 Hz (covers 46)", rdpi_joint([fast55], thr)),
            ("RDPI, 55 V at 2.5 Hz + 55 V at 0.25 Hz", rdpi_joint([fast55, slow55], thr)),
            ("classical PI, 50 V at 2.5 Hz", fit("pi", u_id, y_id, thresholds=thr).model_),
            ("classical PI, 55 V at 0.25 Hz", fit("pi", *slow55, thresholds=thr).model_)):
        if h1.kind == "pi":
            h1 = RDPIModel(thresholds=h1.thresholds, weights=h1.weights,
                           slopes=np.zeros(len(thr)), bias=h1.bias)
        rows[label] = triangle_errors(twin, CRPIModel(h1=h1, h2=model.h2,
                                                      coupling=model.coupling), r, pre, seed)

    print("4. floors (not identifications: the twin's own stages)")
    # the way to r(0): the same half-cosine ramp and hold as the pre-roll
    pre_r = np.concatenate([rise, np.full(n_hold, 10.0)])
    rows["exact static inverse of the twin, no dynamics"] = open_loop_errors(
        twin, r, pre_r, False, seed)
    rows["... and the exact amplifier inverse"] = open_loop_errors(twin, r, pre_r, True, seed)
    # the RDPI fitted on the voltage path the compensator itself sends (pre-roll included)
    path = res.u
    yp, _ = twin.respond(np.column_stack([path, np.zeros_like(path)]), DT, seed=13)
    oracle = rdpi_joint([(path[:-1], yp[1:, 0])], thr)
    rows["RDPI identified on the compensated path"] = triangle_errors(
        twin, CRPIModel(h1=oracle, h2=model.h2, coupling=model.coupling), r, pre, seed)

    base = rows["none (u = z_d / g)"][0]
    print(f"\n   {'H1 / compensator':46s} {'max':>7s} {'at t [s]':>8s} {'mean':>7s} "
          f"{'max red. %':>10s}")
    for label, (mx, mean, k) in rows.items():
        print(f"   {label:46s} {mx:7.3f} {k * DT:8.4f} {mean:7.3f} {100 * (1 - mx / base):10.2f}")


if __name__ == "__main__":
    main()
