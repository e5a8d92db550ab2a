"""The learned table of one period: its file, its period, the checks made before a run.

A learning controller (``kind: ilc``, ``hammerstein_ff``) plays a table of one period of a
periodic reference. The run-folder stage (:mod:`hystctl.engine.learn`) writes it as
``ilc_table.csv``: ``t`` [s from the period's start], ``r`` [mm], ``u_ilc`` [kV, added to the
base controller's command]; given back as ``table: FILE`` a later run starts from it.
:func:`read_table` reads it back, :func:`one_period` cuts the period out of a reference, and
:func:`check_run` makes the checks that do not need the identified model before anything runs
(``hystctl validate``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.errors import DataError, HystctlError, InputError, SpecError
from hystctl.learning.design import design
from hystctl.learning.iterate import period_samples
from hystctl.models import TABLE_I

__all__ = ["TABLE_FILE", "LEARNING_FILE", "read_table", "one_period", "check_run"]

#: the learned table of a run (beside its data.csv)
TABLE_FILE = "ilc_table.csv"
#: e_rms per learning iteration of a run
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
    bound (unless ``force``). The base's feedforward model does not enter the learning plant,
    so the check runs before the model is identified (Table I stands in to build the base).

    Raises
    ------
    SpecError
    """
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
