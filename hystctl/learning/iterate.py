"""The learning iterations: run, measure the error, update the table, repeat.

:func:`learn` runs an :class:`~hystctl.controllers.ilc.IterativeLearning` controller in the
compiled loop (:func:`hystctl.loop.simulate`), ``periods`` periods of the reference per
iteration, from the loop state it is given (a pre-rolled plant) and without resetting the
plant between iterations (a periodic reference repeats; the plant is never "put back"). Per
iteration ``j = 0 .. iterations``:

1. run the periods with the table ``u_j`` fixed (``j = 0``: the starting table, zero unless
   one was given: the base controller alone);
2. score the *last* period: ``e_rms``, ``e_m`` (DEA eqs. 6-7, % of the reference's range), as
   the tracking protocol scores its last cycle;
3. average the error over the periods after the first (the first lets the loop settle after
   the update; the average also divides the sensor noise's variance by ``periods - 1``);
4. update (ILC-1) and *project* the table onto the actuator range around the iteration's base
   command: ``u_base + u_{j+1}`` stays within ``[u_min, u_max]`` sample by sample, so the table
   cannot wind up where the actuator saturates (the step clips the sum in any case).

The iterations' noise is seeded per iteration from the run's seed (``derive_seed(seed, 3,
j)``); the loop state is carried, restarting the sample count, as the pre-roll does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import InputError
from hystctl.loop import LoopState, simulate
from hystctl.metrics.tracking import e_m, e_rms
from hystctl.noise import derive_seed

__all__ = ["LearningResult", "learn", "period_samples", "noise_floor_pct"]


@dataclass
class LearningResult:
    """What the iterations did.

    Attributes
    ----------
    e_rms_pct, e_m_pct : ndarray, shape (iterations + 1,)
        Errors of the last period of each iteration (% of the reference's range); entry 0 is
        the starting table's (the base controller alone when it starts from zero).
    tables : ndarray, shape (iterations + 1, N)
        The table used in each iteration (command units, kV); the last row is the result.
    table : ndarray, shape (N,)
        The learned table: the update after the last iteration when ``update_last``, else
        the last row of ``tables``.
    u_max_pct : ndarray
        Largest ``|table|`` of each iteration in % of the actuator range.
    clipped : ndarray of int
        Samples of each iteration's last period where the command was at a limit.
    state : LoopState
        The loop state after the last iteration (the recorded run continues from it).
    noise_floor_pct : float or None
        The e_rms the sensor noise alone gives (:func:`noise_floor_pct`).
    """

    e_rms_pct: np.ndarray
    e_m_pct: np.ndarray
    tables: np.ndarray
    table: np.ndarray
    u_max_pct: np.ndarray
    clipped: np.ndarray
    state: object = None
    noise_floor_pct: float | None = None
    info: dict = field(default_factory=dict)

    def to_pandas(self):
        """One row per iteration: ``iteration, e_rms_pct, e_m_pct, table_max_pct, clipped``."""
        import pandas as pd

        return pd.DataFrame({"iteration": np.arange(self.e_rms_pct.size),
                             "e_rms_pct": self.e_rms_pct, "e_m_pct": self.e_m_pct,
                             "table_max_pct": self.u_max_pct, "clipped": self.clipped})

    def best(self) -> tuple[int, float]:
        """``(iteration, e_rms_pct)`` of the smallest e_rms."""
        i = int(np.argmin(self.e_rms_pct))
        return i, float(self.e_rms_pct[i])


def period_samples(frequency: float, dt: float) -> int:
    """Samples per period of a reference at ``frequency`` Hz; it must be a whole number."""
    if not (frequency and np.isfinite(frequency) and frequency > 0):
        raise InputError("ilc: learning needs a periodic reference with a frequency > 0 Hz")
    n = 1.0 / (frequency * dt)
    k = int(round(n))
    if abs(n - k) > 1e-6 * n or k < 4:
        raise InputError(f"ilc: a {frequency:g} Hz reference has {n:.6g} samples per period at "
                         f"dt = {dt:g} s; learning needs a whole number of samples per period "
                         "(choose a frequency whose period is a multiple of dt)")
    return k


def noise_floor_pct(plant, r_period: np.ndarray) -> float | None:
    """e_rms [%] of a perfect tracker measured by the plant's noisy sensor, or None.

    ``sigma y_range / (max r - min r)`` for a plant with ``noise_std`` (fraction of
    ``y_range``) and ``y_range`` (the DEA twin): the sensor noise enters the measured error
    one to one, whatever the controller.
    """
    sigma = getattr(plant, "noise_std", None)
    yr = getattr(plant, "y_range", None)
    span = float(np.ptp(r_period))
    if sigma is None or yr is None or not span > 0:
        return None
    return 100.0 * float(sigma) * float(yr) / span


def learn(plant, ilc, law, r_period, dt: float, *, seed: int, state=None,
          on_iteration: Callable[[int, float], None] | None = None) -> LearningResult:
    """Learn the table of ``ilc`` over its iterations (module docstring).

    Parameters
    ----------
    plant : Plant
    ilc : IterativeLearning
        Its table is replaced by the learned one.
    law : LearningLaw or None
        The update (ILC-1), for ``N = r_period.size`` (None with no iterations: a replay).
    r_period : ndarray, shape (N,)
        One period of the reference in the plant's output units (mm), starting at phase 0.
    dt : float
        Sample time in s.
    seed : int
        The run's seed (each iteration's noise is derived from it).
    state : LoopState, optional
        Where the loop stands (after a pre-roll); default at rest. Its controller phase must be
        0 (the start of a period).
    on_iteration : callable, optional
        ``on_iteration(j, e_rms_pct)`` after each iteration (progress).

    Returns
    -------
    LearningResult
    """
    r_period = np.ascontiguousarray(r_period, dtype=float)
    n = r_period.size
    if law is None and int(ilc.iterations) > 0:
        raise InputError("ilc: learning iterations need a law (hystctl.learning.design)")
    if law is not None and law.n != n:
        raise InputError(f"ilc: the law is for {law.n} samples per period, the reference has {n}")
    table = np.asarray(ilc.learned_table, dtype=float)
    if table.size == 1 and n > 1:
        table = np.full(n, float(table[0]))
    if table.size != n:
        raise InputError(f"ilc.table: the given table has {table.size} samples, one period of "
                         f"this reference has {n}")
    lo, hi = ilc.limits
    span = hi - lo
    m = int(ilc.periods)
    ref = np.tile(r_period, m)
    tables, rms, em, umax, clipped = [], [], [], [], []
    for j in range(int(ilc.iterations) + 1):
        ilc.set_table(table)
        if state is not None:
            if int(round(state.controller[0])) % n != 0:
                raise InputError("ilc: learning must start at the beginning of a period")
            state = LoopState(state.plant, state.controller, 0, int(derive_seed(seed, 3, j)),
                              state.u_last)
        res, state = simulate(plant, ilc, ref, dt, seed=int(derive_seed(seed, 3, j)),
                              state=state)
        y = res.outputs[ilc.references[0]].reshape(m, n)
        u = res.inputs[ilc.commands[0]].reshape(m, n)
        e = r_period - y
        tables.append(table.copy())
        rms.append(e_rms(r_period, y[-1]))
        em.append(e_m(r_period, y[-1]))
        umax.append(100.0 * float(np.max(np.abs(table))) / span)
        clipped.append(int(np.sum((u[-1] <= lo + 1e-12) | (u[-1] >= hi - 1e-12))))
        if on_iteration is not None:
            on_iteration(j, rms[-1])
        if j == int(ilc.iterations):
            break
        e_avg = e[1:].mean(axis=0)
        new = law.update(table, e_avg)
        base_cmd = u[1:].mean(axis=0) - table
        table = np.clip(new, lo - base_cmd, hi - base_cmd)
    ilc.set_table(table)
    return LearningResult(
        e_rms_pct=np.array(rms), e_m_pct=np.array(em), tables=np.array(tables),
        table=table.copy(), u_max_pct=np.array(umax), clipped=np.array(clipped),
        state=state, noise_floor_pct=noise_floor_pct(plant, r_period),
        info={"periods_per_iteration": m, "samples_per_period": n})
