"""hystctl: hysteresis identification, inverse compensation and tracking experiments.

Table of contents (import the submodule you need; ``import hystctl`` stays light):

=======================  ==========================================================
``hystctl.operators``    play and one-sided play kernels (compiled, explicit state)
``hystctl.models``       PI, MPIM, rate-dependent PI models and model files
``hystctl.inverse``      analytical PI inverse, rate-dependent inverse, numerical inverse
``hystctl.identify``     least squares, variable projection, multi-start comparison
``hystctl.signals``      sine, staircase (DEA eq. 1), sweep, multi-loop, triangles, ramps
``hystctl.metrics``      e_rms, e_m (DEA eqs. 6-7), max/min/mean absolute error
``hystctl.datafile``     CSV/TSV/MAT data files
``hystctl.cli``          the ``hystctl`` command
=======================  ==========================================================
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
