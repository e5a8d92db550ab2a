"""Compiling the generated C with the system compiler and calling it from Python (ctypes).

:func:`compile_library` builds ``NAME.c``, ``NAME_selftest.c`` and a small host file
(``NAME_host.c``: the state's size, a block of samples per call, its time) into a shared
library with ``cc -std=c99 -Wall -Wextra -Werror -O2 -ffp-contract=off``: a warning is an
error, and no multiply-add is fused, so the library computes what the project computes.
:class:`Library` calls it: :meth:`Library.run` steps a block of samples in one call.
``$CC`` names another compiler; :func:`find_compiler` is None where there is none.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from hystctl.errors import InputError

__all__ = ["CFLAGS", "find_compiler", "compile_library", "Library", "CompileError"]

#: the flags of every build (the issue's and the embedded engineer's: warnings are errors)
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off")


class CompileError(InputError):
    """The system compiler refused the generated code (its message is kept)."""


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if none."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand:
            path = shutil.which(cand)
            if path:
                return path
    return None


def _host_source(name: str) -> str:
    from hystctl.codegen.render import _environment

    return _environment().get_template("host.c.j2").render(name=name, NAME=name.upper())


def compile_library(folder: str | Path, name: str, *, out: str | Path | None = None,
                    compiler: str | None = None) -> Path:
    """Build ``folder/NAME.c`` (with its self-test and the host file) into a shared library.

    Parameters
    ----------
    folder : Path
        Where :func:`hystctl.codegen.generate` wrote the files.
    name : str
        Their prefix.
    out : Path, optional
        The library (default ``folder/libNAME-HASH.so``, a name per content: a process loads
        a library once per path).
    compiler : str, optional
        Default :func:`find_compiler`.

    Raises
    ------
    CompileError
        No compiler, or it failed (with its message).
    """
    folder = Path(folder)
    cc = compiler or find_compiler()
    if cc is None:
        raise CompileError("codegen: no C compiler found (cc, gcc, clang; or set $CC)")
    host = folder / f"{name}_host.c"
    host.write_text(_host_source(name), encoding="utf-8")
    if out is None:
        # a name per content: the dynamic loader returns a library already loaded under the
        # same path, whatever the file holds now
        import hashlib

        h = hashlib.sha256()
        for part in (f"{name}.c", f"{name}_selftest.c", f"{name}.h"):
            h.update((folder / part).read_bytes())
        h.update(" ".join((cc, *CFLAGS)).encode())
        out = folder / f"lib{name}-{h.hexdigest()[:12]}.so"
    lib = Path(out)
    cmd = [cc, *CFLAGS, "-fPIC", "-shared", "-I", str(folder),
           str(folder / f"{name}.c"), str(folder / f"{name}_selftest.c"), str(host),
           "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    if proc.returncode != 0:
        raise CompileError(f"codegen: {Path(cc).name} refused {folder / (name + '.c')}:\n"
                           f"{(proc.stderr or proc.stdout).strip()}")
    return lib


class Library:
    """A compiled controller, called through ctypes (one state per object).

    Parameters
    ----------
    lib : Path
        From :func:`compile_library`.
    manifest : Path
        The generated ``NAME.json`` (sizes, precision).
    """

    def __init__(self, lib: str | Path, manifest: str | Path) -> None:
        info = json.loads(Path(manifest).read_text(encoding="utf-8"))
        self.info = info
        self.name = info["name"]
        self.dtype = np.float32 if info["precision"] == "float32" else np.float64
        real = ctypes.c_float if self.dtype is np.float32 else ctypes.c_double
        self.n_ref, self.n_out, self.n_cmd = info["n_ref"], info["n_out"], info["n_cmd"]
        self._lib = ctypes.CDLL(str(Path(lib).resolve()))
        f = getattr(self._lib, f"{self.name}_state_size")
        f.restype = ctypes.c_size_t
        self._state = ctypes.create_string_buffer(int(f()))
        preal = ctypes.POINTER(real)
        pint = ctypes.POINTER(ctypes.c_int)
        self._init = getattr(self._lib, f"{self.name}_init")
        self._init.argtypes = [ctypes.c_void_p]
        self._step = getattr(self._lib, f"{self.name}_step")
        self._step.argtypes = [ctypes.c_void_p, preal, preal, preal]
        self._step.restype = ctypes.c_int
        for what in ("run", "time"):
            fn = getattr(self._lib, f"{self.name}_{what}")
            fn.argtypes = [ctypes.c_void_p, ctypes.c_int, preal, preal, preal, pint]
            fn.restype = ctypes.c_int if what == "run" else ctypes.c_longlong
            setattr(self, f"_{what}", fn)
        self._selftest = getattr(self._lib, f"{self.name}_selftest")
        self._selftest.argtypes = [ctypes.POINTER(ctypes.c_double)]
        self._selftest.restype = ctypes.c_int
        self._preal = preal
        self.reset()

    def reset(self) -> None:
        """``NAME_init``: the initial state."""
        self._init(self._state)

    def _arrays(self, ref, ys):
        ref = np.ascontiguousarray(np.reshape(ref, (-1, self.n_ref)), dtype=self.dtype)
        ys = np.ascontiguousarray(np.reshape(ys, (-1, self.n_out)), dtype=self.dtype)
        if ref.shape[0] != ys.shape[0]:
            raise InputError(f"codegen: {ref.shape[0]} references but {ys.shape[0]} measurements")
        u = np.zeros((ref.shape[0], self.n_cmd), dtype=self.dtype)
        status = np.zeros(ref.shape[0], dtype=np.intc)
        return ref, ys, u, status

    def run(self, ref, ys) -> tuple[np.ndarray, np.ndarray]:
        """``NAME_step`` on every sample, continuing from the present state.

        Returns
        -------
        u : ndarray, shape (n, n_cmd)
        status : ndarray of int, shape (n,)
            ``NAME_OK`` (0) or ``NAME_NONFINITE`` (1) per sample.
        """
        ref, ys, u, status = self._arrays(ref, ys)
        self._run(self._state, ref.shape[0], ref.ctypes.data_as(self._preal),
                  ys.ctypes.data_as(self._preal), u.ctypes.data_as(self._preal),
                  status.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        return u, status

    def step(self, r, y, u_out: np.ndarray) -> int:
        """One sample into ``u_out`` (an array of ``n_cmd`` in the library's precision)."""
        r = np.ascontiguousarray(r, dtype=self.dtype)
        y = np.ascontiguousarray(y, dtype=self.dtype)
        return self._step(self._state, r.ctypes.data_as(self._preal),
                          y.ctypes.data_as(self._preal), u_out.ctypes.data_as(self._preal))

    def time_ns(self, ref, ys) -> float:
        """Nanoseconds per call of ``NAME_step`` over the samples (a C loop, CLOCK_MONOTONIC)."""
        ref, ys, u, status = self._arrays(ref, ys)
        ns = self._time(self._state, ref.shape[0], ref.ctypes.data_as(self._preal),
                        ys.ctypes.data_as(self._preal), u.ctypes.data_as(self._preal),
                        status.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        return float(ns) / ref.shape[0]

    def selftest(self) -> tuple[int, float]:
        """``NAME_selftest``: ``(samples outside the tolerance, the largest difference)``."""
        worst = ctypes.c_double(0.0)
        bad = self._selftest(ctypes.byref(worst))
        return int(bad), float(worst.value)
