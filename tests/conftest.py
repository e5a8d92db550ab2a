"""Shared fixtures (keep this small; add a fixture here only when two test files need it)."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The commands draw their figures by default (about a second per run); the suite runs track
# and identify hundreds of times for other reasons, so it skips them unless a test asks
# (tests/test_figures_produced.py checks the defaults with HYSTCTL_NO_FIGURES=0). Inherited by
# the subprocesses the tests start.
os.environ.setdefault("HYSTCTL_NO_FIGURES", "1")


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
