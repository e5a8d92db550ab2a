"""The one exception family of hystctl.

Core code raises these; only :mod:`hystctl.cli` turns them into a message and an exit code.
Every message names *where* (file, option or field, and line when known), *what* is wrong
and, when it helps, what would be right.
"""

from __future__ import annotations

__all__ = [
    "HystctlError",
    "InputError",
    "DataError",
    "ModelFileError",
    "SpecError",
    "NotInvertibleError",
    "FitError",
    "RunError",
]


class HystctlError(Exception):
    """Base of every error hystctl reports to a user.

    Parameters
    ----------
    message : str
        The whole message, already naming the file/field/option at fault.
    exit_code : int, optional
        Exit code the CLI uses. 2 for bad input (the default), 1 for a failed run.
    """

    exit_code: int = 2

    def __init__(self, message: str, *, exit_code: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        if exit_code is not None:
            self.exit_code = exit_code

    def __str__(self) -> str:
        return self.message


class InputError(HystctlError):
    """A bad command-line option or argument value."""


class DataError(HystctlError):
    """A data file that is missing, unreadable or not usable as given."""


class ModelFileError(HystctlError):
    """A model file with a syntax error, missing or extra keys, or bad values."""


class SpecError(HystctlError):
    """An experiment spec that fails validation."""


class NotInvertibleError(HystctlError):
    """A model whose inverse does not exist (names the operator or the range at fault)."""


class FitError(HystctlError):
    """An identification whose optimizer did not converge (names the residual it reached)."""


class RunError(HystctlError):
    """A run that started and then failed (exit code 1)."""

    exit_code = 1
