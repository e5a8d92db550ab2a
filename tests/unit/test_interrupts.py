"""Stop requests (hystctl.interrupts): one that lands inside a call of compiled code stops the run
as itself.

Python reports a signal handler that raised while numba's dispatcher ran Python code as
``SystemError: ... returned a result with an exception set`` with the handler's exception as
its ``__cause__`` (CPython's ``_Py_CheckFunctionResult``); a fresh clone's suite met it as a
SIGTERM'd ``track`` that exited 1 (run FAILED) instead of 143 (run INTERRUPTED).
"""

from __future__ import annotations

import signal

import pytest

from hystctl.interrupts import Interrupted, exit_code, through_compiled


def _as_cpython_reports_it(cause: BaseException) -> SystemError:
    try:
        try:
            raise cause
        except BaseException as inner:
            raise SystemError("CPUDispatcher(<function run>) returned a result with an "
                              "exception set") from inner
    except SystemError as exc:
        return exc


def test_the_stop_request_comes_out_with_its_signal():
    with pytest.raises(Interrupted) as info, through_compiled():
        raise _as_cpython_reports_it(Interrupted(signal.SIGTERM))
    assert info.value.signum == signal.SIGTERM and exit_code(info.value) == 143
    assert "SIGTERM" in info.value.reason


def test_another_system_error_is_left_alone():
    with pytest.raises(SystemError, match="exception set"), through_compiled():
        raise _as_cpython_reports_it(ValueError("not a stop request"))


def test_nothing_raised_nothing_changed():
    with through_compiled():
        x = 1
    assert x == 1


def test_the_stop_request_behind_another_error_is_found():
    # the handler raised inside the dispatcher's Python code, which raised an error of its own
    try:
        try:
            raise Interrupted(signal.SIGINT)
        except BaseException:
            raise ValueError("cannot determine the Numba type") from None
    except ValueError as inner:
        inner.__context__ = Interrupted(signal.SIGINT)
        wrapped = _as_cpython_reports_it(inner)
    with pytest.raises(Interrupted) as info, through_compiled():
        raise wrapped
    assert exit_code(info.value) == 130
