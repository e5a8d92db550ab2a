"""Binary data files: MATLAB ``.mat`` (v4 to v7.3), HDF5 and ``.npz``, one variable per column.

``.mat`` (MATLAB v4-v7.2, :func:`scipy.io.loadmat`; v7.3 and plain HDF5 ``.h5``/``.hdf5``
files, :mod:`h5py`) and ``.npz`` (:func:`numpy.load`, no pickles) are selected by variable
name; a field of a MATLAB struct is ``name.field`` (``rec.u``; HDF5 groups likewise). Each
selected variable must be a real numeric vector: shape ``(n,)``, ``(n, 1)`` or ``(1, n)`` as
MATLAB shows it. A variable's declared shape is checked against the sample limit before any
of it is read.

*dSPACE ControlDesk captures* (a ``.mat`` struct with ``X`` the time axis and ``Y(i)`` with
``Name`` and ``Data``, :mod:`hystctl.files.dspace`): a signal is chosen by its block name with
control characters dropped (``Pdrag``), its full block path, or its position ``Y(3)``
(1-based, as in MATLAB); ``VAR.`` in front picks one of several captures. The table gets
``t`` from ``X`` (else ``Capture.SamplingPeriod``) unless ``sample_rate=`` is given; a
choice that matches no signal, or several, lists the capture's signals.

:func:`read_variables` is this module's entry point; :func:`hystctl.files.datafile.read_table`
calls it and does the checks common to every format (time axis, window, sample count).
:func:`write_mat` writes a MAT 5 file whose bytes depend on the data only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hystctl.errors import DataError
from hystctl.files.dspace import find_captures
from hystctl.files.source import open_error
from hystctl.resources import limit

__all__ = ["read_variables", "Variables", "write_mat", "MAT_SUFFIXES", "HDF5_SUFFIXES",
           "NPZ_SUFFIXES", "SUFFIXES"]

MAT_SUFFIXES = (".mat",)
HDF5_SUFFIXES = (".h5", ".hdf5")
NPZ_SUFFIXES = (".npz",)
#: every suffix read as a binary file (anything else is read as a text table)
SUFFIXES = MAT_SUFFIXES + HDF5_SUFFIXES + NPZ_SUFFIXES

Selector = str | int


class Variables(NamedTuple):
    """The selected variables of a binary file, as :func:`read_variables` returns them."""

    #: output name -> the variable's values, float64
    values: dict[str, np.ndarray]
    #: output name -> how messages call it (``"variable 'u'"``, ``"signal 'Pdrag'"``)
    where: dict[str, str]
    #: output name -> the file's variable (or dSPACE block) name
    names: dict[str, str]
    #: ``(capture, raster)`` whose ``X`` gives the time axis (a dSPACE capture), else None
    capture_time: tuple | None


def read_variables(path: Path, src: str,
                   wanted: Sequence[tuple[str | None, Selector, str]]) -> Variables:
    """The selected variables of a ``.mat``, HDF5 or ``.npz`` file, each a finite vector.

    Parameters
    ----------
    path : Path
        A regular file whose suffix is one of :data:`SUFFIXES`.
    src : str
        How messages name the file.
    wanted : sequence of (name, selector, label)
        Output name (None: the selector), variable name (``rec.u``) or dSPACE signal, and
        how messages call the selection (``"--input"``). The name ``"t"`` may select a
        capture's ``X``: its time axis is then returned in ``capture_time``, not read here.

    Raises
    ------
    DataError
        One message naming the file and the variable; selected variables of unequal lengths.
    """
    suffix = path.suffix.lower()
    caps: dict = {}
    capture_time = None  # (capture, raster) whose X gives t
    if suffix in MAT_SUFFIXES:
        data, caps = _read_mat_captures(path, src, [str(sel) for _, sel, _ in wanted])
    elif suffix in HDF5_SUFFIXES:
        data = _read_hdf5(path, src)
    else:
        data = _read_npz(path, src)
    out: dict[str, np.ndarray] = {}
    where: dict[str, str] = {}
    names_of: dict[str, str] = {}
    for name, sel, what in wanted:
        key = name or str(sel)
        if name == "t" and _is_capture_time(caps, sel):
            capture_time = (_capture_of(caps, sel, src, what)[0], None)
            continue
        if caps and not (isinstance(sel, str) and sel in data):
            cap, inner = _capture_of(caps, sel, src, what)
            out[key], spath, raster = cap.column(inner, src, what)
            where[key] = f"signal {spath!r}"
            names_of[key] = spath.split("/")[-2] if spath.count("/") >= 1 else spath
            if capture_time is None or capture_time[1] is None:
                capture_time = (capture_time[0] if capture_time else cap, raster)
            continue
        out[key] = _var_column(data, sel, src, what)
        where[key] = f"variable {sel!r}"
        names_of[key] = str(sel)
    lengths = {k: v.size for k, v in out.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{where[k]} has {n}" for k, n in lengths.items())
        raise DataError(f"{src}: the selected variables have unequal lengths ({desc} samples)")
    return Variables(out, where, names_of, capture_time)


def write_mat(path: str, columns: dict[str, np.ndarray]) -> None:
    """Write ``columns`` as a MAT 5 file, one column vector per variable, at ``path``.

    MAT 5 files start with 116 bytes of free text that scipy fills with the creation time; a
    fixed text makes the same data give the same bytes (reproducible ``data/`` files).
    """
    import scipy.io  # scipy.io is slow to import: only when a file is written

    scipy.io.savemat(path, columns, oned_as="column")
    text = b"MATLAB 5.0 MAT-file, written by hystctl"
    with open(path, "r+b") as fh:
        fh.write(text.ljust(116, b" "))


# -- reading each format ------------------------------------------------------------------------
def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            if not k.startswith("__"):
                _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def _check_declared(src: str, name: str, shape: tuple) -> None:
    """Refuse a variable whose declared shape holds more values than the sample limit,
    before any of it is read (a 2 kB compressed file can declare 1e9 samples)."""
    n = math.prod(int(d) for d in shape)
    cap = limit("samples", error=DataError)
    if n > cap:
        raise DataError(f"{src}: variable {name!r} declares shape {tuple(shape)}, {n:,} values, "
                        f"beyond the limit of {int(cap):,} samples; select a shorter record, "
                        "or raise HYSTCTL_MAX_SAMPLES if this is intended")


def _read_mat_captures(path: Path, src: str, names: Sequence[str] | None = None
                       ) -> tuple[dict, dict]:
    """The flattened variables of a ``.mat`` file and its dSPACE captures (:mod:`.dspace`).

    With ``names`` (the selectors), only the variables they name are read, each sized first
    (:func:`_check_declared`); a selector that names no variable of the file (a dSPACE
    signal such as ``Pdrag`` or ``Y(3)``, inside a capture's struct) has every variable read,
    each still sized first.
    """
    import scipy.io  # slow to import: only when a .mat file is read

    if not path.exists():
        raise DataError(f"{src}: no such file")
    if path.is_dir():
        raise DataError(f"{src}: is a directory, expected a .mat file")
    try:
        tops, others = None, []
        if names is not None:  # only the selected variables are read, each sized first
            tops = sorted({str(n).split(".")[0] for n in names})
            found = scipy.io.whosmat(str(path))
            if not {name for name, _, _ in found} & set(tops):
                tops = None  # dSPACE signals live inside a capture's struct: read them all
            for name, shape, _ in found:
                if tops is None or name in tops:
                    _check_declared(src, name, shape)
                else:
                    others.append(name)
        data = scipy.io.loadmat(str(path), simplify_cells=True, variable_names=tops)
    except DataError:
        raise
    except NotImplementedError:  # MATLAB v7.3: an HDF5 file behind a 512-byte header
        return _read_hdf5(path, src), {}
    except OSError as exc:
        raise open_error(exc, src, "a .mat file") from None
    except Exception as exc:  # scipy raises ValueError, MatReadError, TypeError ...
        raise DataError(f"{src}: cannot read as a MATLAB .mat file: {exc}") from None
    out: dict[str, np.ndarray] = {}
    _flatten("", data, out)
    for name in others:  # not read: named in a message listing the file's variables
        out.setdefault(name, _UNREAD)
    return out, find_captures(data)


# -- dSPACE ControlDesk captures (hystctl.files.dspace)
def _capture_of(caps: dict, sel, src: str, what: str):
    """``(capture, selector within it)``: the one capture, or the one its prefix names."""
    if isinstance(sel, str):
        var, dot, rest = sel.partition(".")
        if dot and var in caps and rest:
            return caps[var], rest
    if len(caps) == 1:
        return next(iter(caps.values())), sel
    raise DataError(f"{src}: {what} {sel!r}: the file holds {len(caps)} dSPACE captures "
                    f"({', '.join(sorted(caps))}); prefix the signal with one, e.g. "
                    f"{sorted(caps)[0]}.Y(1)")


def _is_capture_time(caps: dict, sel) -> bool:
    if not (caps and isinstance(sel, str)):
        return False
    var, dot, rest = sel.partition(".")
    return sel.strip() == "X" or (dot and var in caps and rest.strip() == "X")


#: a variable of a .mat file that was not selected, hence not read
_UNREAD = np.zeros(0)


class _H5Var:
    """A variable of an HDF5 / MATLAB v7.3 file: read only when selected."""

    def __init__(self, path: Path, name: str, shape: tuple, dtype, mclass: str, empty: bool):
        self.path, self.name, self.mclass, self.empty = path, name, mclass, empty
        # MATLAB writes column-major arrays, so h5py sees them transposed: report MATLAB's shape
        self.shape = tuple(reversed(shape)) if mclass else tuple(shape)
        self.dtype = dtype

    def read(self) -> np.ndarray:
        import h5py

        _check_declared(str(self.path), self.name, self.shape)
        if self.empty:
            return np.zeros((0,))
        with h5py.File(self.path, "r") as f:
            return np.asarray(f[self.name.replace(".", "/")][()])


def _read_hdf5(path: Path, src: str) -> dict[str, _H5Var]:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        if not path.exists():
            raise DataError(f"{src}: no such file") from None
        raise DataError(f"{src}: cannot read as a MATLAB v7.3 / HDF5 file: {exc}") from None
    out: dict[str, _H5Var] = {}
    with f:
        def visit(name, obj):
            if name.startswith("#") or "/#" in name:  # MATLAB's references and subsystem
                return
            if isinstance(obj, h5py.Dataset):
                mclass = obj.attrs.get("MATLAB_class", b"")
                mclass = mclass.decode() if isinstance(mclass, bytes) else str(mclass)
                empty = bool(obj.attrs.get("MATLAB_empty", 0))
                out[name.replace("/", ".")] = _H5Var(path, name.replace("/", "."), obj.shape,
                                                      obj.dtype, mclass, empty)

        f.visititems(visit)
    return out


class _NpzVar:
    """An array of a ``.npz`` file: its declared shape and dtype from the ``.npy`` header,
    decompressed only when selected (and only when its shape is within the limits)."""

    mclass, empty = "", False

    def __init__(self, path: Path, name: str, shape: tuple, dtype):
        self.path, self.name, self.shape, self.dtype = path, name, tuple(shape), dtype

    def read(self) -> np.ndarray:
        _check_declared(str(self.path), self.name, self.shape)
        try:
            with np.load(self.path, allow_pickle=False) as z:
                return z[self.name]
        except Exception as exc:  # BadZipFile, zlib.error, ValueError: a damaged member
            raise DataError(f"{self.path}: cannot read variable {self.name!r} of the .npz "
                            f"file: {exc}") from None


def _npz_header(z, name: str) -> tuple[tuple, np.dtype]:
    """The shape and dtype an ``.npz`` member declares, read from its header alone."""
    with z.zip.open(f"{name}.npy") as fh:
        version = np.lib.format.read_magic(fh)
        read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read(fh)
    return shape, dtype


def _read_npz(path: Path, src: str) -> dict[str, _NpzVar]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: _NpzVar(path, k, *_npz_header(z, k)) for k in z.files}
    except OSError as exc:
        if isinstance(exc, (FileNotFoundError, IsADirectoryError)):
            raise open_error(exc, src, "a .npz file") from None
        raise DataError(f"{src}: cannot read as a NumPy .npz file: {exc}") from None
    except Exception as exc:  # BadZipFile, EOFError; ValueError: object arrays need pickles
        raise DataError(f"{src}: cannot read as a NumPy .npz file: {exc}") from None


def _var_column(data: dict, sel: Selector, src: str, what: str) -> np.ndarray:
    names = sorted(data)
    if not isinstance(sel, str) or sel not in data:
        shown = ", ".join(repr(n) for n in names[:40]) + (", ..." if len(names) > 40 else "")
        raise DataError(
            f"{src}: {what} variable {sel!r} not found; variables in the file: "
            f"{shown or '(none)'} (variables are chosen by name; a struct field as name.field)"
        )
    v = data[sel]
    if isinstance(v, _H5Var | _NpzVar):
        shape, mclass = v.shape, v.mclass
        if mclass in ("char", "cell", "struct", "function_handle") or v.dtype.names:
            what_is = "complex" if v.dtype.names and "imag" in v.dtype.names else (
                mclass or "compound")
            raise DataError(f"{src}: variable {sel!r} is {what_is}, expected real numbers")
        if len(shape) > 2 or (len(shape) == 2 and min(shape) != 1) or v.empty:
            raise DataError(f"{src}: variable {sel!r} has shape {shape if not v.empty else (0,)}"
                            "; expected a vector (n,), (n, 1) or (1, n)")
        v = v.read()
    v = np.asarray(v)
    if v.dtype == object:
        raise DataError(f"{src}: variable {sel!r} is a cell or struct array, expected real "
                        "numbers")
    if v.ndim > 2 or (v.ndim == 2 and min(v.shape) != 1) or v.size == 0:
        raise DataError(
            f"{src}: variable {sel!r} has shape {v.shape}; expected a vector (n,), (n, 1) or (1, n)"
        )
    if not (np.issubdtype(v.dtype, np.number) or v.dtype == bool) or np.iscomplexobj(v):
        raise DataError(f"{src}: variable {sel!r} is {v.dtype}, expected real numbers")
    v = v.astype(float).ravel()
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"{src}: variable {sel!r}: element {i} (0-based) is {v[i]!r}; NaN or infinite"
        )
    return v
