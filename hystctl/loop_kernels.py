"""Compiled closed loop: DEA twin + the two-level controller in one kernel, explicit state.

The controller part implements the structure of :mod:`hystctl.controllers.base` once for every
kind (linear map, feedforward model evaluated or inverted, PI with conditional integration,
clipping to the limits); the plant part is :func:`hystctl.plants.dea_twin.twin_step`. Operator
maths is reused, never copied: :func:`hystctl.operators.one_sided_step` /
:func:`~hystctl.operators.play_step` and :func:`hystctl.inverse.kernels.solve_step`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.inverse.kernels import solve_step
from hystctl.operators import one_sided_step, play_step
from hystctl.plants.dea_twin import twin_output, twin_step

__all__ = ["controller_step", "closed_loop"]


@njit(inline="always", cache=True)
def controller_step(
    r_mm, y_mm, cs, sf, ff_mode, ff_r, ff_a, ff_g1, ff_g2, ff_g3, ff_one_sided, ff_in_bias,
    lin_gain, lin_offset, use_pi, kp, ki, dt, u_min, u_max, u_zero, u_span, y_zero, y_range,
):
    """One controller sample: ``r``, ``y`` in mm -> ``u`` in kV; advances ``cs`` in place.

    ``cs[0:2]`` holds ``[I, v_ff_prev]`` and ``sf`` the feedforward operator states (together
    the layout of :meth:`Controller.get_state`).
    """
    r_n = (r_mm - y_zero) / y_range
    ff = 0.0
    if ff_mode == 1:
        x = r_n - ff_in_bias
        acc = 0.0
        for j in range(ff_r.shape[0]):
            if ff_one_sided:
                sj = one_sided_step(x, ff_r[j], sf[j])
            else:
                sj = play_step(x, ff_r[j], sf[j])
            sf[j] = sj
            acc += ff_a[j] * sj
        ff = ff_g1 * x * x * x + ff_g2 * x + ff_g3 + acc
    elif ff_mode == 2:
        x = solve_step(
            r_n, cs[1], ff_r, ff_a, ff_g1, ff_g2, ff_g3, sf, ff_one_sided, 1.0
        )
        cs[1] = x
        ff = x + ff_in_bias
    v = lin_gain * r_n + lin_offset + ff
    if use_pi:
        e = r_n - (y_mm - y_zero) / y_range
        integral = cs[0] + ki * dt * e
        vt = v + kp * e + integral
        vmin = (u_min - u_zero) / u_span
        vmax = (u_max - u_zero) / u_span
        if (vt > vmax and e > 0.0) or (vt < vmin and e < 0.0):
            integral = cs[0]
            vt = v + kp * e + integral
        cs[0] = integral
        v = vt
    return min(max(u_zero + u_span * v, u_min), u_max)


@njit(cache=True)
def closed_loop(
    r_mm, noise, sigma, y_range_p, ps, cs,
    p_r, p_a, p_g1, p_g2, p_g3, ad, bd, c, p_u_min, p_u_max, p_u_zero, p_u_span,
    ff_mode, ff_r, ff_a, ff_g1, ff_g2, ff_g3, ff_one_sided, ff_in_bias,
    lin_gain, lin_offset, use_pi, kp, ki, dt, u_min, u_max, u_zero, u_span, y_zero, y_range,
):
    """Run the twin under the controller for ``len(r_mm)`` samples.

    Per sample ``k``: measure ``y(k) = y_range_p (C x(k) + sigma n(k))`` [mm], compute
    ``u(k)`` [kV] from ``r(k)`` and ``y(k)``, apply it for one sample.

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
    for k in range(n):
        ym = y_range_p * (twin_output(ps, c) + sigma * noise[k])
        uk = controller_step(
            r_mm[k], ym, cs, sf, ff_mode, ff_r, ff_a, ff_g1, ff_g2, ff_g3, ff_one_sided,
            ff_in_bias, lin_gain, lin_offset, use_pi, kp, ki, dt, u_min, u_max, u_zero,
            u_span, y_zero, y_range,
        )
        twin_step(
            uk, ps, s, p_r, p_a, p_g1, p_g2, p_g3, ad, bd, p_u_min, p_u_max, p_u_zero, p_u_span
        )
        u[k] = uk
        y[k] = ym
    ps[4:] = s
    cs[2:] = sf
    return u, y, ps, cs
