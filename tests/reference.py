"""Plain-Python transcriptions of the papers' models: the independent references of the tests.

One sample at a time, lists and ``max``/``min`` only, no hystctl code: a test that compares
hystctl against these compares it with the equations, not with itself.
"""

from __future__ import annotations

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
