"""Calibrate the piezo twin against the piezo paper's Fig. 4a and Table 2 (docs/piezo_twin.md).

Targets (read from the paper, in its units): the loop *lengths* 50, 42, 30 V and maximum
*widths* 7, 9, 15 um of Fig. 4a (``u = 50 sin(2 pi f t)``, ``0 <= t < T/2``, at 10, 100,
200 Hz), and the peak 44.5 um of the 50 V, 2.5 Hz loop (Table 2's classical PI model
gives 44.53 for the identification input ``u = 50 sin(5 pi t)``). Seven parameters, seven
targets: the amplifier cutoff, the Bouc–Wen voltage stage (d, alpha, beta, gamma) and the
mechanical mode (frequency, damping), by least squares on log-parameters (gamma = beta
tanh(x), so that beta > |gamma|) from DESIGN.md's reading (amplifier ~150 Hz). Everything else
(load, coupling, creep, noise) is a prior, not fitted. Noise is off while calibrating.

Usage::

    .venv/bin/python scripts/calibrate_piezo_twin.py            # fit (a few seconds)
    .venv/bin/python scripts/calibrate_piezo_twin.py --check    # the defaults' figures only
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from scipy.optimize import least_squares

from hystctl.loopgeometry import loop_length, loop_width
from hystctl.plants.piezo_twin import PiezoTwin

DT = 1e-4
FIG4A = {10.0: (50.0, 7.0), 100.0: (42.0, 9.0), 200.0: (30.0, 15.0)}  # f: (length V, width)
PEAK = 44.5
NAMES = ("amp_hz", "d", "alpha", "beta", "gamma", "mode_hz", "mode_zeta")


def half_sine(twin: PiezoTwin, f: float, amp: float = 50.0):
    """Applied voltage v [V] and displacement z for ``amp sin(2 pi f t)`` on ``[0, T/2)``."""
    n = int(round(0.5 / f / DT))
    u = amp * np.sin(2 * np.pi * f * np.arange(n) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros(n)]), DT)
    a = twin.amp_coefficient(DT)
    v = np.empty(n)
    vk = 0.0
    for k in range(n):  # the amplifier alone (linear, exact): v(k) before u(k) acts, as z(k)
        v[k] = vk
        vk = a * vk + (1 - a) * u[k]
    return v, y[:, 0]


def figures(twin: PiezoTwin) -> dict:
    """``{f: (length, max width)}`` of Fig. 4a and the 2.5 Hz loop's ``peak``, ``width``."""
    out = {}
    for f in FIG4A:
        v, z = half_sine(twin, f)
        out[f] = (loop_length(v), loop_width(v, z))
    v, z = half_sine(twin, 2.5)
    out["peak"] = float(z.max())
    out["width"] = loop_width(v, z)
    return out


def params(x) -> dict:
    p = dict(zip(NAMES, np.exp(x), strict=True))
    p["gamma"] = p["beta"] * float(np.tanh(x[NAMES.index("gamma")]))
    return p


def residuals(x, base):
    fig = figures(dataclasses.replace(base, **params(x)))
    r = []
    for f, (length, width) in FIG4A.items():
        r += [(fig[f][0] - length) / 2.0, fig[f][1] - width]
    r.append((fig["peak"] - PEAK) / 2.0)
    return np.array(r)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only print the defaults' figures")
    args = ap.parse_args()
    base = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    if not args.check:
        x0 = np.log([150.0, 1.0, 0.4, 0.02, 1.0, 500.0, 0.3])
        x0[NAMES.index("gamma")] = 0.3
        res = least_squares(residuals, x0, args=(base,), diff_step=1e-3, max_nfev=400)
        fitted = params(res.x)
        print("fitted:", ", ".join(f"{k} = {v:.6g}" for k, v in fitted.items()),
              f"(cost {res.cost:.3g}, {res.nfev} evaluations)")
        base = dataclasses.replace(base, **fitted)
    fig = figures(base)
    print("| f [Hz] | length ours [V] | length paper | max width ours | width paper |")
    print("|---|---|---|---|---|")
    for f, (length, width) in FIG4A.items():
        print(f"| {f:g} | {fig[f][0]:.1f} | {length:g} | {fig[f][1]:.2f} | {width:g} |")
    print(f"50 V, 2.5 Hz loop: peak {fig['peak']:.2f} (target {PEAK:g}), max width "
          f"{fig['width']:.2f} (a prediction; Table 2's PI: 5.10)")


if __name__ == "__main__":
    main()
