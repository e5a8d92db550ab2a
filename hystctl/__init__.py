"""hystctl: hysteresis identification, inverse compensation and tracking experiments.

From Python (``docs/python.md``)::

    import hystctl
    m = hystctl.fit(u, y, model="pi")        # a hystctl.api.Model
    m.predict(u); m.inverse(); m.plot(u, y)
    res = hystctl.track("spec.yaml")         # res.summary (DataFrame), res.plot()

``fit``, ``load``, ``track`` and ``Model`` are loaded on first use, so ``import hystctl`` (and
``hystctl --help``) stays light. Table of contents (import the submodule you need):

=========================  ========================================================
``hystctl.operators``      play and one-sided play kernels (compiled, explicit state)
``hystctl.models``         PI, MPIM, rate-dependent PI, inverse models; model files
``hystctl.inverse``        analytical PI inverse, rate-dependent inverse, numerical inverse
``hystctl.identify``       least squares, variable projection, multi-start comparison
``hystctl.signals``        sine, staircase (DEA eq. 1), sweep, multi-loop, triangles, ramps
``hystctl.metrics.tracking``        e_rms, e_m (DEA eqs. 6-7), max/min/mean absolute error, windows
``hystctl.files.datafile``       CSV/TSV/MAT data files
``hystctl.plants``         the simulated DEA twin (and the plant interface)
``hystctl.controllers``    none, feedforward (DIHC), PI, combined
``hystctl.loop``           the compiled closed loop and its plain reference
``hystctl.spec.load``           YAML experiment specs, validated, with file:line errors
``hystctl.rundir.folder``           run folders: summary.csv, data.csv, meta.json
``hystctl.engine.track``         runs a spec (parallel, incremental, interruptible)
``hystctl.spec.variations``     a spec's variations: plant parameters drawn, seeded
``hystctl.spec.distributions``  the distributions they are drawn from
``hystctl.engine.study``     Monte-Carlo robustness studies over the variations
``hystctl.engine.backends``      where a study runs: serial, joblib, Dask
``hystctl.report``         the papers' tables and figures
``hystctl.cli``            the ``hystctl`` command
``hystctl.api``            the Python entry points: fit, load, track, Model
=========================  ========================================================
"""

__version__ = "0.1.0"

#: the Python API (hystctl.api), imported on first use
_API = ("fit", "load", "track", "compare", "Model", "TrackResult")

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from hystctl import api

        return getattr(api, name)
    raise AttributeError(f"module 'hystctl' has no attribute {name!r}")
