"""The learning stage of a run: a table controller learns its table, then records with it fixed.

:func:`learn_table` is what the run engine (:func:`hystctl.engine.run.run_one`) calls for a
controller that learns (``kind: ilc``, ``hammerstein_ff``), after the pre-roll and before the
recorded run, in ``track`` and in every variation of a Monte-Carlo study alike: it sets the
starting table (:func:`starting_table`), designs and checks the law
(:func:`hystctl.learning.design`) and runs the iterations (:func:`hystctl.learning.learn`).
The engine hands the two tables to the run's sink; a run folder keeps them beside its
``data.csv``:

``ilc_table.csv``
    the learned feedforward, one period: ``t`` [s from the period's start], ``r`` [mm], ``u_ilc``
    [kV, added to the base controller's command]. Give it back as ``table: FILE`` to start a
    later run from it (``iterations: 0`` replays it).
``learning.csv``
    one row per iteration: ``iteration, e_rms_pct, e_m_pct, table_max_pct, clipped``
    (:meth:`hystctl.learning.LearningResult.to_pandas`); the same lists are in ``meta.json``
    under ``learning``.

The table file itself (:func:`read_table`, :func:`one_period`, :func:`check_run`) lives with
the learning maths, :mod:`hystctl.learning.table`; they are imported here for the stage.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.learning.table import LEARNING_FILE, TABLE_FILE, check_run, one_period, read_table

__all__ = ["learn_table", "starting_table", "read_table", "check_run",
           "one_period", "TABLE_FILE", "LEARNING_FILE"]


def starting_table(ilc, r_period: np.ndarray, dt: float, folder: Path | None) -> str | None:
    """Set ``ilc``'s table before it learns or replays: the ``table:`` file (relative to the
    spec's ``folder``), or the table its class computes from a model
    (``feedforward_table``: ``hammerstein_ff``); else it stays zero.

    Returns what the table started from, for ``meta.json`` (``None``: zero).
    """
    if ilc.table_file is not None:
        path = Path(ilc.table_file)
        if not path.is_absolute() and folder is not None:
            path = Path(folder) / path
        ilc.set_table(read_table(path))
        return str(ilc.table_file)
    if hasattr(ilc, "feedforward_table"):  # a table computed from a model, not learned
        ilc.set_table(ilc.feedforward_table(r_period, dt))
        return f"computed by {ilc.kind} from its model"
    return None


def learn_table(plant, ilc, r: np.ndarray, spec, state, *, seed: int,
                search: Path | None = None):
    """The table learned (or set, with ``iterations: 0``) on ``plant`` (module docstring).

    Parameters
    ----------
    plant : Plant
    ilc : IterativeLearning
    r : ndarray, shape (n,)
        The run's reference in plant units; one period of it is learned.
    spec : ExperimentSpec
        The run's resolved spec (``frequency``, ``dt``).
    state : LoopState or None
        After the pre-roll.
    seed : int
        The noise seed of the iterations and of the recorded run after them.
    search : Path, optional
        The folder a relative ``table:`` is found from (the spec's).

    Returns
    -------
    state : LoopState
        Where the recorded run starts (sample 0, ``seed``).
    info : dict
        For ``meta.json`` (the law, e_rms per iteration, the best iteration, ...).
    result
        The learning result (``table``, ``to_pandas()``).
    """
    from hystctl.learning.design import design
    from hystctl.learning.iterate import learn
    from hystctl.loop import LoopState

    r = np.asarray(r, dtype=float)
    r_period = one_period(r, spec.frequency, spec.dt)
    n = r_period.size
    starting_table(ilc, r_period, spec.dt, search)
    d = None
    if ilc.iterations > 0:
        d = design(plant, ilc, n, spec.dt,
                   output_range=(float(r_period.min()), float(r_period.max())))
    res = learn(plant, ilc, None if d is None else d.law, r_period, spec.dt, seed=seed,
                state=state)
    st = res.state
    best_j, best = res.best()
    info = {
        "design": None if d is None else d.to_dict(),
        "iterations": int(ilc.iterations),
        "e_rms_pct": [float(x) for x in res.e_rms_pct],
        "e_m_pct": [float(x) for x in res.e_m_pct],
        "table_max_pct": [float(x) for x in res.u_max_pct],
        "clipped": [int(x) for x in res.clipped],
        "best_iteration": best_j,
        "best_e_rms_pct": best,
        "noise_floor_pct": res.noise_floor_pct,
        "started_from": ilc.table_file,
        "note": "e_rms of the last period of each iteration; the recorded run replays the "
                "last table, fixed",
    }
    return LoopState(st.plant, st.controller, 0, int(seed), st.u_last), info, res
