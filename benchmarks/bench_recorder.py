"""The paced run's recorder: no stall at block boundaries, and the formatter's speed.

The writer thread of a paced rig run (``hystctl.rig.recorder``) writes each block of rows while
the loop runs. Before, it formatted them in pieces of 200 rows with a compiled formatter that
held the interpreter lock, with a dozen numpy calls per piece; under normal scheduling a
1 kHz run showed overruns of 1-4 ms in the first samples after a block boundary. Now it makes
a handful of numpy calls per block, one ``nogil`` formatter call and one write. The reference,
timed in the same run, is that earlier writer (:class:`OldRecorder` below: its code as it was,
the formatter included).

1. **Formatter**: rows/s of ``hystctl.rundir.rowtext`` (8 columns, pieces of 200 rows, the
   fixed-point notation of every rig run) against plain Python formatting of the same rule
   (``floor(x 1e9 + 0.5)``, integer digits; the earlier compiled formatter too, for
   information); the texts compared byte for byte (and a piece in ``%.17g`` against Python's
   ``'%.17g' % x``).
2. **Hold of the interpreter lock**: the writer's time per block of 1000 rows x 5 columns, in
   all and holding the lock (all but its ``pwrite`` and, for the new writer, the ``nogil``
   formatter), in one thread without contention (best of 5 x 19 blocks).
3. **Paced 1 kHz runs under normal scheduling** (the DEA twin of ``bench_paced.py`` on a
   ``hystctl emulate`` subprocess; 100 ms reply timeout, so that a stall shows as lateness
   instead of failing the run), the earlier writer and the new one alternately: per-sample
   lateness from ``data.csv`` (its ``t`` is the measured cycle start, the grid is ``k Ts``),
   the samples later than 1 ms, and the *boundary excess*: the share of late samples among
   the first 8 samples after each block boundary (the run's first block excepted) divided by
   their share among all other samples (1 = no pattern at the boundaries; the machine's own
   stalls make the others' share).
4. With ``--isolated``: the same, with the host loop and the emulator under ``SCHED_FIFO`` 50
   on cpu 1 and the writer thread left at normal scheduling (the loop cannot find it to raise
   it): the machine's other load no longer delays the loop, so a delay at the boundaries is
   the writer's (through the interpreter lock). Root or CAP_SYS_NICE.
5. With ``--control``: (3) with a writer thread that writes nothing while the run lasts in
   place of the earlier writer: the boundary excess of a loop whose writer does no work.

Targets: the texts equal; the formatter >= 1e6 rows/s and >= 10x plain Python; in (2) the new
writer holds the lock at most half as long as the earlier one; in (3) the new writer's
boundary excess <= 2 (the earlier writer's is printed beside it). The load average is
printed: on a shared 2-core machine it moves (3) more than anything else.

    .venv/bin/python benchmarks/bench_recorder.py [--seconds 30] [--pairs 2] [--isolated]
        [--control] [--skip-paced]
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import _pin  # (before numpy: pins the thread pools)
import numpy as np
from bench_paced import Emulator, load, run

from hystctl.rig import recorder as R
from hystctl.rundir.rowtext import PIECE_ROWS, RowText, format_rows

BLOCK = 1000  # rows per block of the paced runs (chunk 1 s at 1 kHz)
WINDOW = 8  # samples after a boundary
STALL_US = 1000.0


# -- the earlier writer, as it was (the reference) --------------------------------------------
def _old_kernel():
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
                    out[pos] = 110
                    out[pos + 1] = 97
                    out[pos + 2] = 110
                    pos += 3
                else:
                    if x < 0:
                        out[pos] = 45
                        pos += 1
                        x = -x
                    q = np.int64(np.floor(x * scale + 0.5))
                    ip = q // scale
                    fp = q - ip * scale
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
                    if fp > 0:
                        nf = decimals
                        while fp % 10 == 0:
                            fp //= 10
                            nf -= 1
                        out[pos] = 46
                        pos += 1
                        for d in range(nf - 1, -1, -1):
                            out[pos + d] = 48 + fp % 10
                            fp //= 10
                        pos += nf
                out[pos] = 44 if j < m - 1 else 10
                pos += 1
        return pos

    return kernel


OLD_KERNEL = _old_kernel()


def old_format_block(block: np.ndarray) -> bytes:
    """The earlier ``hystctl.rundir.folder.format_block``, unchanged."""
    block = np.ascontiguousarray(block, dtype=float)
    if block.size == 0:
        return b""
    finite = block[np.isfinite(block)]
    if np.isinf(block).any() or (finite.size and np.abs(finite).max() >= 1e9):
        buf = io.StringIO()
        np.savetxt(buf, block, fmt="%.17g", delimiter=",")
        return buf.getvalue().encode()
    block = np.where(np.abs(block) < 0.5 * 10.0**-9, 0.0, block)
    out = np.empty(block.size * 32 + block.shape[0], dtype=np.uint8)
    n = OLD_KERNEL(block, 9, out)
    return out[:n].tobytes()


class OldRecorder(R.Recorder):
    """The recorder with the earlier writer: pieces of 200 rows, each through
    ``DataWriter.append`` and the lock-holding formatter."""

    def _write(self, a: int, b: int) -> None:
        for p in range(a, b, PIECE_ROWS):
            self._write_piece(p, min(b, p + PIECE_ROWS))

    def _write_piece(self, a: int, b: int) -> None:
        ra, rb = a % self.size, (b - 1) % self.size + 1
        block = self.rec[ra:rb] if ra < rb else np.concatenate([self.rec[ra:], self.rec[:rb]])
        cols = {c: block[:, j] for j, c in enumerate(self.columns)}
        if self._plant is not None:
            cols.update(self._plant.derived_columns(cols))
        data = np.column_stack([np.asarray(cols[c], dtype=float) for c in self.file_columns])
        self._writer.append_text(old_format_block(data), data.shape[0])
        self.rows = self._writer.rows
        if self.tracked is not None:
            self.tracked[a:b] = block[:, self._tracked_col]


# -- 1. the formatter -------------------------------------------------------------------------
def plain_fixed(x: float) -> str:
    """The fixed-point rule in plain Python (one number)."""
    if x != x:
        return "nan"
    if abs(x) < 0.5e-9:
        x = 0.0
    sign = "-" if x < 0 else ""
    q = math.floor(abs(x) * 10**9 + 0.5)
    ip, fp = divmod(q, 10**9)
    return sign + (f"{ip}.{fp:09d}".rstrip("0").rstrip(".") if fp else str(ip))


def g17(x: float) -> str:
    return "%.17g" % x  # noqa: UP031 - numpy.savetxt's printf form, the earlier wide notation


def plain_rows(block: np.ndarray) -> bytes:
    return "".join(",".join(plain_fixed(x) for x in row) + "\n"
                   for row in block.tolist()).encode()


def formatter() -> bool:
    rng = np.random.default_rng(7)
    rows = 20_000
    block = rng.normal(size=(rows, 8)) * np.array([1, 1, 3, 5, 0.5, 0.5, 0.5, 1e-4])
    block[:, 0] = np.arange(rows) * 1e-3
    text = RowText(rows, 8, PIECE_ROWS)
    text.format(block[:1])
    new = _pin.best_of(lambda: text.format(block), 5)
    old = _pin.best_of(lambda: [old_format_block(block[a:a + PIECE_ROWS])
                                for a in range(0, rows, PIECE_ROWS)], 5)
    small = block[:2000]
    ref = _pin.best_of(lambda: plain_rows(small), 3) * rows / small.shape[0]
    same = format_rows(block, PIECE_ROWS) == plain_rows(block)
    wide = block[:200].copy()
    wide[3, 2] = np.inf  # the piece in %.17g
    same_g = format_rows(wide) == "".join(",".join(g17(x) for x in r) + "\n"
                                          for r in wide.tolist()).encode()
    same_old = format_rows(wide) == old_format_block(wide) and all(
        format_rows(block[a:a + PIECE_ROWS]) == old_format_block(block[a:a + PIECE_ROWS])
        for a in range(0, rows, PIECE_ROWS))
    ratio = ref / new
    print(f"1) formatter, {rows} rows x 8 columns: {rows / new:.3g} rows/s "
          f"(plain Python {rows / ref:.3g} rows/s: {ratio:.0f}x; the earlier compiled "
          f"formatter with its numpy calls {rows / old:.3g} rows/s); text equal to plain "
          f"Python: {same}, to '%.17g' % x: {same_g}, to the earlier writer: {same_old}")
    return same and same_g and same_old and ratio >= 10 and rows / new >= 1e6


# -- 2. the interpreter lock --------------------------------------------------------------------
class _Clock:
    """Time spent in the calls that release the interpreter lock (the write, the formatter)."""

    def __init__(self) -> None:
        self.free = 0.0

    def wrap(self, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.free += time.perf_counter() - t0
        return timed


def held_per_block(cls, folder: Path, blocks: int = 20) -> tuple[float, float]:
    """The writer's time per block [us]: in all, and holding the interpreter lock (all but the
    ``pwrite`` and, for the new writer, the ``nogil`` formatter), one thread, no contention."""
    folder.mkdir()
    cols = ("t", "r", "u", "y", "rtt")
    rec = cls(folder / f"{cls.__name__}.csv", cols, blocks * BLOCK, block_rows=BLOCK,
              n_blocks=blocks + 1)
    rec.rec[:] = np.random.default_rng(1).normal(size=rec.rec.shape)
    clock = _Clock()
    rec._writer._write = clock.wrap(rec._writer._write)
    if cls is R.Recorder:
        rec._text.format = clock.wrap(rec._text.format)
    rec._q.put(None)  # the thread ends: the blocks are written here, in this thread
    rec._thread.join()
    rec._write(0, BLOCK)  # warm
    clock.free = 0.0
    t0 = time.perf_counter()
    for k in range(1, blocks):
        rec._write(k * BLOCK, (k + 1) * BLOCK)
    total = time.perf_counter() - t0
    rec._writer.close()
    n = blocks - 1
    return total / n * 1e6, (total - clock.free) / n * 1e6


def lock_hold() -> bool:
    with tempfile.TemporaryDirectory(prefix="bench-recorder-") as tmp:
        got = {"old": [], "new": []}
        for i in range(5):
            got["old"].append(held_per_block(OldRecorder, Path(tmp) / f"o{i}"))
            got["new"].append(held_per_block(R.Recorder, Path(tmp) / f"n{i}"))
    (o_all, o_held), (n_all, n_held) = (min(got[k], key=lambda x: x[1]) for k in ("old", "new"))
    print(f"2) per block of {BLOCK} rows x 5 columns (best of 5 x 19 blocks): earlier writer "
          f"{o_all:.0f} us, {o_held:.0f} us of it holding the interpreter lock; new writer "
          f"{n_all:.0f} us, {n_held:.0f} us holding it ({o_held / n_held:.1f}x less)")
    return n_held <= 0.5 * o_held


# -- 3. paced runs -----------------------------------------------------------------------------
def boundary(folder: Path) -> dict:
    import pandas as pd

    out = next(p for p in sorted(folder.iterdir()) if p.is_dir()) / "000"
    meta = json.loads((out / "meta.json").read_text())
    t = pd.read_csv(out / "data.csv", usecols=["t"])["t"].to_numpy()
    late = (t - np.arange(t.size) * 1e-3) * 1e6
    n_blk = t.size // BLOCK
    stalled = late[BLOCK:n_blk * BLOCK].reshape(-1, BLOCK) > STALL_US  # the first block: none
    win = stalled.reshape(n_blk - 1, BLOCK // WINDOW, WINDOW).any(axis=2)
    at, rest = win[:, 0], win[:, 1:]  # the window after each boundary, and the others
    s_at, s_rest = stalled[:, :WINDOW].mean(), stalled[:, WINDOW:].mean()
    where = sorted({int(k) % BLOCK for k, _, _ in meta["timing"]["overrun_list"]})
    return {"status": meta["status"], "overruns": meta["timing"]["overruns"], "where": where,
            "late": int((late > STALL_US).sum()), "p99": float(np.percentile(late, 99)),
            "at": int(at.sum()), "n_at": at.size, "p_at": at.mean(), "p_rest": rest.mean(),
            "s_at": int(stalled[:, :WINDOW].sum()), "n_s_at": stalled[:, :WINDOW].size,
            "f_at": s_at, "f_rest": s_rest, "excess": _ratio(s_at, s_rest)}


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else (math.inf if a > 0 else 1.0)


class _Unraised:
    """A recorder whose writer thread the paced loop cannot find (its ``native_id`` stays
    None): under ``SCHED_FIFO`` the loop leaves it at normal scheduling."""

    @property
    def native_id(self):
        return None

    @native_id.setter
    def native_id(self, value) -> None:
        pass


class OldUnraised(_Unraised, OldRecorder):
    pass


class NewUnraised(_Unraised, R.Recorder):
    pass


class NullRecorder(R.Recorder):
    """The control: a writer thread that writes nothing while the run lasts (a ring of 64
    blocks holds the rows; they are written at :meth:`close`)."""

    def __init__(self, *a, **k) -> None:
        k["n_blocks"] = 64
        super().__init__(*a, **k)
        self._later: list = []

    def _write(self, a: int, b: int) -> None:
        self._later.append((a, b))
        self.rows = b

    def close(self, upto=None, *, timeout=None) -> None:
        if upto is not None and upto > self._committed:
            self._q.put((self._committed, upto))
            self._committed = upto
        self._q.put(None)
        self._thread.join(timeout)
        for a, b in self._later:
            NEW._write(self, a, b)
        self._writer.close()


NEW = R.Recorder


def paced(seconds: float, pairs: int, *, isolated: bool = False, cpu: int = 1,
          control: bool = False) -> bool:
    """Alternate runs of the earlier and the new writer; with ``isolated``, the host loop and
    the emulator under ``SCHED_FIFO`` 50 on ``cpu`` and the writer at normal scheduling."""
    opts = ["--realtime-priority", "50", "--cpu", str(cpu)] if isolated else []
    sched = {"timeout": 0.1, **({"realtime_priority": 50, "cpu": cpu} if isolated else {})}
    emu = Emulator(*opts)
    keep = R.Recorder
    if isolated:
        classes = (("old", OldUnraised), ("new", NewUnraised))
    elif control:
        classes = (("null", NullRecorder), ("new", keep))
    else:
        classes = (("old", OldRecorder), ("new", keep))
    res = {name: [] for name, _ in classes}
    try:
        with tempfile.TemporaryDirectory(prefix="bench-recorder-") as tmp:
            tmp = Path(tmp)
            (tmp / "warm").mkdir()
            run(emu.url, 1000.0, 1.0, sched, tmp / "warm")  # load every kernel
            for i in range(pairs):
                for name, cls in classes:
                    R.Recorder = cls
                    before = load()
                    folder = tmp / f"{name}-{i}"
                    folder.mkdir()
                    try:
                        run(emu.url, 1000.0, seconds, sched, folder)
                    finally:
                        R.Recorder = keep
                    b = boundary(folder)
                    res[name].append(b)
                    print(f"   {name} writer, 1 kHz x {seconds:g} s: {b['status']}, "
                          f"{b['overruns']} overruns, {b['late']} samples > 1 ms late, p99 "
                          f"{b['p99']:.0f} us; in the first {WINDOW} samples after a boundary "
                          f"{b['s_at']}/{b['n_s_at']} late ({b['f_at']:.2%}) vs "
                          f"{b['f_rest']:.2%} of the others: excess {b['excess']:.2f} "
                          f"(boundaries with one: {b['at']}/{b['n_at']}, other windows "
                          f"{b['p_rest']:.0%}); {before} before, {load()} after")
                    if b["where"]:
                        print(f"      overruns at samples k mod {BLOCK} = {b['where'][:20]}")
    finally:
        R.Recorder = keep
        emu.stop()
    ok = True
    for name, rs in res.items():
        s_at = sum(r["s_at"] for r in rs) / sum(r["n_s_at"] for r in rs)
        f_rest = np.mean([r["f_rest"] for r in rs])
        ex = _ratio(s_at, f_rest)
        print(f"   {name} writer, all runs: {s_at:.2%} of the samples after a boundary late, "
              f"{f_rest:.2%} of the others: excess {ex:.2f}")
        if f_rest > 0.05:
            print(f"   ({name}: more than 5 % of the samples away from the boundaries are late: "
                  "the machine's own stalls dominate, and the excess can hide a boundary "
                  "pattern)")
        if name == "new":
            ok = ex <= 2.0
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--skip-paced", action="store_true")
    ap.add_argument("--isolated", action="store_true",
                    help="also (4): the loop and the emulator under SCHED_FIFO on one cpu, the "
                         "writer thread at normal scheduling (root or CAP_SYS_NICE)")
    ap.add_argument("--control", action="store_true",
                    help="also (5): a writer that writes nothing during the run against the "
                         "new one")
    args = ap.parse_args()
    _pin.header("bench_recorder")
    ok = formatter()
    ok = lock_hold() and ok
    if not args.skip_paced:
        print(f"3) paced 1 kHz runs under normal scheduling, blocks of {BLOCK} rows, earlier and "
              f"new writer alternately ({args.pairs} pairs)")
        ok = paced(args.seconds, args.pairs) and ok
    if args.control:
        print(f"5) the control: a writer that writes nothing during the run (its rows at the "
              f"end) and the new writer alternately, normal scheduling ({args.pairs} pairs; "
              f"seconds <= 60)")
        ok = paced(min(args.seconds, 60.0), args.pairs, control=True) and ok
    if args.isolated:
        print(f"4) the same, the host loop and the emulator under SCHED_FIFO 50 on cpu 1 and "
              f"the writer thread left at normal scheduling ({args.pairs} pairs)")
        ok = paced(args.seconds, args.pairs, isolated=True) and ok
    print("ok" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
