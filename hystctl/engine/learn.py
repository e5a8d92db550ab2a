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

:func:`read_table` reads a table file back; :func:`check_run` makes the checks that do not
need the identified model before anything runs (``hystctl validate``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.errors import DataError, HystctlError, InputError, SpecError

__all__ = ["learn_table", "starting_table", "read_table", "check_run",
           "one_period", "TABLE_FILE", "LEARNING_FILE"]

TABLE_FILE = "ilc_table.csv"
LEARNING_FILE = "learning.csv"


def read_table(path: str | Path) -> np.ndarray:
    """The ``u_ilc`` column of a table file (``ilc_table.csv``), kV per sample of a period."""
    import pandas as pd

    path = Path(path)
    try:
        df = pd.read_csv(path)
    except FileNotFoundError:
        raise DataError(f"{path}: no such table file (ilc_table.csv of an earlier run)") from None
    except Exception as exc:  # noqa: BLE001 - any parse failure is one message
        raise DataError(f"{path}: cannot read the table: {type(exc).__name__}: {exc}") from None
    if "u_ilc" not in df.columns:
        raise DataError(f"{path}: no column u_ilc (columns: {', '.join(map(str, df.columns))})")
    u = df["u_ilc"].to_numpy(dtype=float)
    if u.size == 0 or not np.all(np.isfinite(u)):
        raise DataError(f"{path}: column u_ilc must hold finite numbers")
    return u


def one_period(r: np.ndarray, frequency: float | None, dt: float) -> np.ndarray:
    """The first period of a periodic reference ``r`` (a whole number of samples, checked)."""
    from hystctl.learning.iterate import period_samples

    n = period_samples(frequency, dt)
    if r.size < n:
        raise InputError(f"ilc: the run ({r.size} samples) is shorter than one period ({n})")
    if r.size >= 2 * n:
        dev = float(np.max(np.abs(r[n:2 * n] - r[:n])))
        if dev > 1e-9 * max(float(np.ptp(r)), 1e-300):
            raise InputError("ilc: the reference does not repeat with its period; learning "
                             "needs a periodic reference")
    return np.ascontiguousarray(r[:n])


def check_run(ctrl_spec, cls, *, plant, dt: float, frequency, reference: np.ndarray,
              folder: Path | None, where) -> None:
    """Spec-time checks of an ``ilc`` controller of class ``cls`` (``where(path)`` gives
    ``file:line``).

    A whole number of samples per period, a periodic reference, a table file that exists and
    has one period, and, when it learns (``iterations > 0``), the gain inside the convergence
    bound (unless ``force``). The base's
    feedforward model does not enter the learning plant, so the check runs before the model
    is identified (a stand-in model builds the base).

    Raises
    ------
    SpecError
    """
    from hystctl.learning.design import design
    from hystctl.models import TABLE_I

    params = {k: v for k, v in ctrl_spec.model_dump().items() if k not in ("kind", "name")}
    table = params.pop("table", None)
    try:
        r_period = one_period(np.asarray(reference, dtype=float), frequency, dt)
    except HystctlError as exc:
        raise SpecError(f"{where(('reference',))}: reference: {exc.message}") from None
    if table is not None:
        path = Path(table) if folder is None or Path(table).is_absolute() else folder / table
        try:
            u = read_table(path)
        except HystctlError as exc:
            raise SpecError(f"{where(('controller', 'table'))}: controller.table: "
                            f"{exc.message}") from None
        if u.size != r_period.size:
            raise SpecError(f"{where(('controller', 'table'))}: controller.table: {path} has "
                            f"{u.size} samples, one period of the reference has "
                            f"{r_period.size}")
    try:
        ilc = cls(**params, dt=dt, limits=tuple(plant.limits), model=TABLE_I,
                                normalization=plant.normalization)
        if ilc.iterations > 0:  # a replay (iterations: 0) learns nothing: no law to check
            design(plant, ilc, r_period.size, dt,
                   output_range=(float(r_period.min()), float(r_period.max())))
    except HystctlError as exc:
        field = exc.message.split(":", 1)[0].removeprefix("ilc.").split(".")[0]
        text = exc.message.split(":", 1)[1].strip() if ":" in exc.message else exc.message
        key = field if field in type(ctrl_spec).model_fields else "kind"
        raise SpecError(f"{where(('controller', key))}: controller.{key}: {text}") from None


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
