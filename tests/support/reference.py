"""Plain-Python transcriptions of the papers' models: the independent references of the tests.

One sample at a time, lists and ``max``/``min`` only, no hystctl code: a test that compares
hystctl against these compares it with the equations, not with itself.
"""

from __future__ import annotations

import math

import numpy as np


def plain_pi(u, r, w, bias=0.0, input_bias=0.0, state=None):
    """Piezo eqs. (4)-(5): ``sum_i w_i p_{r_i}[u - input_bias] + bias``; zero state by default."""
    s = [0.0] * len(r) if state is None else list(state)
    out = []
    for uk in u:
        v = uk - input_bias
        acc = bias
        for i, ri in enumerate(r):
            s[i] = max(v - ri, min(v + ri, s[i]))
            acc += w[i] * s[i]
        out.append(acc)
    return np.array(out)


def plain_mpim(y, r, a, g):
    """DEA eqs. (3)-(4): ``g1 y^3 + g2 y + g3 + sum_i a_i F_{r_i}[y]``, zero initial state."""
    s = [0.0] * len(r)
    out = []
    for yk in y:
        acc = g[0] * yk**3 + g[1] * yk + g[2]
        for i, ri in enumerate(r):
            s[i] = max(yk - ri, min(yk, s[i]))
            acc += a[i] * s[i]
        out.append(acc)
    return np.array(out)


def plain_rdpi(u, r, k, a, bias, dt, tau=0.0):
    """Piezo eq. (6): weights ``k_i du/dt + a_i``; du/dt a causal (filtered) backward difference.

    The rate is 0 at the first sample; ``tau`` is the first-order filter's time constant [s].
    """
    s = [0.0] * len(r)
    alpha = dt / (tau + dt)
    out = []
    d = 0.0
    for n, uk in enumerate(u):
        if n:
            d = d + alpha * ((uk - u[n - 1]) / dt - d)
        acc = bias
        for i, ri in enumerate(r):
            s[i] = max(uk - ri, min(uk + ri, s[i]))
            acc += (k[i] * d + a[i]) * s[i]
        out.append(acc)
    return np.array(out)


def plain_gpi(u, r, w, c, bias=0.0):
    """Generalized PI, eq. G1: ``sum_j c_j u^j + bias + sum_i w_i p_{r_i}[u]``, zero state."""
    s = [0.0] * len(r)
    out = []
    for uk in u:
        acc = bias + sum(cj * uk ** (j + 1) for j, cj in enumerate(c))
        for i, ri in enumerate(r):
            s[i] = max(uk - ri, min(uk + ri, s[i]))
            acc += w[i] * s[i]
        out.append(acc)
    return np.array(out)


def plain_preisach(u, lo, hi, rows, bias=0.0, transition=1.0):
    """Discrete Preisach, eqs. P1-P3: hysteron ``(i, j)`` switches up in band ``i`` and down in
    band ``j`` of ``len(rows)`` bands over ``[lo, hi]``; demagnetized at 0 to start.

    With ``transition = 0`` the hysterons are written as ideal relays (on at ``u >= alpha``,
    off at ``u < beta``, held between), not through the ramp.
    """
    K = len(rows)
    h = (hi - lo) / K
    L = [lo + (i + 0.5) * h for i in range(K)]

    def ramp(x, centre):
        v = (x - centre) / (transition * h) + 0.5
        return min(max(v, 0.0), 1.0)

    if transition == 0.0:
        g = [[1.0 if (L[i] + L[j]) / 2 < 0.0 else 0.0 for j in range(i + 1)] for i in range(K)]
    else:
        g = [[ramp(0.0, (L[i] + L[j]) / 2) for j in range(i + 1)] for i in range(K)]
    out = []
    for x in u:
        acc = bias
        for i in range(K):
            for j in range(i + 1):
                if transition == 0.0:
                    if x >= L[i]:
                        g[i][j] = 1.0
                    elif x < L[j]:
                        g[i][j] = 0.0
                else:
                    g[i][j] = max(ramp(x, L[i]), min(ramp(x, L[j]), g[i][j]))
                acc += rows[i][j] * g[i][j]
        out.append(acc)
    return np.array(out)


def plain_bouc_wen(u, kx, kw, rho, sigma, n, bias=0.0, substeps=1):
    """Bouc-Wen, normalized form (eq. B2) as written by Ikhouane and Rodellar:
    ``dw/du = rho (1 - sigma sgn(du) |w|^(n-1) w + (sigma - 1) |w|^n)``, RK4 with ``substeps``
    steps per sample, ``w`` clipped to [-1, 1], starting from ``u = 0, w = 0``."""
    def f(w, s):
        a = abs(w)
        return rho * (1.0 - sigma * s * a ** (n - 1.0) * w + (sigma - 1.0) * a ** n)

    u_prev, w = 0.0, 0.0
    out = []
    for uk in u:
        du = uk - u_prev
        if du != 0.0:
            s = 1.0 if du > 0 else -1.0
            hh = du / substeps
            for _ in range(substeps):
                k1 = f(w, s)
                k2 = f(w + 0.5 * hh * k1, s)
                k3 = f(w + 0.5 * hh * k2, s)
                k4 = f(w + hh * k3, s)
                w = min(max(w + hh * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0, -1.0), 1.0)
        u_prev = uk
        out.append(kx * uk + kw * w + bias)
    return np.array(out)


def reversal_input(seed, lo, hi, n_reversals=60, per_unit=20.0, *, start=None):
    """A random walk between ``lo`` and ``hi`` with minor loops: ``lo -> hi -> lo``, then
    ``n_reversals`` random turning points, sampled ``per_unit`` samples per input unit."""
    rng = np.random.default_rng(seed)
    pts = [lo if start is None else start, hi, lo]
    pts += list(rng.uniform(lo, hi, n_reversals))
    segs = [np.linspace(a, b, max(2, int(abs(b - a) * per_unit)))[1:]
            for a, b in zip(pts[:-1], pts[1:], strict=True)]
    return np.concatenate([[pts[0]], *segs])


def plain_lugre(x, p, st, dt):
    """LuGre friction (L1)-(L3) in plain Python (exact step of the linear bristle equation per
    sample); ``p`` the parameters by name, ``st = (x_prev, z)``."""
    xp, z = st
    out = []
    for xk in x:
        v = (xk - xp) / dt
        zdot = 0.0
        if v != 0.0:
            g = p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2))
            c = p["sigma0"] * abs(v) / g
            zss = math.copysign(g / p["sigma0"], v)
            z = zss + (z - zss) * math.exp(-c * dt)
            zdot = v - c * z
        xp = xk
        out.append(p["sigma0"] * z + p["sigma1"] * zdot + p["sigma2"] * v + p["bias"])
    return np.array(out)
