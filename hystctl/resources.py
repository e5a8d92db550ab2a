"""Resource limits: size a job from its spec *before* anything is allocated, parsed or expanded.

A spec or a model file is data a user (or a hostile file) controls, and a few characters of it
can ask for more memory, disk or time than the machine has: ``duration: 1e9``, ``dt: 1e-9``, a
sweep whose lists multiply to a million runs, a model of two million operators. The checks
here compute the size from the numbers alone (never by building the thing) and refuse beyond a
documented default, with the numbers and the way to raise the limit.

======================  ===========  ===============================  ==========================
limit                   default      environment variable             what it bounds
======================  ===========  ===============================  ==========================
``yaml_mb``             10           ``HYSTCTL_MAX_YAML_MB``          a spec or model file [MB]
``yaml_alias_nodes``    10 000       ``HYSTCTL_MAX_YAML_ALIAS_NODES`` nodes YAML aliases may add
``yaml_depth``          100          ``HYSTCTL_MAX_YAML_DEPTH``       nesting of maps and lists
``samples``             10 000 000   ``HYSTCTL_MAX_SAMPLES``          samples of one run
``total_samples``       100 000 000  ``HYSTCTL_MAX_TOTAL_SAMPLES``    samples of all runs
``write_gb``            20           ``HYSTCTL_MAX_WRITE_GB``         data a command writes [GB]
``runs``                10 000       ``HYSTCTL_MAX_RUNS``             runs a sweep expands to
``operators``           10 000       ``HYSTCTL_MAX_OPERATORS``        operators of a model / fit
``fit_mb``              2 048        ``HYSTCTL_MAX_FIT_MB``           a fit's regressor [MB]
======================  ===========  ===============================  ==========================

Why these numbers: the papers' longest run is 200 s at 1 ms (2e5 samples) and their models
have 5-10 operators, so every default is 50x or more above what the shipped experiments use,
and at every default the job still fits the 2-core, 4-8 GB machines the tool is used on:
1e7 samples of a run are about 0.8 GB in memory (about ten float64 arrays of the run's
length) and 0.9 GB of ``data.csv``; a 10 MB YAML file loads in about 3 s.

A limit is raised (or lowered) per process with its environment variable, or per job with an
``overrides`` mapping (``{"samples": 5e7}``), e.g. from a spec section. The spec's existing
``limits:`` key is the actuator's voltage range [kV], so such a section needs another name
(``resources:`` is suggested).

Nothing here allocates, imports numpy or prints: the functions take plain numbers and raise
the error class they are given (``SpecError`` for a spec, ``ModelFileError`` for a model file).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

from hystctl.errors import HystctlError

__all__ = [
    "Limit",
    "LIMITS",
    "BYTES_PER_VALUE",
    "BYTES_PER_SAMPLE_IN_MEMORY",
    "limit",
    "RunSize",
    "size_runs",
    "size_signal",
    "MIN_SAMPLES_PER_PERIOD",
    "check_runs_size",
    "check_sweep_size",
    "check_operators",
    "check_fit_size",
]

#: bytes of one number in data.csv: up to 9 decimals plus the separator (``0.123456789,``)
BYTES_PER_VALUE = 12
#: bytes of memory per sample of a run: about ten float64 arrays of the run's length are alive
#: at once (t, the reference, its normalized copy, u, y, the scored y and chunk temporaries)
BYTES_PER_SAMPLE_IN_MEMORY = 80
#: fewest samples per period of the fastest reference component a spec may ask for
MIN_SAMPLES_PER_PERIOD = 20


@dataclass(frozen=True)
class Limit:
    """One resource limit: its default, the environment variable that overrides it, its unit.

    Attributes
    ----------
    name : str
        Key in :data:`LIMITS` and in ``overrides`` mappings.
    default : float
        The value used when neither an override nor the environment variable is set.
    env : str
        The environment variable that sets it for a process.
    unit : str
        Unit of the value (``"samples"``, ``"MB"``, ...), used in messages.
    """

    name: str
    default: float
    env: str
    unit: str


LIMITS: dict[str, Limit] = {
    lim.name: lim
    for lim in (
        Limit("yaml_mb", 10, "HYSTCTL_MAX_YAML_MB", "MB"),
        Limit("yaml_alias_nodes", 10_000, "HYSTCTL_MAX_YAML_ALIAS_NODES", "nodes"),
        Limit("yaml_depth", 100, "HYSTCTL_MAX_YAML_DEPTH", "levels"),
        Limit("samples", 10_000_000, "HYSTCTL_MAX_SAMPLES", "samples"),
        Limit("total_samples", 100_000_000, "HYSTCTL_MAX_TOTAL_SAMPLES", "samples"),
        Limit("write_gb", 20, "HYSTCTL_MAX_WRITE_GB", "GB"),
        Limit("runs", 10_000, "HYSTCTL_MAX_RUNS", "runs"),
        Limit("operators", 10_000, "HYSTCTL_MAX_OPERATORS", "operators"),
        # a fit's operators: beyond a few hundred uniformly spaced thresholds the regressor
        # is rank deficient on any measured input, and 2M samples x 1000 is minutes
        Limit("fit_operators", 1000, "HYSTCTL_MAX_FIT_OPERATORS", "operators"),
        Limit("fit_mb", 2048, "HYSTCTL_MAX_FIT_MB", "MB"),
    )
}


def limit(
    name: str, overrides: Mapping[str, float] | None = None, *, error=HystctlError
) -> float:
    """The value of limit ``name``: ``overrides[name]``, else its environment variable, else
    its default.

    Parameters
    ----------
    name : str
        A key of :data:`LIMITS`.
    overrides : mapping, optional
        Per-job values (e.g. from a spec section), taking precedence over the environment.
    error : type of HystctlError
        Raised for an environment value that is not a positive number.

    Raises
    ------
    KeyError
        ``name`` is not a limit (a programming error, not a user's).
    HystctlError
        The environment variable is set but not a positive number.
    """
    lim = LIMITS[name]
    if overrides and overrides.get(name) is not None:
        return float(overrides[name])
    raw = os.environ.get(lim.env)
    if raw is None or raw.strip() == "":
        return float(lim.default)
    try:
        value = float(raw.replace("_", ""))
    except ValueError:
        value = math.nan
    if not (value > 0):  # also refuses nan
        raise error(
            f"{lim.env}={raw!r}: expected a positive number of {lim.unit} "
            f"(the default is {_num(lim.default)})"
        )
    return value


def _num(x: float) -> str:
    """``10,000,000`` for whole numbers below 1e15, ``1e+18`` beyond, ``0.25`` otherwise
    (exact integers of any size: a sweep's product can exceed the float range)."""
    if isinstance(x, int):
        return f"{x:,}" if abs(x) < 10**15 else f"1e+{len(str(abs(x))) - 1}"
    if math.isfinite(x) and x == int(x) and abs(x) < 1e15:
        return f"{int(x):,}"
    return f"{x:.4g}"


def _plain(x: float) -> str:
    """A number as an environment value :func:`limit` reads back (no thousands commas)."""
    return _num(x).replace(",", "")


def _bytes(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} bytes"


def _raise_hint(name: str, needed: float) -> str:
    lim = LIMITS[name]
    return f"raise the limit with {lim.env}={_plain(math.ceil(needed))} if this is intended"


def _where(where: str) -> str:
    return f"{where}: " if where else ""


@dataclass(frozen=True)
class RunSize:
    """The size of a job, computed from its numbers before anything is allocated.

    Attributes
    ----------
    samples_per_run : float
        Samples of the longest run (``floor(duration / dt)``); a float, as a hostile spec can
        ask for more than an int64 holds.
    runs : int
        Number of runs.
    columns : int
        Columns of each run's ``data.csv``.
    total_samples : float
        Samples over all runs.
    bytes_to_write : float
        Estimated bytes of all ``data.csv`` files [bytes]: samples x columns x
        :data:`BYTES_PER_VALUE`.
    memory_bytes : float
        Estimated peak memory of one run [bytes]: samples x :data:`BYTES_PER_SAMPLE_IN_MEMORY`.
    """

    samples_per_run: float
    runs: int
    columns: int
    total_samples: float
    bytes_to_write: float
    memory_bytes: float


def size_runs(duration: float, dt: float, *, runs: int = 1, columns: int = 7) -> RunSize:
    """Size ``runs`` runs of ``duration`` seconds sampled every ``dt`` seconds.

    Parameters
    ----------
    duration : float
        Length of the longest run [s].
    dt : float
        Sample time [s].
    runs : int
        Number of runs.
    columns : int
        Columns of ``data.csv`` (``t, r, u, y, r_n, u_n, y_n``: 7).

    Returns
    -------
    RunSize
        Infinite sizes when ``duration / dt`` is not finite (checked by :func:`check_runs_size`).
    """
    q = duration / dt if (math.isfinite(duration) and math.isfinite(dt) and dt > 0) else math.inf
    # a float, never an int: 1e300 s at 1e-10 s overflows to inf, which floor() cannot take
    # rounding error below the next whole sample counts as it: 2 s / 1e-9 s is
    # 1999999999.9999998 in floating point, and 2e9 samples
    n = float(math.floor(q + max(1e-9, q * 1e-15))) if math.isfinite(q) else math.inf
    total = n * runs
    return RunSize(
        samples_per_run=n,
        runs=runs,
        columns=columns,
        total_samples=total,
        bytes_to_write=total * columns * BYTES_PER_VALUE,
        memory_bytes=n * BYTES_PER_SAMPLE_IN_MEMORY,
    )


def size_signal(seconds: float, dt: float, sig, *, columns: int) -> RunSize:
    """:func:`size_runs` of a signal ``sig`` at ``dt``, or finer where the signal needs it.

    A spec that resolves its fastest component (``sig.max_frequency`` [Hz]) with fewer than
    :data:`MIN_SAMPLES_PER_PERIOD` samples is refused later
    (:func:`hystctl.spec.checks.check_spec`),
    but sampling it already costs per cycle (a staircase of a billion repeats is a list of 5e9
    levels), so it is sized as if sampled finely enough.
    """
    fmax = sig.max_frequency if sig is not None else 0.0
    if fmax > 0 and math.isfinite(fmax):
        dt = min(dt, 1.0 / (fmax * MIN_SAMPLES_PER_PERIOD))
    return size_runs(seconds, dt, columns=columns)


def check_runs_size(
    size: RunSize,
    *,
    where: str = "",
    overrides: Mapping[str, float] | None = None,
    error=HystctlError,
) -> RunSize:
    """Refuse a job beyond the ``samples``, ``total_samples`` or ``write_gb`` limits.

    Parameters
    ----------
    size : RunSize
        From :func:`size_runs`.
    where : str
        ``file:line: field`` of the value at fault (e.g. the spec's ``duration``), used as the
        message's prefix.
    overrides : mapping, optional
        Per-job limits (see :func:`limit`).
    error : type of HystctlError
        Raised when a limit is exceeded (exit code 2).

    Returns
    -------
    RunSize
        ``size``, unchanged, for chaining.
    """
    n = size.samples_per_run
    if not math.isfinite(n):
        raise error(f"{_where(where)}duration / dt is not a finite number of samples; "
                    "give a finite duration [s] and a positive dt [s]")
    cap = limit("samples", overrides, error=error)
    if n > cap:
        raise error(
            f"{_where(where)}a run of {_num(n)} samples is beyond the limit of {_num(cap)} "
            f"samples per run (about {_bytes(size.memory_bytes)} of memory and "
            f"{_bytes(n * size.columns * BYTES_PER_VALUE)} of data.csv); shorten the run or "
            f"raise dt, or {_raise_hint('samples', n)}"
        )
    cap = limit("total_samples", overrides, error=error)
    if size.total_samples > cap:
        raise error(
            f"{_where(where)}{size.runs:,} runs of {_num(n)} samples are "
            f"{_num(size.total_samples)} samples, beyond the limit of {_num(cap)} in all; "
            f"run fewer or shorter runs, or {_raise_hint('total_samples', size.total_samples)}"
        )
    cap_gb = limit("write_gb", overrides, error=error)
    if size.bytes_to_write > cap_gb * 1e9:
        raise error(
            f"{_where(where)}the runs would write about {_bytes(size.bytes_to_write)} of "
            f"data.csv, beyond the limit of {_num(cap_gb)} GB; run fewer or shorter runs, or "
            f"{_raise_hint('write_gb', size.bytes_to_write / 1e9)}"
        )
    return size


def check_sweep_size(
    lengths: Mapping[str, int],
    *,
    where: str = "",
    overrides: Mapping[str, float] | None = None,
    error=HystctlError,
) -> int:
    """Refuse a sweep whose cartesian product has more runs than the ``runs`` limit.

    Call it with the lengths of the sweep's lists *before* expanding them: the product is
    computed exactly (Python integers), so a sweep of a million runs is refused in
    microseconds instead of being built.

    Parameters
    ----------
    lengths : mapping of str to int
        ``{"controller": 4, "reference.frequency": 250000}``, in the order written.
    where : str
        ``file:line`` of the ``sweep:`` key.

    Returns
    -------
    int
        The number of runs (1 for an empty sweep).
    """
    n = math.prod(int(v) for v in lengths.values())
    cap = limit("runs", overrides, error=error)
    if n > cap:
        parts = " x ".join(f"{k}: {v:,}" for k, v in lengths.items())
        raise error(
            f"{_where(where)}sweep: expands to {_num(n)} runs ({parts}), beyond the limit of "
            f"{_num(cap)} runs; split the sweep into several specs, or "
            f"{_raise_hint('runs', n)}"
        )
    return n


def check_operators(
    n: int,
    *,
    where: str = "",
    overrides: Mapping[str, float] | None = None,
    error=HystctlError,
) -> int:
    """Refuse a model or fit with more operators (thresholds) than the ``operators`` limit.

    Parameters
    ----------
    n : int
        Number of operators (the length of ``thresholds``, or ``--operators N``).
    where : str
        What set it: ``"model.yaml:3: thresholds"`` or ``"--operators"``; the message names it.
    """
    cap = limit("operators", overrides, error=error)
    if n > cap:
        raise error(
            f"{_where(where)}{n:,} operators are beyond the limit of {_num(cap)} (the papers "
            f"use 5-10); use fewer, or {_raise_hint('operators', n)}"
        )
    return n


def check_fit_size(
    n_samples: int,
    n_operators: int,
    *,
    where: str = "",
    overrides: Mapping[str, float] | None = None,
    error=HystctlError,
) -> float:
    """Refuse an identification whose regressor matrix exceeds the ``fit_mb`` limit.

    The linear least-squares fit builds one float64 column per operator over the samples:
    ``n_samples x n_operators x 8`` bytes, before the solver's own copies.

    Returns
    -------
    float
        The regressor's size [bytes].
    """
    size = float(n_samples) * float(n_operators) * 8.0
    cap = limit("fit_mb", overrides, error=error)
    if size > cap * 1e6:
        raise error(
            f"{_where(where)}a fit of {n_operators:,} operators on {n_samples:,} samples needs a "
            f"{_bytes(size)} regressor, beyond the limit of {_num(cap)} MB; use fewer operators "
            f"or fewer samples, or {_raise_hint('fit_mb', size / 1e6)}"
        )
    return size
