"""Shared fixtures (keep this small; add a fixture here only when two test files need it).

The suite runs on every core (``make test``: pytest-xdist, ``-n auto --dist loadgroup``). A
session or module fixture is built once per worker process that needs it, so the tests that
share a costly one are kept on one worker (an xdist group runs on one worker): the users of a
report section's table experiments (the session fixtures below), and the users of a test
module's own module-scoped fixture (:func:`pytest_collection_modifyitems`). A test that needs
a port binds port 0, one that needs a folder uses ``tmp_path`` (distinct per worker), so tests
on two workers never meet.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the checks of the shared helpers (tests/support/: a fault test's run-folder check, the
# one-message check) report their operands as the tests' own asserts do
pytest.register_assert_rewrite("support")

# The commands draw their figures by default (about a second per run); the suite runs track
# and identify hundreds of times for other reasons, so it skips them unless a test asks
# (tests/unit/report/test_figures.py checks the defaults with HYSTCTL_NO_FIGURES=0). Inherited by
# the subprocesses the tests start.
os.environ.setdefault("HYSTCTL_NO_FIGURES", "1")


#: the report section built by each fixture (``hystctl.report.SECTIONS``)
REPORT_FIXTURES = {"real_report": "dea", "piezo_report": "piezo"}


def _one_blas_thread() -> None:
    # the numbers must not depend on how the suite is started: a threaded BLAS splits a long
    # dot product over its threads and sums the parts in another order (tests/golden/README.md)
    from threadpoolctl import threadpool_limits

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    threadpool_limits(limits=1)


_one_blas_thread()


def _module_fixture(item) -> str | None:
    """The first module-scoped fixture of ``item``'s own test module that ``item`` uses."""
    info = getattr(item, "_fixtureinfo", None)
    module = getattr(getattr(item, "module", None), "__name__", None)
    if info is None or module is None:
        return None
    for name in item.fixturenames:
        defs = info.name2fixturedefs.get(name) or ()
        for fd in defs:
            if fd.scope == "module" and getattr(fd.func, "__module__", None) == module:
                return name
    return None


def pytest_collection_modifyitems(config, items):
    # one worker per costly shared fixture, so that it is built once, not once per worker:
    # a report section's tables (a test that asks for one by request.getfixturevalue marks its
    # group itself, with the same name: xdist_group("report-<section>")), else the
    # module-scoped fixture of the test's own module (all its users on one worker)
    for item in items:
        group = next((f"report-{section}" for fixture, section in REPORT_FIXTURES.items()
                      if fixture in getattr(item, "fixturenames", ())), None)
        if group is None:
            shared = _module_fixture(item)
            if shared is not None:
                group = f"{item.module.__name__}::{shared}"
        if group is not None and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session", autouse=True)
def _own_port_locks(tmp_path_factory):
    """A folder of rig port locks per worker (``HYSTCTL_LOCK_DIR``, hystctl.rig.portlock).

    The default folder is shared by every process of the user: two workers (or two test runs)
    opening the same made-up port, say ``socket://127.0.0.1:9``, would see each other's lock.
    The hystctl processes a test starts inherit the variable.
    """
    if "HYSTCTL_LOCK_DIR" in os.environ:
        yield
        return
    os.environ["HYSTCTL_LOCK_DIR"] = str(tmp_path_factory.mktemp("port-locks"))
    yield
    del os.environ["HYSTCTL_LOCK_DIR"]


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The shipped example data, ``data/`` (see data/README.md)."""
    return ROOT / "data"


@pytest.fixture(scope="session")
def hystctl_exe() -> Path:
    """The installed ``hystctl`` script of the project's virtual environment."""
    exe = ROOT / ".venv" / "bin" / "hystctl"
    if not exe.exists():
        pytest.skip("no .venv/bin/hystctl; run `make setup`")
    return exe


@pytest.fixture(scope="session")
def regenerate_golden(pytestconfig) -> bool:
    """Whether to rewrite the golden tables instead of checking them (tests/golden/README.md).

    ``make golden`` (``pytest --force-regen``) or ``HYSTCTL_REGEN_GOLDEN=1``.
    """
    return bool(pytestconfig.getoption("--force-regen", default=False)) or (
        os.environ.get("HYSTCTL_REGEN_GOLDEN") == "1"
    )


def _section_tables(section: str, tmp_path_factory):
    """A report section's tables as a fresh ``hystctl report`` writes them (no figures).

    Runs only the experiments the tables need (``Section.table_experiments``) and renders
    the tables (CSV, Markdown, LaTeX) into a temporary folder: the same code and the same
    files as ``make report``, without the figures.
    """
    from hystctl.report import SECTIONS
    from hystctl.report.build import run_experiments
    from hystctl.report.render import render

    sec = SECTIONS.get(section)
    root = tmp_path_factory.mktemp(f"report-{section}")
    run_experiments(sec, root / "runs", only=sec.table_experiments())
    (root / "out").mkdir()
    return render(sec, root / "runs", root / "out", figures=False)


@pytest.fixture(scope="session")
def real_report(tmp_path_factory):
    """The DEA section's Table I and Table II from the real experiments on the twin."""
    return _section_tables("dea", tmp_path_factory)


@pytest.fixture(scope="session")
def piezo_report(tmp_path_factory):
    """The piezo section's tables from its real experiments on the piezo twin."""
    return _section_tables("piezo", tmp_path_factory)
