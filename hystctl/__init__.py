"""hystctl: hysteresis identification, inverse compensation and tracking experiments.

From Python (``docs/python.md``)::

    import hystctl
    m = hystctl.fit(u, y, model="pi")        # a hystctl.api.Model
    m.predict(u); m.inverse(); m.plot(u, y)
    res = hystctl.track("spec.yaml")         # res.summary (DataFrame), res.plot()

``fit``, ``load``, ``track`` and ``Model`` are loaded on first use, so ``import hystctl`` (and
``hystctl --help``) stays light.

Table of contents: every subpackage and top-level module, by layer from the bottom up (an
import only goes down; ``docs/architecture.md`` has the layers, the registries and the import
graph). Import the one you need.

=========================  ========================================================================
``hystctl.errors``         the one exception family; only the CLI turns it into a message
``hystctl.registry``       the Registry class: a part's ``kind:`` -> ``"module:Class"``
``hystctl.units``          normalized units: physical values <-> a paper's [0, 1] ranges
``hystctl.noise``          seeded sensor noise, the same however a run is cut into chunks
``hystctl.resources``      resource limits: a job sized from its spec before anything is allocated
``hystctl.interrupts``     Ctrl-C, SIGTERM and SIGHUP as one exception, and steps they never cut
``hystctl.safeio``         files written whole or not at all; OS errors as one message
``hystctl.operators``      play and one-sided play kernels (compiled, explicit state)
``hystctl.metrics``        e_rms, e_m (DEA eqs. 6-7), absolute errors, a loop's length and width
``hystctl.signals``        references and excitations: sine, staircase, sweep, triangles, recorded
``hystctl.models``         hysteresis models (PI, MPIM, RDPI, Preisach, Bouc-Wen, ...): MODELS
``hystctl.identify``       fitting them: least squares, variable projection, multi-start, dynamics
``hystctl.inverse``        inverting them: analytical PI inverse, rate-dependent, numerical
``hystctl.files``          measured data files (text, MATLAB, HDF5, npz), recordings, model files
``hystctl.rundir``         run folders: summary.csv, data.csv, meta.json, guards, locks
``hystctl.plants``         simulated twins, replayed recordings and real rigs as plants: PLANTS
``hystctl.controllers``    feedforward, PI, combined, CRPI, ILC, Hammerstein: CONTROLLERS
``hystctl.learning``       iterative learning control: the law, its design, its convergence
``hystctl.loop``           the closed loop: compiled per plant-controller pair; its plain reference
``hystctl.spec``           experiment specs: schema, expansion, checks, sizing, variations
``hystctl.stages``         model stages run before a spec's runs (identification): STAGES
``hystctl.engine``         running a spec: one run, a track, a Monte-Carlo study, the workers
``hystctl.playback``       waveform export for a rig that plays files, its response taken back
``hystctl.rig``            real rigs that stream: frames, link, paced loop, device mode, emulator
``hystctl.report``         the papers' tables and figures: SECTIONS
``hystctl.codegen``        portable C99 of a controller for a real-time target
``hystctl.cli``            the ``hystctl`` command: the only place that prints or exits
``hystctl.api``            the Python entry points: fit, load, track, compare, Model
=========================  ========================================================================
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
