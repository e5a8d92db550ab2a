"""A spec sized from its numbers alone, before anything is sampled (:mod:`hystctl.resources`)."""

from __future__ import annotations

import math

from hystctl.errors import SpecError
from hystctl.resources import (
    BYTES_PER_VALUE,
    RunSize,
    check_runs_size,
    size_runs,
    size_signal,
)
from hystctl.spec.schema import ExperimentSpec, LoadedSpec
from hystctl.stages import STAGES

#: columns of a run's data.csv before its ``inputs:`` (t, r, u, y and the DEA twin's r_n, u_n,
#: y_n): the size estimate's; a plant's own columns are known only once it is built
_BASE_COLUMNS = 7


def _length(s: ExperimentSpec) -> tuple[float, tuple[str, ...]]:
    """Simulated seconds of a run and the field that sets them, from the numbers alone (never
    from :attr:`ExperimentSpec.run_duration`, which a hostile spec can overflow)."""
    sig = s.signal
    name = "reference" if s.reference is not None else "drive"
    own = sig.own_duration()
    if own is not None:
        return float(own), (name, "repeats" if getattr(sig, "repeats", 1) > 1 else "frequency")
    if s.duration is not None:
        return float(s.duration), ("duration",)
    return s.cycles / sig.frequency, ("cycles",)


def size_spec(loaded: LoadedSpec, *, overrides=None) -> RunSize:
    """Size a spec's runs (and identification) from its numbers, and refuse past the limits.

    Nothing is sampled or allocated: the samples of each run are ``duration / dt`` (its
    ``duration``, ``cycles / frequency``, or the length a staircase fixes), the bytes of
    data.csv are samples x columns x :data:`hystctl.resources.BYTES_PER_VALUE`. The limits
    (:mod:`hystctl.resources`: samples per run, samples in all, GB written, operators and the
    fit's regressor of an ``identify`` stage) are raised with their environment variables,
    which the messages name. A spec cannot raise its own limits: a spec is a file a user may
    have been sent, and ``hystctl validate`` must be safe to run on it.

    Returns
    -------
    RunSize
        The runs' size (the identification's samples are checked, not added).

    Raises
    ------
    SpecError
        ``file:line: field: a run of N samples is beyond the limit of ...`` (exit code 2).
    """
    doc, base = loaded.doc, loaded.spec
    stage = base.model
    if stage is not None and stage.kind in STAGES:
        loaded.identify_bytes = STAGES.get(stage.kind).size(loaded, stage, overrides)
    if not loaded.runs:
        return RunSize(0, 0, _BASE_COLUMNS, 0, 0, 0)
    biggest, where, total, columns, lengths = None, "", 0.0, _BASE_COLUMNS, set()
    for run in loaded.runs:
        s = run.spec
        seconds, field_path = _length(s)
        cols = _BASE_COLUMNS + len(s.inputs)
        one = size_signal(seconds, s.dt, s.signal, columns=cols)
        if s.preroll is not None:  # simulated before the run, not written
            pre = size_runs(s.preroll.ramp + s.preroll.hold, s.dt)
            check_runs_size(pre, where=f"{doc.where(('preroll',))}: preroll",
                            overrides=overrides, error=SpecError)
        lengths.add(one.samples_per_run)
        if biggest is None or not one.samples_per_run <= biggest.samples_per_run:
            biggest, biggest_run = one, run.run_id
            where = f"{doc.where(field_path)}: {'.'.join(field_path)}"
        total += one.samples_per_run
        columns = max(columns, cols)
        if not math.isfinite(total):
            break
    if len(lengths) > 1:  # the sweep changes the length: say which run is the longest
        where += f" (run {biggest_run})"
    check_runs_size(biggest, where=where, overrides=overrides, error=SpecError)
    size = RunSize(
        samples_per_run=biggest.samples_per_run,
        runs=len(loaded.runs),
        columns=columns,
        total_samples=total,
        bytes_to_write=total * columns * BYTES_PER_VALUE,
        memory_bytes=biggest.memory_bytes,
    )
    at = doc.where(("sweep",)) + ": sweep" if base.sweep else where
    return check_runs_size(size, where=at, overrides=overrides, error=SpecError)
