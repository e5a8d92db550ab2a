"""The ``hystctl`` application object, its error handler and the output helpers.

Only :mod:`hystctl.cli` prints or exits. Core code raises :class:`~hystctl.errors.HystctlError`;
:func:`handle_errors` turns it into one red message on stderr and the error's exit code (2 for
bad input), never a traceback. Everything heavy (numpy, numba kernels, scipy, pandas) is
imported inside the commands so that ``hystctl --help`` starts fast.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from enum import StrEnum
from typing import Annotated, Any, TypeVar

import typer

from hystctl import __version__
from hystctl.errors import HystctlError
from hystctl.registry import MODELS

__all__ = ["app", "handle_errors", "print_error", "console", "ModelKind", "Method", "Constraint",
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


