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
   load-only and the confounded coupled recording). Then what limits them:

   a. how much of the PI's error is the load's: each PI on the held-out voltage with the
      load and with ``F = 0`` (same voltage, same noise seed), the load's own share of the
      displacement and the twin's coupling ``z(u, F) - z(u, 0) - z(0, F) + z(0, 0)``;
   b. floors: the RDPI ``H1`` fitted *in-sample* on the ``F = 0`` file, the CRPI class
      (plain least squares and the network) fitted *in-sample* on each held-out file;
   c. which coupling generalizes: one-recording fits (the default) and the paper's procedure
      from coupled recordings in phase, a quarter period apart and with F at 4 Hz, held out at
      five phase relations; the paper's procedure with its rule (network, or ``theta u F``
      when u and F move together) and with the other coupling;
   d. other rates: the paper's procedure (2.5 Hz recordings) with an RDPI and with a classical
      ``H1``, held out at 1, 2.5, 5 and 10 Hz (u and F a quarter or half a period apart,
      ``rate_*.csv``); and with the RDPI ``H1`` fitted over two voltage-only recordings, 1 +
      2.5 Hz or 2.5 + 5 Hz (``voltage_f1.csv``, ``voltage.csv``, ``voltage_f5.csv``), its
      rate slopes shrunk by leave-one-recording-out prediction (``rate_ridge="auto"``) and
      not (``"none"``). From the command line, e.g. ``hystctl identify --data
      OUT/voltage.csv --data OUT/voltage_f5.csv --load-data OUT/load.csv --coupled-data
      OUT/confounded.csv --validate OUT/rate_10.csv --input u --load F --output y --time t
      --model crpi --out m.yaml``.

The same numbers come from the command line on the files written, e.g.
``hystctl identify --data OUT/f2.csv --data OUT/f5.csv --validate OUT/f25.csv --input u
--output y --time t --model rdpi --warmup 0.5 --warmup 0.2 --warmup 0.04 --out m.yaml``.

Usage: ``.venv/bin/python scripts/generalization_twin.py [OUT]`` (default ``runs/twin_recs``;
about five minutes on a loaded machine: seven coupling networks are trained).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.identify import Recording, fit, fit_crpi, fit_crpi_separate, fit_recordings, predict
from hystctl.identify.crpi import bilinear_coupling
from hystctl.identify.network import train_network
from hystctl.identify.result import errors
from hystctl.models import CRPIModel
from hystctl.plants.piezo_twin import PiezoTwin

TS = 1e-4
#: section 2d's held-out rates (Hz) and the load's phase lag there (rad)
RATES = ((1.0, np.pi), (2.5, np.pi / 2), (5.0, np.pi / 2), (10.0, np.pi))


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
        "coupled_quarter": record(2.5, amp_F=50.0, phase=np.pi / 2, seed=7),
        "coupled_F4": record(2.5, amp_F=50.0, f_F=4.0, seed=8),
        "held_inphase": record(2.5, amp_F=50.0, seed=20),
        "held_3quarter": record(2.5, amp_F=50.0, phase=1.5 * np.pi, seed=21),
        "held_F1.5": record(2.5, amp_F=50.0, f_F=1.5, seed=30),
        "voltage_f1": record(1.0, seed=50),
        "voltage_f5": record(5.0, seed=51),
    })
    # held out at other rates (section 2d)
    recs.update({f"rate_{f:g}": record(f, amp_F=50.0, phase=ph, seed=40)
                 for f, ph in RATES})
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
    limits(recs, pi)


def _pred(m, u, F):
    if m.n_inputs == 1:  # the voltage-only PI
        return m.predict(u)[0]
    return m.predict(np.column_stack([u, F]), dt=TS)[0]


def _rms(y, y_hat):
    return errors(y, y_hat)["rms_pct"]


def limits(recs, pi) -> None:
    """Section 2 a-c of the module docstring."""
    phases = {"held_quarter": (np.pi / 2, 2), "held_half": (np.pi, 6)}
    piv = fit("pi", recs["voltage"][1], recs["voltage"][3]).model_
    print("\n2a. the load's share of the PI's error (rms % of the range; same voltage, F = 0)")
    for key, (ph, seed) in phases.items():
        _, hu, hF, hy = recs[key]
        y_u0 = record(2.5, seed=seed)[3]
        y_0F = record(2.5, amp_u=0.0, amp_F=50.0, phase=ph, seed=seed)[3]
        y_00 = record(2.5, amp_u=0.0, seed=seed)[3]
        rng = np.ptp(hy)
        share = hy - y_u0
        lam = hy - y_u0 - y_0F + y_00
        print(f"   {key:12s}: PI of the coupled recording {_rms(hy, pi.predict(hu)[0]):.3f} with "
              f"the load, {_rms(y_u0, pi.predict(hu)[0]):.3f} at F = 0; PI of the voltage-only "
              f"recording {_rms(hy, piv.predict(hu)[0]):.3f}, {_rms(y_u0, piv.predict(hu)[0]):.3f}"
              f"; the load's share {100 * np.std(share) / rng:.3f} (coupling "
              f"{100 * np.sqrt(np.mean(lam ** 2)) / rng:.3f})")
        h1 = fit("rdpi", hu, y_u0, dt=TS).rms_pct
        cls = fit_crpi(hu, hF, hy, dt=TS, regularize="none").rms_pct
        print(f"   {'':12s}  floors (in-sample): RDPI H1 on the F = 0 file {h1:.3f}; CRPI class "
              f"(least squares + network) on this file {cls:.3f}")

    print("\n2c. coupled recording -> held out at five phase relations (rms %, predicted)")
    held = ("held_inphase", "held_quarter", "held_half", "held_3quarter", "held_F1.5")
    print("   " + " " * 34 + "".join(f"{k[5:]:>10s}" for k in held))
    volt, load = recs["voltage"][1::2], recs["load"][2:]
    for cname in ("confounded", "coupled_quarter", "coupled_F4"):
        _, u, F, y = recs[cname]
        pi_c = fit("pi", u, y).model_
        joint = fit_crpi(u, F, y, dt=TS).model_
        staged = fit_crpi_separate(volt, load, (u, F, y), dt=TS)
        m = staged.model_
        form = staged.diagnostics["coupling"]["form"]
        rest = y - _pred(m.without_coupling(), u, F)
        if form == "bilinear":
            name = "network"
            # the network along the line (the rule refuses it): trained here by hand
            other = CRPIModel(h1=m.h1, h2=m.h2, coupling=train_network(u, F, rest).model_)
        else:
            other, name = CRPIModel(h1=m.h1, h2=m.h2,
                                    coupling=bilinear_coupling(u, F, rest)[0]), "theta u F"
        rows = {"voltage-only PI": pi_c, "one recording (default)": joint,
                f"paper's procedure ({'theta u F' if form == 'bilinear' else form})": m,
                f"paper's procedure, {name}": other}
        print(f"   from {cname}:")
        for label, model in rows.items():
            print(f"     {label:32s}" + "".join(
                f"{_rms(recs[k][3], _pred(model, recs[k][1], recs[k][2])):10.3f}"
                for k in held))

    print("\n2d. the paper's procedure (load-only and coupled at 2.5 Hz) -> other rates "
          "(rms %, predicted)")
    _, u, F, y = recs["confounded"]
    rows = {"voltage-only PI (coupled samples)": fit("pi", u, y).model_}
    for h, name in (("rdpi", "RDPI H1"), ("pi", "classical H1")):
        rows[f"{name} from 2.5 Hz"] = fit_crpi_separate(volt, load, (u, F, y), dt=TS,
                                                        h1=h).model_

    def vrec(name):  # a voltage-only recording from rest, each from its own zero state
        return Recording(recs[name][1], recs[name][3], TS, 0, "zero", name)

    for label, names in (("1 + 2.5 Hz", ("voltage_f1", "voltage")),
                         ("2.5 + 5 Hz", ("voltage", "voltage_f5"))):
        for how in ("auto", "none"):
            res = fit_crpi_separate([vrec(n) for n in names], load, (u, F, y), dt=TS,
                                    rate_ridge=how)
            rows[f"RDPI H1 from {label}, {how}"] = res.model_
            if how == "auto":
                print(f"   H1 from {label}: {res.diagnostics['H1_recordings']}")
    print("   " + " " * 34 + "".join(f"{f:>8g} Hz" for f, _ in RATES))
    for label, model in rows.items():
        print(f"   {label:34s}" + "".join(
            f"{_rms(recs[k][3], _pred(model, recs[k][1], recs[k][2])):11.3f}"
            for k in (f"rate_{f:g}" for f, _ in RATES)))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/twin_recs"))
