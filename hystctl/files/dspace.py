"""dSPACE ControlDesk captures in MATLAB ``.mat`` files, read as the lab saved them.

ControlDesk (and the older ControlDesk Next Generation / TRACE export) saves a measurement as
one MATLAB struct, named after the recording, with

``X``
    the time axis: a struct (``Name``, ``Unit``, ``Data``: 1 x n samples in s); with several
    rasters, a struct array (one time axis per raster).
``Y``
    the signals: a 1 x K struct array whose elements have ``Name`` (the block path in the
    model, e.g. ``"Model Root"/"Pdrag"/"In1"``; some exports put line breaks or other
    control characters inside it), ``Data`` (1 x n), often ``Unit``, ``Raster``, ``XIndex``
    (the 1-based ``X`` element of its time axis).
``Capture`` (or ``Description.Capture``)
    capture settings, among them ``SamplingPeriod`` in s.

A signal is chosen by

* its **block name**: a component of the path with control characters and quotes dropped
  (``Pdrag``); it must name exactly one signal (``In1`` usually names many: the message lists
  them);
* its **full path**, with or without the quotes (``"Model Root"/"Pdrag"/"In1"`` or
  ``Model Root/Pdrag/In1``), control characters dropped;
* its **position**, ``Y(3)``: 1-based as in MATLAB.

With several captures in one file, prefix the choice with the variable's name
(``run1.Pdrag``). ``X`` selects the time axis. The sample times come from ``X`` (of the
signal's raster), else from ``SamplingPeriod``. A choice that matches nothing lists every
signal by position, block path and unit.

This module only looks at what :func:`scipy.io.loadmat` returned (``simplify_cells=True``);
:mod:`hystctl.files.binary` calls it and does the numeric checks.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import DataError

__all__ = ["Capture", "find_captures", "clean_name", "path_parts"]

_CONTROL = re.compile(r"[\x00-\x1f\x7f]")
_POSITION = re.compile(r"^\s*Y\s*\(\s*(\d+)\s*\)\s*$")


def clean_name(text) -> str:
    """A ``Name`` field as text: char rows joined, control characters dropped, stripped."""
    if isinstance(text, bytes):
        text = text.decode("latin-1")
    if isinstance(text, np.ndarray):
        text = "".join(str(t) for t in text.ravel())
    return _CONTROL.sub("", str(text)).strip()


def path_parts(name: str) -> list[str]:
    """The components of a block path: ``'"Model Root"/"Pdrag"/"In1"'`` -> three names.

    A ``/`` inside quotes belongs to the name (Simulink block names may hold one).
    """
    parts, cur, quoted = [], [], False
    for ch in name:
        if ch == '"':
            quoted = not quoted
        elif ch == "/" and not quoted:
            parts.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur).strip())
    return [p for p in parts if p]


@dataclass
class _Signal:
    position: int  # 1-based
    name: str  # control characters dropped
    data: object = field(repr=False)
    unit: str = ""
    xindex: int = 1

    @property
    def path(self) -> str:
        """The path without quotes: ``Model Root/Pdrag/In1``."""
        return "/".join(path_parts(self.name))


@dataclass
class Capture:
    """One ControlDesk capture struct (module docstring).

    Attributes
    ----------
    variable : str
        The struct's variable name in the file.
    signals : list
        The ``Y`` elements, in file order.
    times : list
        The ``X`` elements' ``Data`` (one per raster; may be empty).
    sampling_period : float or None
        ``Capture.SamplingPeriod`` in s, when the file has it.
    """

    variable: str
    signals: list = field(default_factory=list)
    times: list = field(default_factory=list, repr=False)
    sampling_period: float | None = None

    def listing(self) -> str:
        """Every signal as ``Y(i) Model Root/Pdrag/In1 [unit]``, for messages."""
        rows = [f"Y({s.position}) {s.path}" + (f" [{s.unit}]" if s.unit else "")
                for s in self.signals]
        return "; ".join(rows) if rows else "(no signals)"

    def _lookup(self, sel: str, src: str, what: str) -> _Signal:
        m = _POSITION.match(sel)
        if m:
            i = int(m.group(1))
            if not 1 <= i <= len(self.signals):
                raise DataError(f"{src}: {what} signal {sel!r}: capture {self.variable!r} has "
                                f"{len(self.signals)} signals, Y(1)..Y({len(self.signals)}) "
                                f"(1-based, as in MATLAB): {self.listing()}")
            return self.signals[i - 1]
        want = clean_name(sel)
        want_path = "/".join(path_parts(want))
        full = [s for s in self.signals if s.name == want or s.path == want_path]
        if len(full) == 1:
            return full[0]
        hits = full or [s for s in self.signals if want in path_parts(s.name)]
        if len(hits) == 1:
            return hits[0]
        if hits:
            which = ", ".join(f"Y({s.position}) {s.path}" for s in hits)
            raise DataError(f"{src}: {what} signal {sel!r} names {len(hits)} signals of capture "
                            f"{self.variable!r} ({which}); choose one by its full path or its "
                            "position Y(i)")
        raise DataError(f"{src}: {what} signal {sel!r} not found in the dSPACE capture "
                        f"{self.variable!r}; its signals (by block name, full path or "
                        f"position): {self.listing()}")

    def column(self, sel, src: str, what: str) -> tuple[np.ndarray, str, int]:
        """The chosen signal's samples, its path (for messages) and its raster (``XIndex``).

        Raises
        ------
        DataError
            Not found, ambiguous, or not a numeric vector (named with the signal's path).
        """
        if not isinstance(sel, str):
            raise DataError(f"{src}: {what}: {sel!r}: the signals of a dSPACE capture are chosen "
                            "by block name, full path or position Y(i) (1-based), e.g. 'Y(3)'")
        s = self._lookup(sel, src, what)
        return _vector(s.data, src, f"{what} signal Y({s.position}) {s.path!r}"), s.path, \
            s.xindex

    def time(self, xindex: int, n: int, src: str) -> tuple[np.ndarray, str]:
        """Sample times in s for a raster of ``n`` samples: ``X(xindex).Data``, else
        ``k * SamplingPeriod``; returns the times and where they came from.

        Raises
        ------
        DataError
            Neither is in the capture, or ``X``'s length differs from the signals'.
        """
        if 1 <= xindex <= len(self.times) and self.times[xindex - 1] is not None:
            t = _vector(self.times[xindex - 1], src, f"time axis X({xindex})")
            if t.size != n:
                raise DataError(f"{src}: the time axis X({xindex}) of capture "
                                f"{self.variable!r} has {t.size} samples, the chosen signals "
                                f"{n}")
            return t, f"X({xindex}).Data"
        if self.sampling_period is not None and self.sampling_period > 0:
            return np.arange(n) * self.sampling_period, "Capture.SamplingPeriod"
        raise DataError(f"{src}: capture {self.variable!r} has no time axis (X.Data) and no "
                        "Capture.SamplingPeriod; give --sample-rate HZ")


def _vector(v, src: str, what: str) -> np.ndarray:
    a = np.asarray(v)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool) \
            or np.iscomplexobj(a):
        raise DataError(f"{src}: {what} is not real numbers ({a.dtype})")
    if a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1) or a.size == 0:
        raise DataError(f"{src}: {what} has shape {a.shape}; expected a vector (1 x n)")
    a = a.astype(float).ravel()
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{src}: {what}: element {i + 1} (1-based) is {a[i]!r}; NaN or "
                        "infinite")
    return a


def _elements(v) -> list:
    """A struct array as loadmat(simplify_cells=True) gives it: a dict (1 x 1) or a list."""
    if isinstance(v, dict):
        return [v]
    if isinstance(v, (list, tuple)):
        return list(v)
    if isinstance(v, np.ndarray) and v.dtype == object:
        return list(v.ravel())
    return []


def _period(struct: dict) -> float | None:
    for holder in (struct.get("Capture"), (struct.get("Description") or {}).get("Capture")
                   if isinstance(struct.get("Description"), dict) else None):
        if isinstance(holder, dict) and "SamplingPeriod" in holder:
            try:
                return float(np.asarray(holder["SamplingPeriod"], dtype=float).ravel()[0])
            except (TypeError, ValueError, IndexError):
                return None
    return None


def find_captures(data: dict) -> dict[str, Capture]:
    """The ControlDesk captures among a ``.mat`` file's top-level variables.

    A capture is a struct with a field ``Y`` whose elements all have ``Name`` and ``Data``.
    """
    out: dict[str, Capture] = {}
    for var, value in data.items():
        if var.startswith("__") or not isinstance(value, dict) or "Y" not in value:
            continue
        ys = _elements(value["Y"])
        if not ys or not all(isinstance(e, dict) and "Name" in e and "Data" in e for e in ys):
            continue
        sigs = []
        for i, e in enumerate(ys, start=1):
            try:
                xi = int(np.asarray(e.get("XIndex", 1)).ravel()[0])
            except (TypeError, ValueError, IndexError):
                xi = 1
            sigs.append(_Signal(i, clean_name(e["Name"]), e["Data"],
                                clean_name(e.get("Unit", "")) if e.get("Unit") is not None
                                else "", xi))
        xs = [e.get("Data") if isinstance(e, dict) else None for e in _elements(value.get("X"))]
        out[var] = Capture(var, sigs, xs, _period(value))
    return out
