"""Run folders: a summary, and per run the data (written as it is produced) and metadata.

Layout of ``hystctl track SPEC --out DIR``::

    DIR/summary.csv            one row per run (SUMMARY_COLUMNS), fixed order and formatting
    DIR/identify/model.yaml    the model identified by an ``identify`` stage (if any)
    DIR/identify/fit.json      its fit errors (FitResult.to_dict())
    DIR/identify/data.csv      its excitation: t, u, y, u_n, y_n, used
    DIR/<run-id>/data.csv      t, r, u, y (+ normalized columns), appended chunk by chunk
    DIR/<run-id>/meta.json     resolved spec, versions, seed, status, timing

``meta.json`` is rewritten atomically at each status change: RUNNING -> COMPLETED, FAILED
or INTERRUPTED. ``data.csv`` is flushed after every chunk, so a run that fails or is
interrupted keeps every sample simulated before that. Numbers are written with a fixed format
(:data:`DATA_FORMAT`, :data:`SUMMARY_FORMATS`) so the same runs give byte-identical files.
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "SUMMARY_COLUMNS",
    "DATA_FORMAT",
    "DATA_DECIMALS",
    "format_block",
    "STATUSES",
    "DataWriter",
    "write_json_atomic",
    "write_meta",
    "read_meta",
    "versions",
    "format_summary",
    "write_summary",
]

#: columns of summary.csv, in order
SUMMARY_COLUMNS = (
    "experiment",
    "run",
    "index",
    "plant",
    "controller",
    "reference",
    "frequency_hz",
    "seed",
    "e_rms_pct",
    "e_m_pct",
    "max_abs",
    "mean_abs",
    "window",
    "window_start_s",
    "window_end_s",
    "n_samples",
    "status",
    "error",
)

#: decimals of every number in data.csv: fixed-point, trailing zeros dropped (1e-9 mm, kV or
#: s: orders of magnitude below the sensor noise, and exact on a 1 ms time grid)
DATA_DECIMALS = 9
#: numbers at or beyond this magnitude are written with DATA_FORMAT instead
_FIXED_MAX = 1e9
DATA_FORMAT = "%.17g"

#: printf formats of summary.csv's numeric columns
SUMMARY_FORMATS = {
    "frequency_hz": "%.6g",
    "e_rms_pct": "%.4f",
    "e_m_pct": "%.4f",
    "max_abs": "%.6g",
    "mean_abs": "%.6g",
    "window_start_s": "%.6g",
    "window_end_s": "%.6g",
}

STATUSES = ("PENDING", "RUNNING", "COMPLETED", "FAILED", "INTERRUPTED")


def _format_kernel():
    from numba import njit

    @njit(cache=True)
    def kernel(block, decimals, out):  # pragma: no cover - compiled
        scale = 10**decimals
        pos = 0
        n, m = block.shape
        digits = np.empty(32, dtype=np.uint8)
        for i in range(n):
            for j in range(m):
                x = block[i, j]
                if x != x:
                    out[pos] = 110  # "nan"
                    out[pos + 1] = 97
                    out[pos + 2] = 110
                    pos += 3
                else:
                    if x < 0:
                        out[pos] = 45  # "-"
                        pos += 1
                        x = -x
                    q = np.int64(np.floor(x * scale + 0.5))
                    ip = q // scale
                    fp = q - ip * scale
                    # integer part
                    nd = 0
                    if ip == 0:
                        digits[0] = 48
                        nd = 1
                    while ip > 0:
                        digits[nd] = 48 + ip % 10
                        ip //= 10
                        nd += 1
                    for d in range(nd - 1, -1, -1):
                        out[pos] = digits[d]
                        pos += 1
                    # fraction without trailing zeros
                    if fp > 0:
                        nf = decimals
                        while fp % 10 == 0:
                            fp //= 10
                            nf -= 1
                        out[pos] = 46  # "."
                        pos += 1
                        for d in range(nf - 1, -1, -1):
                            out[pos + d] = 48 + fp % 10
                            fp //= 10
                        pos += nf
                out[pos] = 44 if j < m - 1 else 10  # "," or newline
                pos += 1
        return pos

    return kernel


_KERNEL = None


def format_block(block: np.ndarray) -> bytes:
    """CSV rows of a 2-D float array: fixed-point with :data:`DATA_DECIMALS` decimals.

    The same numbers always give the same bytes (the formatting is exact integer arithmetic
    on the rounded value), and it is ~20x faster than :func:`numpy.savetxt` (compiled).
    Trailing zeros are dropped (``0.5``, ``12``); ``-0`` prints as ``0`` unless the rounded
    value is non-zero.
    """
    global _KERNEL
    block = np.ascontiguousarray(block, dtype=float)
    if block.size == 0:
        return b""
    finite = block[np.isfinite(block)]
    if np.isinf(block).any() or (finite.size and np.abs(finite).max() >= _FIXED_MAX):
        import io

        buf = io.StringIO()
        np.savetxt(buf, block, fmt=DATA_FORMAT, delimiter=",")
        return buf.getvalue().encode()
    # values that round to zero lose their sign: "-0" would differ from "0" for no reason
    block = np.where(np.abs(block) < 0.5 * 10.0**-DATA_DECIMALS, 0.0, block)
    if _KERNEL is None:
        _KERNEL = _format_kernel()
    out = np.empty(block.size * 32 + block.shape[0], dtype=np.uint8)
    n = _KERNEL(block, DATA_DECIMALS, out)
    return out[:n].tobytes()


class DataWriter:
    """Append columns of samples to a CSV file, flushing after every chunk.

    Parameters
    ----------
    path : Path
        The file (created, with a header line).
    columns : sequence of str
        Column names, in order.
    """

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.rows = 0
        self._fh: IO[bytes] | None = self.path.open("wb")
        self._fh.write((",".join(self.columns) + "\n").encode())
        self._fh.flush()

    def append(self, data: Mapping[str, np.ndarray]) -> None:
        """Write one chunk: ``data[name]`` for every column, all the same length."""
        block = np.column_stack([np.asarray(data[c], dtype=float) for c in self.columns])
        if block.shape[0] == 0:
            return
        self._fh.write(format_block(block))
        self._fh.flush()
        self.rows += block.shape[0]

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> DataWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` through a temporary file and a rename (never half written)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n",
                   encoding="utf-8")
    tmp.replace(path)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


def versions() -> dict[str, str]:
    """Versions of hystctl and the numerical libraries a result depends on."""
    from importlib.metadata import PackageNotFoundError, version

    import hystctl

    out = {"hystctl": hystctl.__version__, "python": platform.python_version()}
    # package metadata, not imports: a worker process should not import pandas to say this
    for name in ("numpy", "numba", "llvmlite", "scipy", "pandas"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover
            out[name] = "not installed"
    return out


def write_meta(folder: Path, meta: dict[str, Any]) -> None:
    """Write ``folder/meta.json`` atomically."""
    write_json_atomic(Path(folder) / "meta.json", meta)


def read_meta(folder: Path) -> dict[str, Any]:
    """Read ``folder/meta.json``."""
    return json.loads((Path(folder) / "meta.json").read_text(encoding="utf-8"))


def _fmt(col: str, value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            return ""
        return SUMMARY_FORMATS.get(col, "%.6g") % value
    text = str(value)
    if any(c in text for c in ',"\n'):
        text = '"' + text.replace('"', '""').replace("\n", " ") + '"'
    return text


def format_summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """summary.csv text: rows sorted by ``index``, :data:`SUMMARY_COLUMNS`, fixed formats."""
    lines = [",".join(SUMMARY_COLUMNS)]
    for row in sorted(rows, key=lambda r: r["index"]):
        lines.append(",".join(_fmt(c, row.get(c)) for c in SUMMARY_COLUMNS))
    return "\n".join(lines) + "\n"


def write_summary(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write summary.csv atomically (see :func:`format_summary`)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(format_summary(rows), encoding="utf-8")
    tmp.replace(path)
