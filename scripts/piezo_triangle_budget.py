"""Where the Fig. 8 triangle's remaining error comes from (docs/piezo_twin.md, "Fig. 8").

On the twin and model of ``experiments/piezo/fig8.yaml`` (its identification stage, its
pre-roll, its noise seed), with the voltage alone (F = 0, so that H1 is what is compared):

1. **The first and the scored triangle**: the first triangle leaves the pre-roll's ramp from
   rest, the branch the paper's identification (one half-sine 0 -> 50 -> 0 V from rest) saw;
   the scored second one leaves the reversal at 10 um after 46 um, which it did not. Per
   triangle: mean and max |r - y|.
2. **Other identifications of H1** (H2 and the network kept): the classical PI of eq. 5; the
   RDPI identified on the half-sine repeated three times (its loops include reversals away
   from 0 V); and the RDPI identified on the compensated path itself, an oracle no experiment
   has.
3. **Floors no PI-type feedforward passes on this twin**: the exact static inverse of the
   twin's own voltage Preisach stage (known here, not identified) without and with the exact
   inverse of its amplifier.

Every row is the same two triangles after the same pre-roll, the second scored, with the
same noise; the reduction is against the row "none" (u = z_d / g) of the same run.

Usage: ``.venv/bin/python scripts/piezo_triangle_budget.py`` (about a minute). It checks the
numbers that docs/piezo_twin.md prints (:data:`DOCUMENTED`) and exits with status 1 when one
moved.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from hystctl.controllers.crpi_ff import CRPICompensator
from hystctl.engine.track import identify_model, preroll
from hystctl.identify import fit
from hystctl.loop import simulate
from hystctl.models import CRPIModel, RDPIModel
from hystctl.plants.piezo_twin import PiezoTwin
from hystctl.spec.load import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "experiments" / "piezo" / "fig8.yaml"
DT = 1e-4
LIMITS = {"u": (-30.0, 150.0), "F": (-100.0, 100.0)}

#: what docs/piezo_twin.md prints: row -> (max, mean) of the scored triangle, um
DOCUMENTED = {
    "none (u = z_d / g)": (5.111, 2.218),
    "the report's: RDPI from rest (u_only)": (2.173, 0.474),
    "classical PI (eq. 5), 50 V from rest": (1.750, 0.494),
    "RDPI, the half-sine repeated 3 times": (3.024, 1.557),
    "RDPI identified on the compensated path": (0.936, 0.254),
    "exact static inverse of the twin's Preisach stage": (0.256, 0.162),
    "... and the exact amplifier inverse": (0.166, 0.024),
}
TOL = 2e-3


def rdpi_on(records, thresholds):
    """RDPI by least squares on several ``(u(k), y(k+1))`` records (regressors stacked)."""
    from hystctl.identify.regressors import design

    A = np.vstack([design("rdpi", u, np.asarray(thresholds, float), dt=DT, check=False).A
                   for u, _ in records])
    b = np.concatenate([y for _, y in records])
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    m = len(thresholds)
    return RDPIModel(thresholds=thresholds, weights=x[:m], slopes=x[m:2 * m], bias=x[-1])


def errors(twin, model, r, pre, seed, inverse="analytic"):
    """Per triangle (max, mean) |r - y| of the compensated triangles after the pre-roll, and
    the voltage sent."""
    c = CRPICompensator(model=model, inverse=inverse, limits=LIMITS)
    st, _ = preroll(twin, c, r, DT, ramp=pre.ramp, hold=pre.hold, seed=seed)
    res, _ = simulate(twin, c, r, DT, seed=seed, state=st)
    e = np.abs(r - res.y).reshape(2, -1)
    return e.max(axis=1), e.mean(axis=1), res.u


def static_inverse(twin, targets, with_amplifier):
    """The exact inverse of the twin's static voltage stage ``d v + G_v[v]`` aimed at
    ``targets`` (one per sample), by bisection on the stage's state; optionally through the
    exact inverse of its first-order amplifier. Returns the commands u."""
    stage = twin.stages[0]
    g = stage.rest.copy()
    vs = np.empty(targets.size)
    for k, target in enumerate(targets):
        lo, hi = twin.u_min, twin.u_max
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if twin.d * mid + stage.step_py(mid, g)[0] < target:
                lo = mid
            else:
                hi = mid
        _, g = stage.step_py(lo, g)
        vs[k] = lo
    if not with_amplifier:
        return vs
    a = twin.amp_coefficient(DT)
    prev = np.concatenate([[0.0], vs[:-1]])
    return (vs - a * prev) / (1.0 - a)  # v(k+1) = a v(k) + (1 - a) u(k)


def main() -> int:
    loaded = load_spec(SPEC)
    run = loaded.runs[0]
    spec, seed = run.spec, run.seed
    twin = PiezoTwin()
    model = identify_model(loaded).model_
    from hystctl.spec import builders

    _, r = builders.build_signal(spec.reference, spec.run_duration, spec.dt)
    pre = spec.preroll
    thr = list(model.h1.thresholds)
    rows = {}
    print("1. the first and the scored triangle (u only, F = 0)")
    for label, inverse in (("none (u = z_d / g)", "linear"),
                           ("the report's: RDPI from rest (u_only)", "analytic")):
        mx, me, _ = errors(twin, model, r, pre, seed, inverse)
        print(f"   {label}: first triangle max {mx[0]:.3f} mean {me[0]:.3f}; scored max "
              f"{mx[1]:.3f} mean {me[1]:.3f} um")
        rows[label] = (mx[1], me[1])

    print("2. other identifications of H1")
    u1 = 50 * np.sin(5 * np.pi * np.arange(2001) * DT)
    y1, _ = twin.respond(np.column_stack([u1, np.zeros_like(u1)]), DT, seed=11)
    u3 = np.tile(u1[:-1], 3)
    y3, _ = twin.respond(np.column_stack([u3, np.zeros_like(u3)]), DT, seed=12)
    pi = fit("pi", u1[:-1], y1[1:, 0], thresholds=thr).model_
    h1s = {"classical PI (eq. 5), 50 V from rest": RDPIModel(
               thresholds=pi.thresholds, weights=pi.weights, slopes=np.zeros(len(thr)),
               bias=pi.bias),
           "RDPI, the half-sine repeated 3 times": rdpi_on([(u3[:-1], y3[1:, 0])], thr)}
    _, _, path = errors(twin, model, r, pre, seed)
    yp, _ = twin.respond(np.column_stack([path, np.zeros_like(path)]), DT, seed=13)
    h1s["RDPI identified on the compensated path"] = rdpi_on([(path[:-1], yp[1:, 0])], thr)
    for label, h1 in h1s.items():
        m = CRPIModel(h1=h1, h2=model.h2, coupling=model.coupling)
        mx, me, _ = errors(twin, m, r, pre, seed)
        rows[label] = (mx[1], me[1])

    print("3. floors (the twin's own stages, not identified)")
    ramp = 10.0 * 0.5 * (1 - np.cos(np.pi * np.arange(int(round(pre.ramp / DT)))
                                    / round(pre.ramp / DT)))
    ref = np.concatenate([ramp, r])
    for label, amp in (("exact static inverse of the twin's Preisach stage", False),
                       ("... and the exact amplifier inverse", True)):
        u = static_inverse(twin, np.append(ref[1:], ref[-1]), amp)
        y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT, seed=seed)
        e = np.abs(ref - y[:, 0])[ramp.size + r.size // 2:]
        rows[label] = (float(e.max()), float(e.mean()))

    base = rows["none (u = z_d / g)"]
    print(f"\n   | {'H1 / compensator':52s} | max | mean | max red. | mean red. |")
    moved = []
    for label, (mx, me) in rows.items():
        print(f"   | {label:52s} | {mx:.3f} | {me:.3f} | {100 * (1 - mx / base[0]):.1f} % | "
              f"{100 * (1 - me / base[1]):.1f} % |")
        want = DOCUMENTED.get(label)
        if want is None or abs(mx - want[0]) > TOL or abs(me - want[1]) > TOL:
            moved.append(f"{label}: {mx:.3f} / {me:.3f}, documented {want}")
    if moved:
        print("MOVED from docs/piezo_twin.md:\n  " + "\n  ".join(moved))
        return 1
    print("as documented in docs/piezo_twin.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
