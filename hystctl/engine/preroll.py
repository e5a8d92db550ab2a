"""The pre-roll: bring the plant to the reference's first value before a run starts.

Before the recorded run the run's own controller tracks a reference that ramps from where the
plant is to ``r(0)`` (``ramp`` s) and holds it (``hold`` s)
(:class:`hystctl.spec.schema.PrerollSpec`), so the run has no start-up step. The ramp joins the
reference at rest (``join: value``, a half-cosine) or at speed (``join: slope``: it arrives with
the reference's first slope, no hold); :mod:`hystctl.signals.joins` has both shapes. A
simulated run pre-rolls here (:func:`preroll`: its samples are not written, ``meta.json`` says
what was done); a rig is paced through the same reference (:func:`preroll_reference` from the
measured ``y(0)``, :mod:`hystctl.rig.session`).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import SpecError
from hystctl.loop import LoopState, simulate
from hystctl.noise import derive_seed
from hystctl.signals.joins import JoinError, join_exponent, ramp_to

__all__ = ["preroll", "preroll_reference"]


def preroll(plant, controller, r, dt: float, *, ramp: float, hold: float, join: str = "value",
            exo=None, seed=0):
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
        Seconds of the ramp and of the hold at ``r[0]``.
    join : {"value", "slope"}
        How the ramp joins the reference (module docstring).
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
        For ``meta.json``: ramp, hold, join, samples, seed, where the ramp starts (``rest``),
        the output and error at the end (and for ``join: slope`` the slope joined [output
        units / s] and the exponent ``m``).

    Raises
    ------
    SpecError
        ``preroll.<field>: ...``: a pre-roll that cannot join the reference
        (:func:`preroll_reference`).
    """
    exo_all = dict(exo or {})
    pre = preroll_reference(plant, r, dt, ramp=ramp, hold=hold, join=join)
    if pre.size == 0:
        return None, {"ramp_s": 0.0, "hold_s": 0.0, "join": join, "samples": 0}
    r0 = float(r[0])
    held = {name: np.full(pre.size, float(v[0])) for name, v in exo_all.items()}
    pre_seed = derive_seed(seed, 2)
    # a controller with preview sees the run's first reference after the pre-roll's last
    res, st = simulate(plant, controller, pre, dt, seed=pre_seed, state=None,
                       exo=held or None,
                       ahead=np.asarray(r[:max(int(controller.preview), 1)], dtype=float))
    y_end = float(res.outputs[controller.references[0]][-1])
    info = {"ramp_s": float(ramp), "hold_s": float(hold), "join": join,
            "samples": int(pre.size), "seed": int(pre_seed), "rest": float(pre[0]),
            "reference_start": r0,
            "output_at_end": y_end, "error_at_end": r0 - y_end}
    if join == "slope":
        step = float(r[1]) - r0
        info["slope_joined"] = step / dt  # output units / s
        info["exponent"] = join_exponent(float(pre[0]), r0, step, pre.size, dt)
    n_hold = int(round(hold / dt))  # as preroll_reference counts them
    if n_hold:
        # the mean over the hold tells a steady offset from a transient
        y_hold = np.asarray(res.outputs[controller.references[0]][-n_hold:], dtype=float)
        info["error_hold_mean"] = float(np.mean(r0 - y_hold))
    return LoopState(st.plant, st.controller, 0, int(seed), st.u_last), info


def preroll_reference(plant, r, dt: float, *, ramp: float, hold: float,
                      rest: float | None = None, join: str = "value") -> np.ndarray:
    """The pre-roll's reference, shape (n_ramp + n_hold,), output units.

    ``join: value``: a half-cosine from ``rest`` to ``r[0]`` in ``ramp`` s, then ``r[0]`` for
    ``hold`` s. ``join: slope``: the ramp from ``rest`` that arrives at ``r[0]`` with the
    reference's first slope, no hold (:func:`hystctl.signals.joins.ramp_to`).

    ``rest`` is where the plant's tracked output starts: by default the simulated plant's
    output at rest (its initial state, no noise); a rig gives its measured ``y(0)``.

    Raises
    ------
    SpecError
        ``preroll.<field>: ...``: an unknown ``join``, or ``join: slope`` with a hold, without
        a ramp, or with a reference it cannot join from ``rest``.
    """
    if rest is None:
        rest = float(np.asarray(plant.output(plant.initial_state(),
                                             np.zeros(max(plant.n_noise, 1))))[0])
    try:
        return ramp_to(r, dt, ramp=ramp, hold=hold, rest=float(rest), join=join)
    except JoinError as exc:
        raise SpecError(f"preroll.{exc.field}: {exc.message}") from None
