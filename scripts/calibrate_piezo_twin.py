"""Calibrate the piezo twin against the piezo paper's Fig. 4a and Table 2 (docs/piezo_twin.md).

Targets, read from the paper (um, V):

* Fig. 4a: the loop *lengths* 50, 42, 30 V and maximum *widths* 7, 9, 15 um of ``u = 50
  sin(2 pi f t)``, ``0 <= t < T/2``, at 10, 100, 200 Hz. One half-sine from rest does not
  close at 100 and 200 Hz (the amplifier's lag leaves the applied voltage far above its start
  when the command returns to 0), so its branches overlap on a few volts only; the twin is
  measured on *steady loops* instead: the half-sine repeated (:data:`REPEATS` times), the
  last period, from the applied voltage's minimum, closed (length = the applied voltage's
  extent, width = the largest gap between the branches over the whole closed loop);
* the 2.5 Hz loop: Table 2's classical PI on the identification input ``u = 50 sin(5 pi t)``,
  ``0 <= t < 0.2`` s, from rest (computed from Table 2 here, not typed), every 2.5 ms: the
  paper fitted that PI to its measured loop (mean error 0.82 um, Fig. 5), so it stands for the
  loop's shape, its peak (44.53 um) and its end value (1.21 um) among it. Each point weighs
  ``1 / sqrt(n / 2)``, so the loop counts as two targets beside Fig. 4a's six.

Eight parameters: the amplifier cutoff, the voltage stage's reversible gain
``d`` and its Preisach density (``hyst_gain``, ``hyst_width``, ``hyst_centre``,
``hyst_spread``, :func:`hystctl.plants.piezo_twin.preisach_density`), the mechanical mode's
frequency and damping, by least squares on log-parameters from the defaults. Everything
else (load, coupling, creep, noise, limits) is a documented prior
(:data:`hystctl.plants.piezo_twin.PRIORS`), not fitted. Noise is off while calibrating.

Usage::

    .venv/bin/python scripts/calibrate_piezo_twin.py            # fit (about a minute)
    .venv/bin/python scripts/calibrate_piezo_twin.py --check    # the defaults' figures only

Both check that the defaults of :class:`~hystctl.plants.piezo_twin.PiezoTwin` reproduce the
figures documented in ``docs/piezo_twin.md`` (:data:`DOCUMENTED`; after a fit, the fitted
twin's figures) and exit with status 1 when a number moved.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np
from scipy.optimize import least_squares

from hystctl.metrics.loops import last_closed_loop, loop_length, loop_width, loop_widths
from hystctl.models import PIModel
from hystctl.plants.piezo_twin import TABLE2_PI, PiezoTwin
from hystctl.report.piezo.paper import FIG4A

DT = 1e-4
REPEATS = 4
NAMES = ("amp_hz", "d", "hyst_gain", "hyst_width", "hyst_centre", "hyst_spread", "mode_hz",
         "mode_zeta")

#: the figures docs/piezo_twin.md prints for the defaults (checked to DOC_TOL)
DOCUMENTED = {"len_10": 49.14, "len_100": 40.50, "len_200": 31.14, "width_10": 6.71,
              "width_100": 9.02, "width_200": 14.95, "peak": 43.99, "end": 0.56,
              "width_2.5": 6.74, "loop_mean": 0.598, "lag_ms": 0.483}
DOC_TOL = {"len": 0.02, "width": 0.01, "peak": 0.01, "end": 0.01, "width_2.5": 0.01,
           "loop_mean": 0.002, "lag_ms": 0.001}


def identification_input() -> np.ndarray:
    """``u = 50 sin(5 pi t)`` on ``[0, 0.2)`` s (Table 2's identification input)."""
    return 50.0 * np.sin(5 * np.pi * np.arange(2000) * DT)


def table2_targets() -> tuple[float, float]:
    """Peak and end value of Table 2's classical PI on the identification input, um."""
    z = table2_loop()
    return float(z.max()), float(z[-1])


def applied(twin: PiezoTwin, u: np.ndarray) -> np.ndarray:
    """The amplifier's output ``v(k)`` before ``u(k)`` acts (as ``z(k)``), exact."""
    a = twin.amp_coefficient(DT)
    v = np.empty(u.size)
    vk = 0.0
    for k in range(u.size):
        v[k] = vk
        vk = a * vk + (1 - a) * u[k]
    return v


def steady_loop(twin: PiezoTwin, f: float, amp: float = 50.0, repeats: int = REPEATS):
    """The last period of ``amp sin(2 pi f t)`` on ``[0, T/2)`` repeated: ``(v, z)`` from the
    applied voltage's minimum to the next, closed."""
    n = int(round(0.5 / f / DT))
    u = np.tile(amp * np.sin(2 * np.pi * f * np.arange(n) * DT), repeats)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT)
    return last_closed_loop(applied(twin, u), y[:, 0], n)


def closed_width(v: np.ndarray, z: np.ndarray) -> float:
    """The largest gap between the branches of a closed loop that starts at its minimum."""
    _, gap = loop_widths(v, z)
    return float(np.max(np.abs(gap)))


def figures(twin: PiezoTwin) -> dict:
    """Fig. 4a's lengths and widths (steady loops), the identification input's peak, end
    value and width (from rest, as Table 2's fit sees it), the twin's lag [ms]."""
    out = {}
    for f in FIG4A:
        v, z = steady_loop(twin, f)
        out[f"len_{f:g}"], out[f"width_{f:g}"] = loop_length(v), closed_width(v, z)
    u = identification_input()
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT)
    out["peak"], out["end"] = float(y[:, 0].max()), float(y[-1, 0])
    out["width_2.5"] = loop_width(applied(twin, u), y[:, 0])
    out["loop_mean"] = float(np.mean(np.abs(y[1:, 0] - table2_loop()[:-1])))
    out["lag_ms"] = 1e3 * lag(twin)
    return out


def lag(twin: PiezoTwin) -> float:
    """The twin's first-order lag in s: amplifier ``1 / (2 pi f)`` plus mode ``2 zeta / w``."""
    s = 0.0 if twin.amp_hz is None else 1.0 / (2 * np.pi * twin.amp_hz)
    if twin.mode_hz is not None:
        s += 2.0 * twin.mode_zeta / (2 * np.pi * twin.mode_hz)
    return s


#: every how many samples the 2.5 Hz loop is compared with Table 2's PI (2.5 ms)
EVERY = 25


def table2_loop() -> np.ndarray:
    """Table 2's classical PI on the identification input, um, shape (2000,)."""
    z, _ = PIModel(thresholds=TABLE2_PI[0], weights=TABLE2_PI[1]).predict(
        identification_input())
    return z


def residuals(x, base, z_pi):
    twin = dataclasses.replace(base, **dict(zip(NAMES, np.exp(x), strict=True)))
    fig = figures(twin)
    r = []
    for f, (length, width) in FIG4A.items():
        r += [(fig[f"len_{f:g}"] - length) / 2.0, fig[f"width_{f:g}"] - width]
    u = identification_input()
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT)
    # the twin measures z(k + 1) after u(k), the PI model z(k) from u(k)
    d = (y[1:, 0] - z_pi[:-1])[::EVERY]
    return np.array(r + list(d / np.sqrt(d.size / 2)))


def check(fig: dict) -> list[str]:
    """The documented figures that moved (:data:`DOCUMENTED`, :data:`DOC_TOL`)."""
    moved = []
    for key, want in DOCUMENTED.items():
        tol = DOC_TOL.get(key, DOC_TOL.get(key.split("_")[0]))
        if abs(fig[key] - want) > tol:
            moved.append(f"{key}: {fig[key]:.3f}, documented {want:g} (+-{tol:g})")
    return moved


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only the defaults' figures")
    args = ap.parse_args()
    base = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    peak, end = table2_targets()
    if not args.check:
        x0 = np.log([getattr(base, n) for n in NAMES])
        res = least_squares(residuals, x0, args=(base, table2_loop()), diff_step=1e-3,
                            max_nfev=300)
        fitted = dict(zip(NAMES, np.exp(res.x), strict=True))
        print("fitted:", ", ".join(f"{k} = {v:.6g}" for k, v in fitted.items()),
              f"(cost {res.cost:.3g}, {res.nfev} evaluations)")
        base = dataclasses.replace(base, **fitted)
    fig = figures(base)
    print("| f [Hz] | length ours [V] | length paper | max width ours [um] | width paper |")
    print("|---|---|---|---|---|")
    for f, (length, width) in FIG4A.items():
        print(f"| {f:g} | {fig[f'len_{f:g}']:.1f} | {length:g} | {fig[f'width_{f:g}']:.2f} | "
              f"{width:g} |")
    print(f"50 V, 2.5 Hz from rest: peak {fig['peak']:.2f} um (Table 2's PI {peak:.2f}), end "
          f"{fig['end']:.2f} um (Table 2's PI {end:.2f}); max width {fig['width_2.5']:.2f} um "
          "(Table 2's PI "
          f"{loop_width(identification_input(), table2_loop()):.2f}); mean |twin - "
          "Table 2's PI| over the loop "
          f"{fig['loop_mean']:.3f} um; lag of amplifier and mode {fig['lag_ms']:.3f} ms")
    moved = check(fig)
    if moved:
        print("MOVED from docs/piezo_twin.md:\n  " + "\n  ".join(moved))
        return 1
    print("as documented in docs/piezo_twin.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
