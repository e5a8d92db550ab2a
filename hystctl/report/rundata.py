"""Reading finished run folders: the report's only view of the runs.

The run-folder contract (written by :mod:`hystctl.engine.track` / :mod:`hystctl.rundir.folder`)::

    <runs>/<experiment>/summary.csv     one row per run: experiment, run, index, plant,
                                        controller, reference, frequency_hz, seed, e_rms_pct,
                                        e_m_pct, window, n_samples, status, error (+ more)
    <runs>/<experiment>/<run>/data.csv  t [s], r [mm], u [kV], y [mm], r_n, u_n, y_n
                                        (drives: t, u, y, u_n, y_n)
    <runs>/<experiment>/<run>/meta.json resolved spec, plant, controller, status, ...
    <runs>/<identification>/model.yaml  the identified model file
    <runs>/<identification>/fit.json    the fit summary (rms_pct, max_pct, ...)
    <runs>/<identification>/data.csv    t, u, y, u_n, y_n, used

Columns are read by name and extra columns are ignored, so the runner may add some.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.errors import DataError

__all__ = ["Experiment", "Identification", "RunSet", "read_experiment", "read_identification"]

#: the summary columns the report needs
SUMMARY_NEEDS = ("run", "controller", "frequency_hz", "e_rms_pct", "e_m_pct")


@dataclass
class Experiment:
    """One experiment's run folder: its ``summary.csv`` and lazy access to each run."""

    name: str
    folder: Path
    summary: pd.DataFrame
    _data: dict = field(default_factory=dict, repr=False)
    _meta: dict = field(default_factory=dict, repr=False)

    def data(self, run: str) -> pd.DataFrame:
        """``<run>/data.csv`` of one run (t [s], r [mm], u [kV], y [mm], ...)."""
        if run not in self._data:
            path = self.folder / str(run) / "data.csv"
            if not path.is_file():
                raise DataError(f"{path}: run data missing (experiment {self.name!r})")
            self._data[run] = pd.read_csv(path)
        return self._data[run]

    def meta(self, run: str) -> dict:
        """``<run>/meta.json`` of one run (empty when absent or unreadable)."""
        if run not in self._meta:
            path = self.folder / str(run) / "meta.json"
            try:
                self._meta[run] = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                self._meta[run] = {}
        return self._meta[run]

    def select(self, controller: str | None = None, frequency: float | None = None
               ) -> pd.DataFrame:
        """Summary rows of one controller label and/or reference frequency [Hz]."""
        s = self.summary
        mask = np.ones(len(s), dtype=bool)
        if controller is not None:
            mask &= (s["controller"].astype(str) == controller).to_numpy()
        if frequency is not None:
            mask &= np.isclose(s["frequency_hz"].to_numpy(dtype=float), frequency, atol=1e-9)
        return s[mask]

    def first_run(self, controller: str | None = None, frequency: float | None = None
                  ) -> str | None:
        """Name of the first run matching ``controller``/``frequency`` (``None`` if none)."""
        rows = self.select(controller, frequency)
        return None if rows.empty else str(rows.iloc[0]["run"])

    def run_data(self, controller: str | None = None, frequency: float | None = None):
        """Data of the first run matching ``controller``/``frequency`` (``None`` if none)."""
        run = self.first_run(controller, frequency)
        return None if run is None else self.data(run)

    def by_frequency(self, controller: str | None = None) -> dict[float, pd.DataFrame]:
        """``{frequency_hz: data}`` of the runs of one controller label (first run each)."""
        out = {}
        for _, row in self.select(controller).iterrows():
            f = float(row["frequency_hz"])
            if np.isfinite(f) and f not in out:
                out[f] = self.data(str(row["run"]))
        return out


def read_experiment(folder: str | Path, name: str | None = None) -> Experiment:
    """Read ``folder/summary.csv`` (the run-folder contract) into an :class:`Experiment`.

    Raises
    ------
    DataError
        The summary is missing or lacks a column the report needs.
    """
    folder = Path(folder)
    path = folder / "summary.csv"
    if not path.is_file():
        raise DataError(f"{path}: summary missing (was the experiment run?)")
    # run ids such as "000" must stay text
    summary = pd.read_csv(path, dtype={"run": str, "controller": str})
    missing = set(SUMMARY_NEEDS) - set(summary.columns)
    if missing:
        raise DataError(f"{path}: columns missing: {', '.join(sorted(missing))}")
    return Experiment(name or folder.name, folder, summary)


@dataclass
class Identification:
    """An identification folder: the model, its fit summary and the data it was fitted on.

    Attributes
    ----------
    folder : Path
    model : HysteresisModel
        The identified model (``model.yaml``).
    fit : dict
        ``fit.json`` (or the model file's ``fit:`` section): ``rms_pct``, ``max_pct``, ...
    data : DataFrame or None
        ``data.csv`` with every sample; ``used`` (when present) marks the fitted ones.
    """

    folder: Path
    model: object
    fit: dict
    data: pd.DataFrame | None

    def used(self) -> pd.DataFrame | None:
        """The samples the fit used (all when ``data.csv`` has no ``used`` column)."""
        if self.data is None:
            return None
        d = self.data
        if "used" in d:
            d = d[d["used"].astype(bool)]
        return d.reset_index(drop=True)


def read_identification(folder: str | Path) -> Identification:
    """Read an identification folder (``model.yaml``, ``fit.json``, ``data.csv``).

    Raises
    ------
    DataError
        ``model.yaml`` is missing.
    """
    from hystctl.files.modelfile import load_model

    folder = Path(folder)
    model_file = folder / "model.yaml"
    if not model_file.is_file():
        raise DataError(f"{model_file}: the identified model is missing")
    model = load_model(model_file)
    fit_file = folder / "fit.json"
    if fit_file.is_file():
        fit = json.loads(fit_file.read_text(encoding="utf-8"))
    else:
        import yaml

        fit = (yaml.safe_load(model_file.read_text(encoding="utf-8")) or {}).get("fit") or {}
    data_file = folder / "data.csv"
    data = pd.read_csv(data_file) if data_file.is_file() else None
    return Identification(folder, model, fit, data)


class RunSet:
    """All run folders of one report section, ``<runs>/<experiment>/``, read on demand.

    Parameters
    ----------
    folder : path
        The section's ``runs/`` folder.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._cache: dict[str, object] = {}

    def has(self, name: str) -> bool:
        """Whether experiment ``name`` has a run folder (a summary or a model file)."""
        d = self.folder / name
        return (d / "summary.csv").is_file() or (d / "model.yaml").is_file()

    def experiment(self, name: str) -> Experiment | None:
        """The tracking experiment ``name`` (``None`` when it has no run folder)."""
        if name not in self._cache:
            d = self.folder / name
            self._cache[name] = read_experiment(d, name) if (d / "summary.csv").is_file() else None
        return self._cache[name]  # type: ignore[return-value]

    def require(self, name: str, why: str) -> Experiment:
        """The tracking experiment ``name``; a missing one raises naming ``why`` it is needed."""
        e = self.experiment(name)
        if e is None:
            raise DataError(f"{self.folder / name}: the {name} experiment ({why}) is missing")
        return e

    def identification(self, name: str) -> Identification | None:
        """The identification folder ``name`` (``None`` when it has no model file)."""
        key = f"identification:{name}"
        if key not in self._cache:
            d = self.folder / name
            self._cache[key] = read_identification(d) if (d / "model.yaml").is_file() else None
        return self._cache[key]  # type: ignore[return-value]
