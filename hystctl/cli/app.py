"""The ``hystctl`` application object, its error handler and the output helpers.

Only :mod:`hystctl.cli` prints or exits. Core code raises :class:`~hystctl.errors.HystctlError`;
:func:`handle_errors` turns it into one red message on stderr and the error's exit code (2 for
bad input), never a traceback. Everything heavy (numpy, numba kernels, scipy, pandas) is
imported inside the commands so that ``hystctl --help`` starts fast.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from contextlib import contextmanager
from enum import StrEnum
from typing import Annotated, Any, TypeVar

import typer

from hystctl import __version__
from hystctl.errors import HystctlError
from hystctl.models.catalog import MODELS

__all__ = ["app", "handle_errors", "print_error", "print_note", "console", "Force", "NoFigures",
           "guard_output", "stoppable", "exit_interrupted", "ModelKind", "Method", "Constraint",
           "Direction", "InvertMethod"]

F = TypeVar("F", bound=Callable[..., Any])

app = typer.Typer(
    name="hystctl",
    help="Hysteresis identification, inverse compensation and tracking experiments.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
    rich_markup_mode="markdown",
)


# -- choices (the registries' kinds: hystctl.registry) -----------------------------------------
#: model kinds ``identify`` can fit: one input, and voltage + load (``--load``)
ModelKind = StrEnum("ModelKind", {k: k for k in (*MODELS.kinds("fit"), *MODELS.kinds("load"))})

class Method(StrEnum):
    """Identification methods (see :func:`hystctl.identify.fit`)."""

    lsq = "lsq"
    varpro = "varpro"
    multistart = "multistart"


class Constraint(StrEnum):
    """Constraints on the identified weights."""

    none = "none"
    nonneg = "nonneg"
    invertible = "invertible"


class Direction(StrEnum):
    """What the identified map means: actuator input -> output, or its inverse (DIHC)."""

    forward = "forward"
    inverse = "inverse"


class InvertMethod(StrEnum):
    """How ``invert`` builds the inverse (see :func:`hystctl.inverse.invert`)."""

    auto = "auto"
    analytic = "analytic"
    numerical = "numerical"


# -- errors and output ------------------------------------------------------------------------
def print_error(message: str) -> None:
    """One red message on stderr (no markup interpretation: messages contain ``[...]``)."""
    from rich.console import Console
    from rich.text import Text

    Console(stderr=True, highlight=False, soft_wrap=True).print(
        Text(f"error: {message}", style="bold red")
    )


def handle_errors(func: F) -> F:
    """Decorator for commands: a :class:`HystctlError` becomes a message and an exit code."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except HystctlError as exc:
            print_error(exc.message)
            raise typer.Exit(exc.exit_code) from None

    return wrapper  # type: ignore[return-value]

def print_note(message: str) -> None:
    """One yellow ``note: ...`` line on stderr (a stale lock taken over, a result replaced)."""
    from rich.console import Console
    from rich.text import Text

    Console(stderr=True, highlight=False, soft_wrap=True).print(
        Text(f"note: {message}", style="yellow")
    )


# -- options and guards shared by the commands that write ------------------------------------
#: ``--no-figures``: the figures identify, track and import draw by default
NoFigures = Annotated[
    bool,
    typer.Option("--no-figures", envvar="HYSTCTL_NO_FIGURES", show_envvar=True,
                 help="Draw no figures (PNG + PDF beside the results; `hystctl plot` draws "
                 "them later). --quiet does not skip them. HYSTCTL_NO_FIGURES=1 does the same "
                 "for every command (batch jobs, CI)."),
]


#: ``--force``: the one way to replace an existing output (never an input)
Force = Annotated[
    bool,
    typer.Option("--force", help="Replace an existing output file or earlier result (hystctl's "
                 "own files only; an input is never replaced)."),
]


def guard_output(out, *, inputs=None, force: bool = False, option: str = "--out",
                 expected_bytes: float = 0):
    """Check an output file before the command does any work (exit 2 with one message).

    Refused: an output that is one of ``inputs`` (after links, even with ``--force``), an
    existing file without ``--force``, a read-only file, a folder, device, FIFO or socket, a
    missing or unwritable folder, too little free space for ``expected_bytes``
    (:func:`hystctl.rundir.guards.check_output_file`). A symlink is written through.

    Parameters
    ----------
    out : Path
        The output file (``--out``).
    inputs : mapping, optional
        Every file the command reads, as ``{"--data": path, "MODEL": path}``.
    force : bool
        ``--force``.

    Returns
    -------
    Path
        The file that will be written (a symlink's target).
    """
    from hystctl.rundir.guards import check_output_file

    return check_output_file(out, inputs=inputs, force=force, option=option,
                             expected_bytes=expected_bytes)


@contextmanager
def stoppable():
    """Inside the block, SIGTERM and SIGHUP stop the command like Ctrl-C
    (:class:`hystctl.interrupts.Interrupted`, a KeyboardInterrupt)."""
    from hystctl.interrupts import stop_signals

    with stop_signals():
        yield


def exit_interrupted(exc: BaseException, what: str) -> typer.Exit:
    """Print ``interrupted (SIGTERM): <what>`` and return the exit (130, 143, 129)."""
    from hystctl.interrupts import exit_code, reason_of

    try:
        print_error(f"{reason_of(exc)}: {what}")
    except OSError:  # the terminal is gone (SIGHUP)
        pass
    return typer.Exit(exit_code(exc))


def console():
    """The console commands print to (stdout; no highlighting, long lines kept whole)."""
    from rich.console import Console

    return Console(highlight=False, soft_wrap=True)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"hystctl {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """Hysteresis identification, inverse compensation and tracking experiments."""


