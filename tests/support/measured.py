"""Helpers of the measured-data tests: recordings made from known models, and the file
formats a lab's software writes (MATLAB v7.3 written the way MATLAB lays it out)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# piezo paper, Table 2, classical PI (u [V] -> z)
T2_R = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0]
T2_W = [0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367]


def write_mat73(path: Path, variables: dict[str, np.ndarray]) -> None:
    """A MATLAB v7.3 MAT-file: HDF5 behind MATLAB's 512-byte header, arrays column-major.

    MATLAB stores an ``m x n`` array as an HDF5 dataset of shape ``(n, m)`` with the attribute
    ``MATLAB_class``; a column vector ``n x 1`` is therefore a ``(1, n)`` dataset. A dict value
    is a struct (an HDF5 group).
    """
    import h5py

    def put(group, name, value):
        if isinstance(value, dict):
            g = group.create_group(name)
            g.attrs["MATLAB_class"] = np.bytes_("struct")
            for k, v in value.items():
                put(g, k, v)
            return
        a = np.asarray(value)
        if a.dtype.kind == "U":  # MATLAB's char: UTF-16 code units, class 'char'
            a = np.array([ord(c) for c in "".join(a.ravel())], dtype=np.uint16)[None, :]
            ds = group.create_dataset(name, data=a.T)
            ds.attrs["MATLAB_class"] = np.bytes_("char")
            return
        if a.ndim == 1:
            a = a[:, None]  # MATLAB's column vector
        ds = group.create_dataset(name, data=a.T)
        cls = {"f": "double", "i": "int32", "u": "uint8", "b": "logical", "U": "char"}
        ds.attrs["MATLAB_class"] = np.bytes_(cls.get(a.dtype.kind, "double"))

    with h5py.File(path, "w", userblock_size=512) as f:
        for k, v in variables.items():
            put(f, k, v)
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 " \
             b"HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM")


def multi_loop(n: int, fs: float = 5000.0, amp: float = 60.0) -> np.ndarray:
    """Piezo-like drive (V): decaying and growing sine loops at 1 Hz, ``n`` samples at ``fs``."""
    t = np.arange(n) / fs
    env = 0.55 + 0.45 * np.cos(2 * np.pi * t / max(t[-1], 1.0) * 3.0)
    return amp * env * np.sin(2 * np.pi * 1.0 * t)


def pi_recording(n: int, fs: float = 5000.0, noise: float = 0.0, seed: int = 0):
    """``(t, u, z)``: the Table 2 PI model (zero initial state) driven by :func:`multi_loop`."""
    from hystctl.models import PIModel

    t = np.arange(n) / fs
    u = multi_loop(n, fs)
    z, _ = PIModel(thresholds=T2_R, weights=T2_W).predict(u)
    if noise:
        z = z + np.random.default_rng(seed).normal(0.0, noise, n)
    return t, u, z
