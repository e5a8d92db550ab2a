"""Compiled closed loop: DEA twin + the two-level controller in one kernel, explicit state.

The controller part implements the structure of :mod:`hystctl.controllers.base` once for every
kind (linear map, feedforward model evaluated or inverted, PI with conditional integration,
clipping to the limits); the plant part is the twin of :mod:`hystctl.plants.dea_twin` (its
open-loop response runs through the same kernel with ``drive=True``). Operator maths is reused,
never copied: :func:`hystctl.operators.one_sided_step` / :func:`~hystctl.operators.play_step`
and :func:`hystctl.inverse.kernels.solve_step`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.inverse.kernels import solve_step
from hystctl.operators import one_sided_step, play_step

__all__ = ["closed_loop"]


@njit(cache=True)
def closed_loop(
    r_mm, noise, sigma, y_range_p, ps, cs,
    p_r, p_a, p_g1, p_g2, p_g3, ad, bd, c, p_u_min, p_u_max, p_u_zero, p_u_span,
    ff_mode, ff_r, ff_a, ff_g1, ff_g2, ff_g3, ff_one_sided, ff_in_bias,
    lin_gain, lin_offset, use_pi, kp, ki, dt, u_min, u_max, u_zero, u_span, y_zero, y_range,
    drive,
):
    """Run the twin under the controller for ``len(r_mm)`` samples.

    Per sample ``k``: measure ``y(k) = y_range_p (C x(k) + sigma n(k))`` [mm], compute
    ``u(k)`` [kV] from ``r(k)`` and ``y(k)`` (the structure of
    :mod:`hystctl.controllers.base`), apply it for one sample (the twin step of
    :mod:`hystctl.plants.dea_twin`). With ``drive=True`` there is no controller: ``r_mm`` is
    the applied voltage in kV (the twin's open-loop response, :meth:`DEATwin.respond`).

    Both steps are written out in the loop body rather than called: per-call reference
    counting of a dozen array arguments cost more than the steps themselves.

    ``ps`` layout: ``[x_c, p, p', h_prev, s_1..s_m]``; ``cs``: ``[I, v_ff_prev, s_1..s_m]``.

    Returns
    -------
    u, y : ndarray, shape (n,)
        Command in kV and measurement in mm.
    ps, cs : ndarray
        Final plant and controller states (copies; inputs are not modified).
    """
    n = r_mm.shape[0]
    u = np.empty(n)
    y = np.empty(n)
    ps = ps.copy()
    cs = cs.copy()
    s = ps[4:].copy()
    sf = cs[2:].copy()
    x0 = ps[0]
    x1 = ps[1]
    x2 = ps[2]
    h = ps[3]
    integral = cs[0]
    v_ff = cs[1]
    vmin = (u_min - u_zero) / u_span
    vmax = (u_max - u_zero) / u_span
    m_ff = ff_r.shape[0]
    for k in range(n):
        # sensor: y(k) before u(k) acts
        ym = y_range_p * (c[0] * x0 + c[1] * x1 + c[2] * x2 + sigma * noise[k])
        if drive:
            uk = r_mm[k]
        else:
            # controller: v = lin_gain r_n + lin_offset + FF(r_n) + kp e + I
            r_n = (r_mm[k] - y_zero) / y_range
            ff = 0.0
            if ff_mode == 1:
                xf = r_n - ff_in_bias
                acc = 0.0
                for j in range(m_ff):
                    if ff_one_sided:
                        sj = one_sided_step(xf, ff_r[j], sf[j])
                    else:
                        sj = play_step(xf, ff_r[j], sf[j])
                    sf[j] = sj
                    acc += ff_a[j] * sj
                ff = ff_g1 * xf * xf * xf + ff_g2 * xf + ff_g3 + acc
            elif ff_mode == 2:
                v_ff = solve_step(
                    r_n, v_ff, ff_r, ff_a, ff_g1, ff_g2, ff_g3, sf, ff_one_sided, 1.0
                )
                ff = v_ff + ff_in_bias
            v = lin_gain * r_n + lin_offset + ff
            if use_pi:
                e = r_n - (ym - y_zero) / y_range
                i_new = integral + ki * dt * e
                vt = v + kp * e + i_new
                if (vt > vmax and e > 0.0) or (vt < vmin and e < 0.0):
                    # conditional integration: hold the integral against a saturated actuator
                    i_new = integral
                    vt = v + kp * e + i_new
                integral = i_new
                v = vt
            uk = min(max(u_zero + u_span * v, u_min), u_max)
        # twin: saturate, h with MPIM(h) = V_n (exact inverse), ZOH creep + mode
        uc = min(max(uk, p_u_min), p_u_max)
        h = solve_step((uc - p_u_zero) / p_u_span, h, p_r, p_a, p_g1, p_g2, p_g3, s, True, 1.0)
        n0 = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * h
        n1 = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * h
        n2 = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * h
        x0 = n0
        x1 = n1
        x2 = n2
        u[k] = uk
        y[k] = ym
    ps[0] = x0
    ps[1] = x1
    ps[2] = x2
    ps[3] = h
    ps[4:] = s
    cs[0] = integral
    cs[1] = v_ff
    cs[2:] = sf
    return u, y, ps, cs
