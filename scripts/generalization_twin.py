"""Recordings of the piezo twin for identification that must generalize, and their numbers.

Writes CSV files (``t, u, F, y``; ``F`` the load cell's reading, as a lab records it) of the
piezo twin (``hystctl.plants.PiezoTwin``, defaults, Ts = 0.1 ms; ``u = A (1 - cos 2 pi f t)``,
three periods, each recording from rest with its own noise seed) and prints what the README
quotes (every number *predicted* on a recording the model was not fitted to, unless it says
"in-sample"):

1. **Several recordings**: RDPI and PI fitted at 2 and 5 Hz (first period of each run, not
   scored), predicting 25 Hz; and fitted at 5 Hz alone.
   (It also writes 1 and 10 Hz, a second pair five times apart: ``compare --data OUT/f1.csv
   --data OUT/f2.csv --validate OUT/f10.csv``.)
2. **Two inputs**: u (0-100 V) and F (0-100 N) in phase at 2.5 Hz (confounded); held out at
   a quarter and half a period of phase shift: the voltage-only PI, the plain CRPI fit (the
   old behaviour, ``regularize="none"``), the default, and the paper's procedure (voltage-only,
   load-only and the confounded coupled recording).

The same numbers come from the command line on the files written, e.g.
``hystctl identify --data OUT/f2.csv --data OUT/f5.csv --validate OUT/f25.csv --input u
--output y --time t --model rdpi --warmup 0.5 --warmup 0.2 --warmup 0.04 --out m.yaml``.

Usage: ``.venv/bin/python scripts/generalization_twin.py [OUT]`` (default ``runs/twin_recs``;
about a minute).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.identify import Recording, fit, fit_crpi, fit_crpi_separate, fit_recordings, predict
from hystctl.identify.result import errors
from hystctl.plants.piezo_twin import PiezoTwin

TS = 1e-4


def record(f_u, amp_u=50.0, f_F=None, amp_F=0.0, phase=0.0, periods=3, seed=0):
    """``(t, u, F, y)`` of the twin from rest: ``u = amp_u (1 - cos)``, ``F`` likewise."""
    t = np.arange(int(round(periods / f_u / TS))) * TS
    u = amp_u - amp_u * np.cos(2 * np.pi * f_u * t)
    F = amp_F - amp_F * np.cos(2 * np.pi * (f_F or f_u) * t + phase)
    out, _ = PiezoTwin().respond(np.column_stack([u, F]), TS, seed=seed)
    return t, u, out[:, 1], out[:, 0]


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    recs = {f"f{f:g}": record(f, seed=10 + i) for i, f in enumerate((2.0, 5.0, 25.0))}
    # a second 5x pair (1 + 2 Hz -> 10 Hz), seeds after the first three's
    recs.update({f"f{f:g}": record(f, seed=13 + i) for i, f in enumerate((1.0, 10.0))})
    recs.update({
        "confounded": record(2.5, amp_F=50.0, seed=1),
        "held_quarter": record(2.5, amp_F=50.0, phase=np.pi / 2, seed=2),
        "held_half": record(2.5, amp_F=50.0, phase=np.pi, seed=6),
        "voltage": record(2.5, seed=3),
        "load": record(2.5, amp_u=0.0, amp_F=50.0, seed=4),
    })
    for name, (t, u, F, y) in recs.items():
        pd.DataFrame({"t": t, "u": u, "F": F, "y": y}).to_csv(out / f"{name}.csv", index=False,
                                                             float_format="%.10g")
    print(f"wrote {len(recs)} recordings to {out}")

    def rec(name, f):
        _, u, _, y = recs[name]
        return Recording(u, y, TS, int(round(1.0 / f / TS)), "zero", name)

    test = rec("f25", 25.0)
    print("\n1. several recordings -> 25 Hz (rms % of the range, predicted)")
    for label, names in (("2 + 5 Hz", (("f2", 2.0), ("f5", 5.0))), ("5 Hz", (("f5", 5.0),))):
        for kind in ("pi", "rdpi"):
            res = fit_recordings(kind, [rec(n, f) for n, f in names])
            p = predict(res.model_, test.u, test.y, dt=TS, warmup=test.warmup)
            print(f"   {kind:5s} fitted at {label:8s}: in-sample {res.rms_pct:.3f}, "
                  f"25 Hz {p.errors['rms_pct']:.3f}")

    print("\n2. two inputs, u and F in phase -> other phases (rms %, predicted)")
    _, u, F, y = recs["confounded"]
    pi = fit("pi", u, y).model_
    models = {"plain crpi (before)": fit_crpi(u, F, y, dt=TS, regularize="none").model_,
              "default crpi (after)": fit_crpi(u, F, y, dt=TS).model_,
              "paper's procedure": fit_crpi_separate(recs["voltage"][1::2],
                                                     recs["load"][2:], (u, F, y),
                                                     dt=TS).model_}
    for key in ("held_quarter", "held_half"):
        _, hu, hF, hy = recs[key]
        row = [f"PI {predict(pi, hu, hy).errors['rms_pct']:.3f}"]
        for label, m in models.items():
            e = errors(hy, m.predict(np.column_stack([hu, hF]), dt=TS)[0])["rms_pct"]
            row.append(f"{label} {e:.3f}")
        print(f"   {key:12s}: " + "; ".join(row))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/twin_recs"))
