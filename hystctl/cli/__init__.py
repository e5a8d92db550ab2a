"""The ``hystctl`` command: the only place that prints or exits.

Commands are thin: they parse options, call the core (identification, inverses, data files,
the runner, the report) and print. One module per command, and the shared parts:

===============================  ==============================================================
:mod:`hystctl.cli.app`           the typer app, the error handler, choices, the console
:mod:`hystctl.cli.options`       the options shared by commands: how a data file is read
                                 (``ReadOptions``), its columns, output checks
:mod:`hystctl.cli.output`        parameter and fit tables, the figures beside a model file
:mod:`hystctl.cli.identify`      ``identify`` (a model from measured data or a spec)
:mod:`hystctl.cli.predict`       ``predict`` (a model's output on measured input)
:mod:`hystctl.cli.invert`        ``invert`` (a model's inverse as a model file)
:mod:`hystctl.cli.experiments`   ``validate``, ``track``
:mod:`hystctl.cli.report`        ``report``
:mod:`hystctl.cli.compare`       ``compare`` (families ranked by held-out error)
:mod:`hystctl.cli.imports`       ``import`` (a rig's measured response), ``track --export``
:mod:`hystctl.cli.rig`           ``emulate`` (a simulated plant behind the rig protocol)
:mod:`hystctl.cli.codegen`       ``codegen`` (portable C of a controller, checked by cc)
:mod:`hystctl.cli.plot`          ``plot`` (redraw the figures of a run, experiment or model)
===============================  ==============================================================

Adding a command: a module here (imported below) with a function decorated
``@app.command()`` then ``@handle_errors`` (and ``@read_options()`` when it reads a data
file), options as ``Annotated[..., typer.Option(help=...)]`` with enums for choices, output
files written only at the end (atomically) so that a failed command leaves nothing behind.
"""

from __future__ import annotations

import os
import sys

# the commands register in this order, the order of `hystctl --help`
from hystctl.cli import codegen, compare, experiments, imports  # noqa: F401

# isort: split
from hystctl.cli import identify, predict, invert  # noqa: F401  # isort: skip

# isort: split
from hystctl.cli import plot, report, rig  # noqa: F401
from hystctl.cli.app import app, handle_errors, print_error
from hystctl.errors import HystctlError

__all__ = ["app", "main", "handle_errors", "print_error"]


#: the thread-count variables of the BLAS and OpenMP libraries numpy, scipy and numba may load
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS/OpenMP thread here and in every worker process, unless the user chose a number.

    A threaded BLAS splits a long dot product over its threads and adds the parts in an order
    that depends on the thread count, so the same command would give other last digits on a
    machine with more cores (docs/reproducibility.md). One thread is also the faster choice for
    this tool's small matrices. The variables reach the worker processes (loky, joblib) when
    they start, and this process's BLAS when numpy loads it; one already loaded is limited
    through threadpoolctl. A variable the user set is left as it is.
    """
    for v in THREAD_VARS:
        os.environ.setdefault(v, "1")
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits={"blas": int(os.environ["OPENBLAS_NUM_THREADS"]),
                              "openmp": int(os.environ["OMP_NUM_THREADS"])})


def main() -> None:
    """Entry point of the ``hystctl`` script."""
    one_blas_thread()
    try:
        app()
    except HystctlError as exc:  # a command without @handle_errors
        print_error(exc.message)
        sys.exit(exc.exit_code)
