"""What an ideal model of each class scores on the piezo twin's 25 Hz recording, held out.

The recordings of ``scripts/generalization_twin.py`` (the piezo twin, defaults, Ts = 0.1 ms,
``u = 50 (1 - cos 2 pi f t)``, three periods from rest, noise seeds 10, 11, 12 for 2, 5 and
25 Hz) are made again here beside the same twin with its amplifier and mechanical mode
switched off and no noise (its static part: the Preisach voltage stage alone). Every error
is the rms over the 25 Hz recording after its first period, in % of its range, *predicted*:

1. **noise**: the twin itself without noise (the floor of any model);
2. **static**: the twin's own static part, exact (the floor of every rate-independent model);
3. **class floors**: PI, MPIM and RDPI fitted at 2 and 5 Hz on the static part's output (no
   dynamics, no noise; first period of each run not fitted), then run through the twin's
   true amplifier and mode (the floor of a Hammerstein model of that static class);
4. **rdpi on the static part**: the same RDPI scored against the static part at 25 Hz,
   plain least squares and with its slopes shrunk (``rate_ridge``): rate terms fitted where
   there is no rate dependence at all.

Usage: ``.venv/bin/python scripts/generalization_floor.py`` (about half a minute).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from hystctl.identify import Recording, fit_recordings
from hystctl.identify.result import errors
from hystctl.plants.piezo_twin import PiezoTwin

TS = 1e-4
RUNS = ((2.0, 10), (5.0, 11), (25.0, 12))  # frequency (Hz), noise seed: the script's


def record(plant: PiezoTwin, f: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(u, y)``: three periods of ``u = 50 (1 - cos 2 pi f t)`` from rest."""
    t = np.arange(int(round(3 / f / TS))) * TS
    u = 50.0 - 50.0 * np.cos(2 * np.pi * f * t)
    out, _ = plant.respond(np.column_stack([u, np.zeros_like(u)]), TS, seed=seed)
    return u, out[:, 0]


def dynamics(twin: PiezoTwin):
    """The twin's amplifier (before its hysteresis) and its creep + mode stage (after)."""
    a = twin.amp_coefficient(TS)
    ad, bd, c = twin.matrices(TS)

    def amp(u):  # v(k + 1) = a v(k) + (1 - a) u(k); the hysteresis sees v after the update
        return lfilter([1.0 - a], [1.0, -a], u)

    def mode(q):  # y(k) = C x(k), x(k + 1) = Ad x(k) + Bd q(k)
        x, y = np.zeros(3), np.empty(q.size)
        for k in range(q.size):
            y[k] = c @ x
            x = ad @ x + bd * q[k]
        return y

    return amp, mode


def main() -> None:
    twin = PiezoTwin()
    static = PiezoTwin(amp_hz=None, mode_hz=None, noise_std=0.0)
    quiet = PiezoTwin(noise_std=0.0)
    full = {f: record(twin, f, s) for f, s in RUNS}
    bare = {f: record(static, f, s) for f, s in RUNS}
    first = {f: int(round(1 / f / TS)) for f, _ in RUNS}
    u, y = full[25.0]
    w = first[25.0]

    def pct(y_hat, ref=y):
        return errors(ref[w:], y_hat[w:])["rms_pct"]

    print(f"25 Hz held out (range {np.ptp(y[w:]):.2f} um), rms % of range, predicted")
    print(f"  the twin without noise (any model's floor):   {pct(record(quiet, 25.0, 12)[1]):.3f}")
    print(f"  its exact static part (rate-independent floor): {pct(bare[25.0][1]):.3f}")
    amp, mode = dynamics(twin)
    train = [Recording(*bare[f], TS, first[f], "zero", f"{f:g} Hz") for f in (2.0, 5.0)]
    for kind in ("pi", "mpim", "rdpi"):
        res = fit_recordings(kind, train)
        q, _ = res.model_.predict(amp(u), dt=TS)
        print(f"  {kind:4s} class + the true amplifier and mode:   {pct(mode(q)):.3f} "
              f"(fitted on the static part: {res.rms_pct:.3f} in-sample)")
    for how in ("none", "auto"):
        res = fit_recordings("rdpi", train, rate_ridge=how)
        y_hat, _ = res.model_.predict(bare[25.0][0], dt=TS)
        print(f"  rdpi on the static part, rate_ridge={how}: {pct(y_hat, bare[25.0][1]):.3f} "
              f"against the static part at 25 Hz ({res.rms_pct:.3f} in-sample)")


if __name__ == "__main__":
    main()
