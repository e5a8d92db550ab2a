"""Where the Fig. 8 triangle's remaining error comes from (docs/piezo_twin.md, "Fig. 8").

On the twin and model of ``experiments/piezo/fig8.yaml`` (its identification stage, its noise
seed), with the voltage alone (F = 0, so that H1 is what is compared), each row on both
protocols of the report:

- **printed**: the paper's experiment as printed (``fig8.yaml``): one triangle, entered at
  speed by a pre-roll from rest that joins its slope (``preroll.join: slope``), all scored;
- **repeated** (beyond the paper, ``fig8_repeated.yaml``): the triangle twice after a
  half-cosine pre-roll that halts at 10 um, the second scored; it leaves the reversal at
  10 um after 46 um, which the paper's identification (one half-sine 0 -> 50 -> 0 V from rest)
  never shows.

Rows:

1. **The report's**: the linear map ("none", u = z_d / g) and the RDPI identified from rest
   (``u_only``).
2. **Other identifications of H1** (H2 and the network kept): the classical PI of eq. 5; the
   RDPI identified on the half-sine repeated three times (its loops include reversals away
   from 0 V); and the RDPI identified on the protocol's own compensated path, an oracle no
   experiment has.
3. **Floors no PI-type feedforward passes on this twin**: the exact static inverse of the
   twin's own voltage Preisach stage (known here, not identified) without and with the exact
   inverse of its amplifier, through the protocol's own pre-roll.

The same noise in every row of a protocol; the reduction is against that protocol's "none".

Usage: ``.venv/bin/python scripts/piezo_triangle_budget.py`` (about a minute). It checks the
numbers that docs/piezo_twin.md prints (:data:`DOCUMENTED`) and exits with status 1 when one
moved.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from hystctl.controllers.crpi_ff import CRPICompensator
from hystctl.engine.track import identify_model, preroll, preroll_reference
from hystctl.identify import fit
from hystctl.loop import simulate
from hystctl.models import CRPIModel, RDPIModel
from hystctl.plants.piezo_twin import PiezoTwin
from hystctl.spec.load import load_spec

ROOT = Path(__file__).resolve().parents[1]
#: protocol -> spec (module docstring)
SPECS = {"printed": ROOT / "experiments" / "piezo" / "fig8.yaml",
         "repeated": ROOT / "experiments" / "piezo" / "fig8_repeated.yaml"}
DT = 1e-4
LIMITS = {"u": (-30.0, 150.0), "F": (-100.0, 100.0)}

#: what docs/piezo_twin.md prints: row -> protocol -> (max, mean) of the scored triangle, um
DOCUMENTED = {
    "none (u = z_d / g)": {"printed": (5.115, 2.607), "repeated": (5.111, 2.218)},
    "the report's: RDPI from rest (u_only)": {"printed": (0.480, 0.133),
                                              "repeated": (2.173, 0.474)},
    "classical PI (eq. 5), 50 V from rest": {"printed": (0.694, 0.188),
                                             "repeated": (1.750, 0.494)},
    "RDPI, the half-sine repeated 3 times": {"printed": (1.896, 0.699),
                                             "repeated": (3.024, 1.557)},
    "RDPI identified on the compensated path": {"printed": (0.900, 0.087),
                                                "repeated": (0.936, 0.254)},
    "exact static inverse of the twin's Preisach stage": {"printed": (0.247, 0.173),
                                                          "repeated": (0.256, 0.162)},
    "... and the exact amplifier inverse": {"printed": (0.175, 0.024),
                                            "repeated": (0.166, 0.024)},
}
TOL = 2e-3


class Protocol:
    """One Fig. 8 spec's reference, pre-roll, seed and scored samples."""

    def __init__(self, path: Path):
        from hystctl.metrics.tracking import cycle_window
        from hystctl.spec import builders

        loaded = load_spec(path)
        run = loaded.runs[0]
        spec = run.spec
        self.loaded, self.seed, self.pre = loaded, run.seed, spec.preroll
        t, r = builders.build_signal(spec.reference, spec.run_duration, spec.dt)
        self.r = r[:int(round(spec.run_duration / DT))]
        t = t[:self.r.size]
        self.scored = np.asarray(cycle_window(t, spec.frequency, spec.score.cycles), dtype=bool)

    def preroll_reference(self, twin) -> np.ndarray:
        return preroll_reference(twin, self.r, DT, ramp=self.pre.ramp, hold=self.pre.hold,
                                 join=self.pre.join)


def rdpi_on(records, thresholds):
    """RDPI by least squares on several ``(u(k), y(k+1))`` records (regressors stacked)."""
    from hystctl.identify.regressors import design

    A = np.vstack([design("rdpi", u, np.asarray(thresholds, float), dt=DT, check=False).A
                   for u, _ in records])
    b = np.concatenate([y for _, y in records])
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    m = len(thresholds)
    return RDPIModel(thresholds=thresholds, weights=x[:m], slopes=x[m:2 * m], bias=x[-1])


def errors(twin, model, proto: Protocol, inverse="analytic"):
    """(max, mean) |r - y| over the protocol's scored samples of the compensated run after its
    pre-roll, and the voltage sent."""
    c = CRPICompensator(model=model, inverse=inverse, limits=LIMITS)
    pre = proto.pre
    st, _ = preroll(twin, c, proto.r, DT, ramp=pre.ramp, hold=pre.hold, join=pre.join,
                    seed=proto.seed)
    res, _ = simulate(twin, c, proto.r, DT, seed=proto.seed, state=st)
    e = np.abs(proto.r - res.y)[proto.scored]
    return float(e.max()), float(e.mean()), res.u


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


def budget(twin, model, proto: Protocol) -> dict[str, tuple[float, float]]:
    """Every row of the module docstring on one protocol: label -> (max, mean) um."""
    thr = list(model.h1.thresholds)
    rows = {}
    for label, inverse in (("none (u = z_d / g)", "linear"),
                           ("the report's: RDPI from rest (u_only)", "analytic")):
        rows[label] = errors(twin, model, proto, inverse)[:2]
    u1 = 50 * np.sin(5 * np.pi * np.arange(2001) * DT)
    y1, _ = twin.respond(np.column_stack([u1, np.zeros_like(u1)]), DT, seed=11)
    u3 = np.tile(u1[:-1], 3)
    y3, _ = twin.respond(np.column_stack([u3, np.zeros_like(u3)]), DT, seed=12)
    pi = fit("pi", u1[:-1], y1[1:, 0], thresholds=thr).model_
    h1s = {"classical PI (eq. 5), 50 V from rest": RDPIModel(
               thresholds=pi.thresholds, weights=pi.weights, slopes=np.zeros(len(thr)),
               bias=pi.bias),
           "RDPI, the half-sine repeated 3 times": rdpi_on([(u3[:-1], y3[1:, 0])], thr)}
    _, _, path = errors(twin, model, proto)
    yp, _ = twin.respond(np.column_stack([path, np.zeros_like(path)]), DT, seed=13)
    h1s["RDPI identified on the compensated path"] = rdpi_on([(path[:-1], yp[1:, 0])], thr)
    for label, h1 in h1s.items():
        m = CRPIModel(h1=h1, h2=model.h2, coupling=model.coupling)
        rows[label] = errors(twin, m, proto)[:2]
    ramp = proto.preroll_reference(twin)
    ref = np.concatenate([ramp, proto.r])
    for label, amp in (("exact static inverse of the twin's Preisach stage", False),
                       ("... and the exact amplifier inverse", True)):
        u = static_inverse(twin, np.append(ref[1:], ref[-1]), amp)
        y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT, seed=proto.seed)
        e = np.abs(ref - y[:, 0])[ramp.size:][proto.scored]
        rows[label] = (float(e.max()), float(e.mean()))
    return rows


def main() -> int:
    twin = PiezoTwin()
    protos = {name: Protocol(path) for name, path in SPECS.items()}
    model = identify_model(protos["printed"].loaded).model_
    got = {name: budget(twin, model, proto) for name, proto in protos.items()}
    print(f"| {'H1 / compensator':52s} | printed: max | mean | max red. | mean red. "
          "| repeated: max | mean | max red. | mean red. |")
    moved = []
    for label in DOCUMENTED:
        cells = []
        for name in SPECS:
            mx, me = got[name][label]
            b_mx, b_me = got[name]["none (u = z_d / g)"]
            cells.append(f"{mx:.3f} | {me:.3f} | {100 * (1 - mx / b_mx):.1f} % | "
                         f"{100 * (1 - me / b_me):.1f} %")
            want = DOCUMENTED[label][name]
            if want is None or abs(mx - want[0]) > TOL or abs(me - want[1]) > TOL:
                moved.append(f"{label} [{name}]: {mx:.3f} / {me:.3f}, documented {want}")
        print(f"| {label:52s} | " + " | ".join(cells) + " |")
    if moved:
        print("MOVED from docs/piezo_twin.md:\n  " + "\n  ".join(moved))
        return 1
    print("as documented in docs/piezo_twin.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
