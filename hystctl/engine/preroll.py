"""The pre-roll: bring the plant to the reference's first value before a run starts.

Before the recorded run the run's own controller tracks a reference that ramps from where the
plant is to ``r(0)`` (half-cosine, ``ramp`` s) and holds it (``hold`` s)
(:class:`hystctl.spec.schema.PrerollSpec`), so the run has no start-up step. A simulated run
pre-rolls here (:func:`preroll`: its samples are not written, ``meta.json`` says what was
done); a rig is paced through the same reference (:func:`preroll_reference` from the measured
``y(0)``, :mod:`hystctl.rig.session`).
"""

from __future__ import annotations

import numpy as np

from hystctl.loop import LoopState, simulate
from hystctl.noise import derive_seed

__all__ = ["preroll", "preroll_reference"]


def preroll(plant, controller, r, dt: float, *, ramp: float, hold: float, exo=None, seed=0):
    """Bring the plant to ``r[0]`` before a run (module docstring).

    Parameters
    ----------
    plant, controller
        The run's parts (the controller's state is carried into the run).
    r : ndarray, shape (n,)
        The run's reference in plant units.
    dt : float
        Sample time [s].
    ramp, hold : float
        Seconds of the half-cosine ramp and of the hold at ``r[0]``.
    exo : dict, optional
        The run's signals of the inputs the controller does not command; held at their first
        value.
    seed : int
        The run's noise seed; the pre-roll's own noise is seeded ``derive_seed(seed, 2)``.

    Returns
    -------
    state : hystctl.loop.LoopState or None
        The state at the end of the pre-roll, restarted at sample 0 with the run's own seed
        (the recorded run sees exactly the noise it would see without a pre-roll); None when
        the pre-roll has no samples.
    info : dict
        For ``meta.json``: ramp, hold, samples, seed, the output and error at the end.
    """
    exo_all = dict(exo or {})
    pre = preroll_reference(plant, r, dt, ramp=ramp, hold=hold)
    if pre.size == 0:
        return None, {"ramp_s": 0.0, "hold_s": 0.0, "samples": 0}
    r0 = float(r[0])
    held = {name: np.full(pre.size, float(v[0])) for name, v in exo_all.items()}
    pre_seed = derive_seed(seed, 2)
    # a controller with preview sees the run's first reference after the pre-roll's last
    res, st = simulate(plant, controller, pre, dt, seed=pre_seed, state=None,
                       exo=held or None,
                       ahead=np.asarray(r[:max(int(controller.preview), 1)], dtype=float))
    y_end = float(res.outputs[controller.references[0]][-1])
    info = {"ramp_s": float(ramp), "hold_s": float(hold),
            "samples": int(pre.size), "seed": int(pre_seed), "reference_start": r0,
            "output_at_end": y_end, "error_at_end": r0 - y_end}
    n_hold = int(round(hold / dt))  # as preroll_reference counts them
    if n_hold:
        # the mean over the hold tells a steady offset from a transient
        y_hold = np.asarray(res.outputs[controller.references[0]][-n_hold:], dtype=float)
        info["error_hold_mean"] = float(np.mean(r0 - y_hold))
    return LoopState(st.plant, st.controller, 0, int(seed), st.u_last), info


def preroll_reference(plant, r, dt: float, *, ramp: float, hold: float,
                      rest: float | None = None) -> np.ndarray:
    """The pre-roll's reference: a half-cosine from ``rest`` to ``r[0]`` in ``ramp`` s, then
    ``r[0]`` for ``hold`` s (shape (n_ramp + n_hold,), output units).

    ``rest`` is where the plant's tracked output starts: by default the simulated plant's
    output at rest (its initial state, no noise); a rig gives its measured ``y(0)``.
    """
    n_ramp = int(round(ramp / dt))
    n_hold = int(round(hold / dt))
    if n_ramp + n_hold == 0:
        return np.zeros(0)
    if rest is None:
        rest = float(np.asarray(plant.output(plant.initial_state(),
                                             np.zeros(max(plant.n_noise, 1))))[0])
    r0 = float(r[0])
    k = np.arange(n_ramp)
    rise = rest + (r0 - rest) * 0.5 * (1.0 - np.cos(np.pi * k / max(n_ramp, 1)))
    return np.concatenate([rise, np.full(n_hold, r0)])
