"""Resource limits: jobs sized from their numbers, refused before allocation.

The sizes are checked against arithmetic done here by hand; the refusals must come in
microseconds (nothing is allocated or expanded) and name the numbers and the way out.
"""

from __future__ import annotations

import math
import time

import pytest

from hystctl.errors import ModelFileError, SpecError
from hystctl.resources import (
    BYTES_PER_VALUE,
    LIMITS,
    check_fit_size,
    check_operators,
    check_runs_size,
    check_sweep_size,
    limit,
    size_runs,
)


@pytest.fixture(autouse=True)
def _no_env_limits(monkeypatch):
    for lim in LIMITS.values():
        monkeypatch.delenv(lim.env, raising=False)


def test_size_of_the_papers_tracking_spec_is_accepted():
    # 5 cycles at 0.1 Hz (50 s) at 1 ms, 4 controllers x 3 frequencies, 7 columns
    size = size_runs(50.0, 0.001, runs=12, columns=7)
    assert size.samples_per_run == 50_000
    assert size.total_samples == 600_000
    assert size.bytes_to_write == 600_000 * 7 * BYTES_PER_VALUE
    assert check_runs_size(size, error=SpecError) is size


@pytest.mark.parametrize(
    ("duration", "dt", "samples"),
    [(1e6, 0.001, "1,000,000,000"), (10.0, 1e-9, "10,000,000,000"),
     (1e9, 0.001, "1,000,000,000,000")],
)
def test_huge_runs_refused_with_numbers_before_allocation(duration, dt, samples):
    t0 = time.perf_counter()
    with pytest.raises(SpecError) as info:
        check_runs_size(size_runs(duration, dt), where="spec.yaml:7: duration",
                        error=SpecError)
    assert time.perf_counter() - t0 < 0.01  # was: past 10 GiB in 29 s, or a MemoryError
    msg = str(info.value)
    assert msg.startswith(f"spec.yaml:7: duration: a run of {samples} samples is beyond the "
                          "limit of 10,000,000 samples per run")
    assert "HYSTCTL_MAX_SAMPLES=" in msg and "of memory" in msg
    assert info.value.exit_code == 2


@pytest.mark.parametrize(("duration", "dt"), [(math.inf, 0.001), (1.0, 0.0), (math.nan, 1e-3)])
def test_non_finite_sizes_refused(duration, dt):
    with pytest.raises(SpecError, match="not a finite number of samples"):
        check_runs_size(size_runs(duration, dt), error=SpecError)


def test_limits_are_raised_by_environment_and_by_overrides(monkeypatch):
    size = size_runs(2e4, 0.001)  # 2e7 samples
    with pytest.raises(SpecError):
        check_runs_size(size, error=SpecError)
    check_runs_size(size, overrides={"samples": 3e7}, error=SpecError)
    monkeypatch.setenv("HYSTCTL_MAX_SAMPLES", "2_0000000")
    assert limit("samples") == 2e7
    check_runs_size(size, error=SpecError)
    monkeypatch.setenv("HYSTCTL_MAX_SAMPLES", "-1")
    with pytest.raises(SpecError, match=r"HYSTCTL_MAX_SAMPLES='-1': expected a positive"):
        check_runs_size(size, error=SpecError)


def test_total_samples_and_bytes_limits():
    with pytest.raises(SpecError, match=r"2,000 runs of 100,000 samples are 200,000,000 samples"):
        check_runs_size(size_runs(100.0, 0.001, runs=2000), error=SpecError)
    wide = size_runs(100.0, 0.001, runs=900, columns=200)  # 9e7 samples x 200 columns
    with pytest.raises(SpecError, match=r"about 216 GB of data.csv, beyond the limit of 20 GB"):
        check_runs_size(wide, error=SpecError)


def test_sweep_sized_from_list_lengths_before_expanding():
    t0 = time.perf_counter()
    with pytest.raises(SpecError) as info:
        check_sweep_size({"controller": 4, "reference.frequency": 250_000},
                         where="spec.yaml:12", error=SpecError)
    assert time.perf_counter() - t0 < 0.01  # was: still expanding at 30 s
    msg = str(info.value)
    assert msg.startswith("spec.yaml:12: sweep: expands to 1,000,000 runs (controller: 4 x "
                          "reference.frequency: 250,000), beyond the limit of 10,000 runs")
    assert "raise the limit with HYSTCTL_MAX_RUNS=1000000 " in msg  # a value limit() reads
    assert check_sweep_size({"controller": 4, "reference.frequency": 3}) == 12
    assert check_sweep_size({}) == 1
    # exact integers: a product far past float range is still refused, not overflowed
    with pytest.raises(SpecError, match=r"expands to 1e\+360 runs"):
        check_sweep_size({f"k{i}": 10**6 for i in range(60)}, error=SpecError)


def test_operator_and_fit_limits_name_their_source():
    with pytest.raises(ModelFileError, match=r"^m\.yaml:3: thresholds: 2,000,000 operators are "
                                             r"beyond the limit of 10,000"):
        check_operators(2_000_000, where="m.yaml:3: thresholds", error=ModelFileError)
    with pytest.raises(SpecError, match=r"^--operators: 100,000 operators"):
        check_operators(100_000, where="--operators", error=SpecError)
    assert check_operators(10, error=SpecError) == 10
    with pytest.raises(SpecError, match=r"needs a 8 GB regressor, beyond the limit of 2,048 MB"):
        check_fit_size(1_000_000, 1000, error=SpecError)
    assert check_fit_size(10_000, 10, error=SpecError) == 10_000 * 10 * 8
