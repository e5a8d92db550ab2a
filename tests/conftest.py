"""Shared fixtures (keep this small; add a fixture here only when two test files need it).

The suite runs on every core (``make test``: pytest-xdist, ``-n auto --dist loadgroup``). A
session fixture is built once per worker process, so the costly ones here -- the report
sections' table experiments -- are kept on one worker: every test that uses one is put in the
xdist group of that section (:func:`pytest_collection_modifyitems`), and a group runs on one
worker. Tests that need a port bind port 0; tests that need a folder use ``tmp_path`` (one
per worker).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: the report section built by each fixture (``hystctl.registry.SECTIONS``)
REPORT_FIXTURES = {"real_report": "dea", "piezo_report": "piezo"}


def _one_blas_thread() -> None:
    # the numbers must not depend on how the suite is started: a threaded BLAS splits a long
    # dot product over its threads and sums the parts in another order (tests/golden/README.md)
    from threadpoolctl import threadpool_limits

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    threadpool_limits(limits=1)


_one_blas_thread()


def pytest_collection_modifyitems(config, items):
    # a test that asks for a report fixture by request.getfixturevalue marks its group itself,
    # with the same name: xdist_group("report-<section>")
    for item in items:
        for fixture, section in REPORT_FIXTURES.items():
            if fixture in getattr(item, "fixturenames", ()):
                item.add_marker(pytest.mark.xdist_group(f"report-{section}"))
                break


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
    from hystctl.registry import SECTIONS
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
