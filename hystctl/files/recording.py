"""Recordings: columns of a measured data file on a uniform time axis, read once per process.

A replay plant (:mod:`hystctl.plants.replay`) and a recorded signal
(:mod:`hystctl.signals.recorded`) play a recording back sample by sample, so its samples must be
evenly spaced: the time column (or ``sample_rate``) is checked to step by its median sample
time within 1 % (ordinary logger jitter; the same rule as ``hystctl identify`` for
rate-dependent models). A spec is checked, then each of its runs builds its parts again,
sometimes in worker processes, so a recording is read once per process and kept, keyed by the
file's resolved path, size and modification time and the read options: an edited file is read
again. The arrays handed out are read-only.

Files are read by :func:`hystctl.files.datafile.read_table` (CSV/TSV with or without a header,
decimal commas, MATLAB ``.mat`` v5 and v7.3, HDF5, ``.npz``), with its messages.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from hystctl.errors import DataError

__all__ = ["Recording", "read_recording", "spec_terms", "JITTER"]

#: largest deviation of a sample step from the median sample time, as a fraction of it
JITTER = 0.01


@dataclass(frozen=True)
class Recording:
    """Selected columns of a data file.

    Attributes
    ----------
    source : str
        The file (as resolved).
    columns : dict of ndarray
        ``{key: values}``, shape (n,) each, read-only, in the file's units.
    names : dict of str
        ``{key: the file's column or variable name}``.
    t : ndarray or None
        Sample times in s (read-only), when the file has a time axis.
    dt : float or None
        The median sample time in s (``None`` without a time axis).
    sha256 : str
        Hex digest of the file's bytes (provenance in ``meta.json``).
    options : dict
        The read options that differ from the defaults.
    """

    source: str
    columns: dict[str, np.ndarray]
    names: dict[str, str]
    t: np.ndarray | None
    dt: float | None
    sha256: str
    options: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(next(iter(self.columns.values())).size)

    def describe(self) -> dict:
        """Plain data for ``meta.json``: file, digest, columns, samples, sample time."""
        d = {"file": self.source, "sha256": self.sha256, "columns": dict(self.names),
             "samples": self.n}
        if self.dt is not None:
            d.update(dt_s=self.dt, t_first_s=float(self.t[0]))
        if self.options:
            d["read"] = dict(self.options)
        return d


_OPTION = re.compile(r"--(decimal|delimiter|encoding|sample-rate|time-unit|time|start|stop)"
                     r"\b:?")


def spec_terms(message: str) -> str:
    """A data-file message in a spec's words: ``--decimal ,`` becomes ``decimal: ,`` (the
    reader's messages name the command-line options of ``hystctl identify``)."""
    return _OPTION.sub(lambda m: m.group(1).replace("-", "_") + ":", message)


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_uniform(t: np.ndarray, dt: float, src: str, time_name: str) -> None:
    steps = np.diff(t)
    dev = np.abs(steps - dt)
    worst = int(np.argmax(dev))
    if dev[worst] > JITTER * dt:
        raise DataError(
            f"{src}: time column {time_name!r}: sample {worst + 1} is {steps[worst]:g} s after "
            f"the previous one, the median step is {dt:g} s; a recording is played back at one "
            "sample time, so resample it evenly first"
        )


def read_recording(path: str | Path, columns: dict[str, str | int], *,
                   time: str | int | None = None, sample_rate: float | None = None,
                   time_unit: str = "s", decimal: str = "auto", delimiter: str = "auto",
                   encoding: str = "utf-8", start: float | None = None,
                   stop: float | None = None, labels: dict[str, str] | None = None
                   ) -> Recording:
    """Read ``columns`` of a data file as a recording (cached per process).

    Parameters
    ----------
    path : str or Path
        The data file.
    columns : dict
        ``{key: column name, 0-based index or .mat variable}``.
    time : str or int, optional
        The time column (strictly increasing, evenly spaced within 1 %).
    sample_rate : float, optional
        Samples per second (Hz) when the file has no time column.
    time_unit, decimal, delimiter, encoding, start, stop
        As :func:`hystctl.files.datafile.read_table`.
    labels : dict, optional
        How messages name each selection (``{"u": "plant.params.input"}``).

    Returns
    -------
    Recording

    Raises
    ------
    DataError
        Missing or unreadable file, unknown column, non-numbers, a time column that does not
        increase or is not evenly spaced (each message names the file and the column).
    InputError
        A bad read option.
    """
    p = Path(path)
    try:
        st = p.resolve().stat()
        key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        key = (str(p), -1, -1)  # read_table names the problem
    opts = (("time", time), ("sample_rate", sample_rate), ("time_unit", time_unit),
            ("decimal", decimal), ("delimiter", delimiter), ("encoding", encoding),
            ("start", start), ("stop", stop))
    return _read(key, str(p), tuple(sorted(columns.items(), key=lambda kv: kv[0])), opts,
                 tuple(sorted((labels or {}).items())))


@lru_cache(maxsize=8)
def _read(key, path: str, columns: tuple, opts: tuple, labels: tuple) -> Recording:
    from hystctl.files.datafile import read_table

    o = dict(opts)
    df = read_table(path, columns=dict(columns), labels=dict(labels), min_samples=2, **o)
    cols = {}
    for k, _ in columns:
        a = df[k].to_numpy(dtype=float).copy()
        a.flags.writeable = False
        cols[k] = a
    t = dt = None
    if "t" in df:
        t = df["t"].to_numpy(dtype=float).copy()
        t.flags.writeable = False
        dt = float(df.attrs["dt"])
        if not (math.isfinite(dt) and dt > 0):  # pragma: no cover - read_table checks
            raise DataError(f"{path}: no usable sample time")
        if o["time"] is not None:
            _check_uniform(t, dt, path, str(o["time"]))
    defaults = {"time": None, "sample_rate": None, "time_unit": "s", "decimal": "auto",
                "delimiter": "auto", "encoding": "utf-8", "start": None, "stop": None}
    used = {k: v for k, v in o.items() if v != defaults[k]}
    return Recording(source=path, columns=cols, names=dict(df.attrs["names"]), t=t, dt=dt,
                     sha256=_digest(Path(path)), options=used)
