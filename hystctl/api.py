"""hystctl from Python: fit, predict, invert, plot and track in a few lines (``docs/python.md``).

::

    import hystctl
    m = hystctl.fit(u, y, model="mpim", thresholds=[0, .1, .2, .4, .9], direction="inverse")
    y_hat = m.predict(u)
    m.plot(u, y)                       # the loops and the error, as `hystctl identify` draws
    inv = m.inverse()                  # a Model too
    res = hystctl.track("experiments/dea/tracking.yaml", out="runs/tracking")
    res.summary                        # a pandas DataFrame, one row per run
    res.plot()                         # e_rms and e_m against frequency per controller

The same defaults and the same errors as the command line: these functions call the core the
commands call (:func:`hystctl.identify.fit_recording`, :func:`hystctl.inverse.invert`,
:func:`hystctl.engine.track.run_spec`) and raise the :class:`~hystctl.errors.HystctlError` family
(``InputError``, ``SpecError``, ...) with the same messages. Arrays go in as numpy arrays in
the model's units; figures are :class:`~hystctl.report.figure.Drawn` objects (``.figure`` is
the matplotlib figure; nothing is saved or shown unless you do it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hystctl.errors import InputError

__all__ = ["Model", "TrackResult", "Ranking", "fit", "load", "track", "compare"]


@dataclass
class Model:
    """A hysteresis model with the conveniences of a notebook.

    Attributes
    ----------
    model : HysteresisModel
        The core model (:mod:`hystctl.models`): its parameters, ``to_dict()``, ``predict``.
    result : FitResult or None
        How it was fitted (errors in % of the output's range, condition number, time), when
        it was.
    dt : float or None
        The sample time in s it was fitted at (rate-dependent models need one to predict).
    """

    model: object
    result: object = None
    dt: float | None = None

    @property
    def kind(self) -> str:
        return self.model.kind

    def __repr__(self) -> str:
        err = ""
        if self.result is not None:
            err = f", fit rms {self.result.rms_pct:.3g} %"
        return f"Model({self.model.kind}{err})"

    def predict(self, u, load=None, *, dt: float | None = None, state="zero") -> np.ndarray:
        """The model's output for the input ``u`` (and the load ``F`` of a two-input model).

        Parameters
        ----------
        u : array_like, shape (n,)
            Input in the model's input units.
        load : array_like, shape (n,), optional
            The load in N, for a model of voltage and load (``crpi``, ``coupling``).
        dt : float, optional
            Sample time in s (default: the one it was fitted at).
        state : {"zero", "input"} or ndarray
            Initial state (default the papers' zero state).

        Returns
        -------
        ndarray, shape (n,)
        """
        x = np.asarray(u, dtype=float)
        if getattr(self.model, "n_inputs", 1) == 2:
            if load is None:
                raise InputError(f"predict: a {self.model.kind} model takes the load too: "
                                 "predict(u, load)")
            x = np.column_stack([x, np.asarray(load, dtype=float)])
        elif load is not None:
            raise InputError(f"predict: a {self.model.kind} model has one input; no load")
        y, _ = self.model.predict(x, dt=dt if dt is not None else self.dt, state=state)
        return y

    def errors(self, u, y, load=None, *, dt: float | None = None) -> dict[str, float]:
        """``rms_pct``, ``max_pct`` (% of ``y``'s range), ``rms``, ``max_abs`` on a recording."""
        from hystctl.identify.result import errors

        return errors(np.asarray(y, dtype=float), self.predict(u, load, dt=dt))

    def inverse(self, *, method: str = "auto", input_range=None) -> Model:
        """The inverse model (:func:`hystctl.inverse.invert`: piezo eqs. 16-18 for a PI,
        19-21 for a rate-dependent PI, an exact numerical inverse otherwise)."""
        from hystctl.inverse import invert

        return Model(invert(self.model, method=method, input_range=input_range), dt=self.dt)

    def plot(self, u, y, load=None, *, t=None, dt: float | None = None, label="data",
             axes=None):
        """The measured and the model output against the input, and the error against time
        (:func:`hystctl.report.fit_figures.fit_figure`); returns the ``Drawn``."""
        from hystctl.report.fit_figures import FitRecord, fit_figure

        x = np.asarray(u, dtype=float)
        if load is not None:
            x = np.column_stack([x, np.asarray(load, dtype=float)])
        rec = FitRecord(label, x, np.asarray(y, dtype=float),
                        None if t is None else np.asarray(t, dtype=float),
                        dt=dt if dt is not None else self.dt)
        return fit_figure(self.model, [rec], axes=axes)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the model file (YAML, the fit block included when it was fitted)."""
        from hystctl.files.modelfile import save_model

        fit_block = self.result.to_dict() if self.result is not None else None
        save_model(self.model, path, fit=fit_block)
        return Path(path)


def fit(u, y, model: str = "pi", *, load=None, dt: float | None = None, **options) -> Model:
    """Identify a model from input/output arrays (``hystctl identify --data`` in Python).

    Parameters
    ----------
    u : array_like, shape (n,)
        Model input (e.g. voltage in V; for the DEA's inverse MPIM the displacement).
    y : array_like, shape (n,)
        Measured model output.
    model : str
        A model kind ``identify`` fits: ``pi``, ``mpim``, ``rdpi``, ``gpi``, ``preisach``,
        ``bouc_wen``, ... (:data:`hystctl.models.catalog.MODELS`), or ``crpi`` / ``coupling`` with
        ``load``.
    load : array_like, shape (n,), optional
        The load in N, for ``crpi`` and ``coupling``.
    dt : float, optional
        Sample time in s (rate-dependent models).
    **options
        The keywords of :func:`hystctl.identify.fit_recording`: those of
        :func:`hystctl.identify.fit` (``thresholds``, ``n_operators``, ``method``,
        ``constraint``, ``direction``, ``warmup`` in samples, ``initial_state``, ...) or of
        :func:`hystctl.identify.fit_crpi`, and ``split``, ``validate``, ``dynamics``.

    Returns
    -------
    Model
    """
    from hystctl.identify import Recording, fit_recording
    from hystctl.models.catalog import MODELS

    two = tuple(MODELS.kinds("load"))
    if model in two:
        if load is None:
            raise InputError(f"fit: model {model!r} is a model of voltage and load; give load=")
        if model == "crpi" and dt is None:
            raise InputError("fit: model 'crpi' is rate-dependent; give dt= (s)")
    elif load is not None:
        raise InputError(f"fit: model {model!r} has one input; load= is for "
                         f"{' or '.join(two)}")
    rec = Recording(u, y, dt, options.pop("warmup", 0), options.pop("initial_state", "zero"),
                    load=load)
    res = fit_recording(model, rec, **options).result
    return Model(res.model_, res, dt)


def load(path: str | os.PathLike) -> Model:
    """A model file (``hystctl identify``'s output, or any model file) as a :class:`Model`."""
    from hystctl.files.modelfile import load_model

    m = load_model(Path(path))
    dt = getattr(m, "dt", None)
    return Model(m, None, dt if isinstance(dt, float) else None)


@dataclass
class TrackResult:
    """What :func:`track` ran: the run folder and its summary.

    Attributes
    ----------
    folder : Path
        The run folder (``summary.csv`` and one folder per run).
    summary : pandas.DataFrame
        One row per run: controller, frequency, e_rms and e_m in %, status, ...
    """

    folder: Path
    summary: object

    def run(self, name_or_index):
        """One run folder's data and meta (:func:`hystctl.report.run_figures.read_run`)."""
        from hystctl.report.run_figures import read_run

        if isinstance(name_or_index, int):
            name_or_index = str(self.summary["run"].iloc[name_or_index])
        return read_run(self.folder / str(name_or_index))

    def plot(self, run=None, *, axes=None):
        """e_rms and e_m against frequency per controller, or one run's six panels."""
        from hystctl.report.run_figures import experiment_figure, run_figure

        if run is None:
            return experiment_figure(self.summary, axes=axes)
        return run_figure(self.run(run), axes=axes)


def track(spec: str | os.PathLike, out: str | os.PathLike | None = None, *, jobs: int = 1,
          force: bool = False, resume: bool = False) -> TrackResult:
    """Run an experiment spec (``hystctl track`` in Python).

    Parameters
    ----------
    spec : path
        The YAML spec.
    out : path, optional
        The run folder (default ``runs/<spec name>``, as the CLI).
    jobs : int
        Worker processes (default 1: in this process, the friendliest in a notebook).
    force, resume : bool
        As ``track --force`` / ``--resume``.

    Returns
    -------
    TrackResult
    """
    from hystctl.engine.track import run_spec
    from hystctl.rig.session import hardware_runs, run_rig_spec
    from hystctl.spec.load import load_spec

    spec = Path(spec)
    folder = Path(out) if out is not None else Path("runs") / spec.stem
    loaded = load_spec(spec)
    if hardware_runs(loaded.runs):  # a real rig is paced, not simulated
        summary = run_rig_spec(spec, folder, force=force, resume=resume, loaded=loaded)
    else:
        summary = run_spec(spec, folder, jobs=jobs, force=force, resume=resume, loaded=loaded)
    return TrackResult(folder, summary)


@dataclass
class Ranking:
    """What :func:`compare` ranked: the families by held-out error.

    Attributes
    ----------
    comparison : hystctl.identify.compare.Comparison
    table : pandas.DataFrame
        One row per family: rank, held-out and in-sample rms / max in %, parameters, time.
    """

    comparison: object
    table: object
    dt: float | None = None

    @property
    def best(self) -> Model:
        """The family with the lowest held-out rms error, as a :class:`Model`."""
        c = self.comparison.best
        return Model(c.fit.model_, c.fit, self.dt)

    def plot(self, *, axes=None):
        """The held-out loops of every family and their errors (``compare``'s loops.png)."""
        from hystctl.report.families import compare_figure

        return compare_figure(self.comparison, axes=axes)


def compare(u, y, kinds=(), *, dt: float | None = None, validate=None,
            split: float | None = None, **options) -> Ranking:
    """Fit several families and rank them by held-out error (``hystctl compare``).

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Training input and output (or the whole record, with ``split``).
    kinds : sequence of str
        The families (default :data:`hystctl.identify.compare.DEFAULT_KINDS`).
    dt : float, optional
        Sample time in s.
    validate : (u, y), optional
        A held-out recording.
    split : float, optional
        The training fraction of the record, the rest held out.
    **options
        The keywords of :func:`hystctl.identify.compare.compare`.
    """
    from hystctl.identify.compare import compare as compare_core

    comp = compare_core(list(kinds), u, y, dt=dt, validate=validate, split=split, **options)
    return Ranking(comp, comp.to_pandas(), dt)
