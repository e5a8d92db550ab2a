"""``hystctl emulate``: a simulated plant served over loopback TCP with the rig protocol.

:class:`Emulator` listens on ``127.0.0.1`` only (never another interface) and serves one host
at a time (a second one gets an ``E`` frame "busy" and is closed). A session is
``docs/rig_protocol.md``'s: the host's hello (protocol version, sample time, inputs, outputs,
seed) starts the plant at rest, each command frame advances it one sample per command and is
answered with the measurements, a safe frame applies the safe values and latches them, and the
end of the connection applies them too. The plant is stepped by its compiled ``update`` and
``output`` through a small kernel made per plant (:mod:`hystctl.rig.emulator_template`), with
the sensor noise of the simulations (:mod:`hystctl.noise`: the same samples for the same seed),
so an emulated run differs from the simulated run of the same spec only by the float32 frames.

The host paces the session (one command per sample time); the emulator answers at once (the
garbage collector off while a host is served, everything loaded before frozen out of its
reach). Faults
(:class:`Faults`) are injected by command-frame index within a session: dropped or late
replies, garbage bytes, a bad checksum, a wrong sequence number, a stalled (silent but open) or
closed connection, a stuck sensor, a sensor out of range, a device that never answers. A
device-side watchdog (``watchdog_s``) applies the safe values when commands stop coming, as a
firmware must.

Every frame received is written to ``record`` (CSV: ``session, frame, kind, seq, values...``;
kinds ``H`` hello, ``C`` one row per commanded sample, ``S`` the host's safe frame, ``W`` the
watchdog's safe values, ``D`` the safe values applied when the connection ended): what the
actuator was told, for tests and for the bench.

With a generated controller (``library``, ``hystctl emulate --controller``) the emulator also
serves device-side control (a version-2 hello, :mod:`hystctl.rig.emulator_device`): the
controller's C step closes the loop on the emulator's own clock, block by block, and the
record has ``R`` (a reference frame: its first sample and size), ``B`` (a block run: its
samples and status bits), ``U`` (an underrun) and ``F`` (a non-finite command) rows instead of
per-sample ``C`` rows. ``protocol=1`` emulates a device that speaks only version 1.
"""

from __future__ import annotations

import gc
import os
import select
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hystctl.errors import InputError
from hystctl.noise import NOISE_BLOCK
from hystctl.rig import frames as F

__all__ = ["Emulator", "Faults", "NoiseStream", "GARBAGE", "read_record"]

#: the bytes sent by the garbage fault (no frame start among them)
GARBAGE = b"\x00\xffgarbage\x13\x37"


@dataclass
class Faults:
    """Faults to inject, by command-frame index ``f`` (0-based, counted per session).

    Attributes
    ----------
    drop : set of int
        Frames whose reply is not sent (the plant still advanced).
    late : set of int
        Frames whose reply is sent ``late_ms`` late.
    late_ms : float
    garbage : set of int
        Frames whose reply is preceded by garbage bytes (:data:`GARBAGE`).
    bad_crc : set of int
        Frames whose reply has a wrong checksum.
    bad_seq : set of int
        Frames whose reply has a wrong sequence number (and a valid checksum).
    stall : int or None
        From this frame on, nothing is answered, the connection stays open (frames are still
        read and recorded).
    close : int or None
        This frame is read and the connection closed, without a reply.
    stuck : int or None
        From this frame on, the sensor repeats its last reading.
    out_of_range : int or None
        From this frame on, the first output reads ``out_of_range_value``.
    out_of_range_value : float
    silent : bool
        Never answer anything, the hello included (a device that never answers).
    bad_hello : {"crc", "seq", "garbage"} or None
        Answer the hello with a bad checksum, a wrong sequence number, or garbage bytes.
    starve : int or None
        Device-side control: from this reference frame on, the references are lost (never
        taken): the device underruns at the first block that needs them.

    In device-side control ``stall`` and ``close`` count the device's D frames.
    """

    drop: set[int] = field(default_factory=set)
    late: set[int] = field(default_factory=set)
    late_ms: float = 20.0
    garbage: set[int] = field(default_factory=set)
    bad_crc: set[int] = field(default_factory=set)
    bad_seq: set[int] = field(default_factory=set)
    stall: int | None = None
    close: int | None = None
    stuck: int | None = None
    out_of_range: int | None = None
    out_of_range_value: float = 1e6
    silent: bool = False
    bad_hello: str | None = None
    starve: int | None = None

    def describe(self) -> str:
        """The active faults in words (``"none"`` when there are none)."""
        parts = []
        for name in ("drop", "late", "garbage", "bad_crc", "bad_seq"):
            v = getattr(self, name)
            if v:
                parts.append(f"{name} {','.join(str(x) for x in sorted(v))}"
                             + (f" by {self.late_ms:g} ms" if name == "late" else ""))
        for name in ("stall", "close", "stuck", "out_of_range", "starve"):
            v = getattr(self, name)
            if v is not None:
                parts.append(f"{name} from {v}")
        if self.silent:
            parts.append("silent")
        if self.bad_hello:
            parts.append(f"bad hello ({self.bad_hello})")
        return "; ".join(parts) if parts else "none"


class NoiseStream:
    """The sensor noise of a run, sample after sample: :func:`hystctl.noise.noise_matrix`'s
    values, drawn as they are needed (one generator per block and channel, in order)."""

    def __init__(self, seed: int, channels: int) -> None:
        self.seed = int(seed)
        self.channels = max(int(channels), 0)
        self.k = 0
        self._gens: list = []
        self._block = -1

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples, shape ``(n, max(channels, 1))`` (zeros without noise)."""
        if self.channels == 0:
            self.k += n
            return np.zeros((n, 1))
        out = np.empty((n, self.channels))
        done = 0
        while done < n:
            b, off = divmod(self.k, NOISE_BLOCK)
            if b != self._block:
                self._gens = [np.random.default_rng([self.seed, b] if c == 0 else
                                                    [self.seed, b, c])
                              for c in range(self.channels)]
                self._block = b
                if off:  # started inside a block: skip to the offset
                    for g in self._gens:
                        g.standard_normal(off)
            m = min(NOISE_BLOCK - off, n - done)
            for c, g in enumerate(self._gens):
                out[done:done + m, c] = g.standard_normal(m)
            done += m
            self.k += m
        return out


class _Session:
    """The state of one host's session (after its hello)."""

    def __init__(self, emu: Emulator, dt: float, seed: int) -> None:
        plant = emu.plant
        self.dt = dt
        cp = emu.compiled(dt)
        self.pp = cp.params
        self.kernel = emu.kernel(cp)
        self.ps = np.asarray(plant.initial_state(), dtype=float).copy()
        self.noise = NoiseStream(seed, plant.n_noise)
        self.buf = self.noise.take(4096)
        self.row0 = 0  # buf row of sample `k` (the noise of output k is row k - base)
        self.base = 0
        self.k = 0  # the next command's sample index
        self.frames = 0  # command frames so far
        self.latched = False
        self.watchdog = False
        n_in, n_out = len(plant.input_names), len(plant.output_names)
        self.n_in = n_in
        f = emu.faults
        self.faulty = bool(f.drop or f.late or f.garbage or f.bad_crc or f.bad_seq or f.silent
                           or f.stall is not None or f.close is not None)
        self.u = np.asarray(plant.rest_input(), dtype=float).copy()
        self.y = np.zeros(n_out)
        self.held = np.zeros(n_out, dtype=np.float32)
        self.vals = np.zeros(F.MAX_SAMPLES * max(n_in, 1))
        self.meas = np.zeros(F.MAX_SAMPLES * max(n_out, 1), dtype=np.float32)
        self.last_frame = time.monotonic()

    def noise_rows(self, n: int) -> int:
        """The buffer row of sample ``k``, with rows for ``n + 1`` more samples."""
        need = self.k - self.base + n + 2
        if need > self.buf.shape[0]:
            keep = self.buf[self.k - self.base:]
            more = self.noise.take(max(4096, n + 2))
            self.buf = np.ascontiguousarray(np.concatenate([keep, more]))
            self.base = self.k
        return self.k - self.base


class Emulator:
    """A simulated plant behind the rig protocol on ``127.0.0.1:port`` (module docstring).

    Parameters
    ----------
    plant : hystctl.plants.Plant
        A simulated plant with compiled steps (the DEA twin, the piezo twin, ...).
    port : int
        TCP port (0: any free one; :attr:`url` says which).
    faults : Faults, optional
    seed : int, optional
        Sensor-noise seed (default: the one in the host's hello, i.e. the run's).
    safe : array_like, optional
        The safe values the emulator applies itself (watchdog, end of connection); default the
        plant's rest input.
    watchdog_s : float, optional
        Apply the safe values when no frame came for this long within a session [s].
    record : Path, optional
        Where every frame received is written (module docstring).
    library : hystctl.codegen.Library, optional
        The generated controller a device built with it runs: device-side control is served
        (a version-2 hello); without it such a hello is answered ``E 12``.
    protocol : {1, 2}
        The highest protocol version spoken (1: a device that refuses device-side control
        with ``E 9``, as one whose firmware predates it).

    Raises
    ------
    InputError
        The plant has no compiled steps, or the port cannot be bound.
    """

    def __init__(self, plant, *, port: int = 0, faults: Faults | None = None,
                 seed: int | None = None, safe=None, watchdog_s: float | None = None,
                 record: str | os.PathLike | None = None, library=None,
                 protocol: int = F.VERSION_DEVICE) -> None:
        from hystctl.loop.compiled import compiled_steps_apply

        if getattr(plant, "hardware", False):
            from hystctl.plants import PLANTS
            simulated = [k for k in PLANTS.kinds() if k not in PLANTS.kinds("hardware")]
            raise InputError(f"emulate: plant {plant.kind} is a real device; emulate serves a "
                             f"simulated plant ({', '.join(simulated)})")
        if not compiled_steps_apply(plant, ("output", "update")) or plant.compiled(1e-3) is None:
            raise InputError(f"emulate: plant {plant.kind or type(plant).__name__} has no "
                             "compiled steps of its own; the emulator steps the compiled plant")
        self.plant = plant
        self.faults = faults or Faults()
        self.seed = seed
        self.safe = np.asarray(plant.rest_input() if safe is None else safe, dtype=float)
        if self.safe.shape != (len(plant.input_names),):
            raise InputError(f"emulate: --safe needs {len(plant.input_names)} value(s) "
                             f"({', '.join(plant.input_names)})")
        self.watchdog_s = watchdog_s
        if protocol not in F.VERSIONS:
            raise InputError(f"emulate: --protocol {protocol}: this emulator speaks versions "
                             f"{', '.join(map(str, F.VERSIONS))}")
        self.protocol = int(protocol)
        self.library = library
        self._devices: dict[float, object] = {}
        if library is not None:
            self.device_block(library.info["dt"])  # a controller that does not fit: refused now
        lim = plant.input_limits
        self.lo = np.array([lim[n][0] for n in plant.input_names], dtype=float)
        self.hi = np.array([lim[n][1] for n in plant.input_names], dtype=float)
        self._compiled: dict[float, object] = {}
        self._kernels: dict = {}
        self._record = open(record, "a", encoding="utf-8") if record else None  # noqa: SIM115
        self._session_no = 0
        self._stop = False
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind(("127.0.0.1", int(port)))
        except OSError as exc:
            self._listener.close()
            raise InputError(f"emulate: --port {port}: cannot listen on 127.0.0.1: "
                             f"{exc.strerror or exc}") from None
        self._listener.listen(4)
        self.port = self._listener.getsockname()[1]
        # bytearrays seen as uint8 arrays: the kernel writes them, Python reads bytes as ints
        self.txb = bytearray(F.frame_length(F.MAX_SAMPLES, F.MAX_WIDTH))
        self.rxb = bytearray(len(self.txb))
        self.tx = np.frombuffer(self.txb, dtype=np.uint8)
        self.rx = np.frombuffer(self.rxb, dtype=np.uint8)
        self.txv, self.rxv = memoryview(self.txb), memoryview(self.rxb)
        self.scratch = np.zeros(1, dtype=np.float32)

    @property
    def url(self) -> str:
        """``socket://127.0.0.1:PORT``: what a rig's ``url`` says."""
        return f"socket://127.0.0.1:{self.port}"

    # -- the plant's kernels -------------------------------------------------------------
    def compiled(self, dt: float):
        """The plant's compiled steps at ``dt`` (memoized)."""
        if dt not in self._compiled:
            self._compiled[dt] = self.plant.compiled(dt)
        return self._compiled[dt]

    def kernel(self, cp):
        """The generated module of :mod:`hystctl.rig.emulator_template` for ``cp``'s steps."""
        key = (cp.output, cp.update)
        if key not in self._kernels:
            from hystctl.loop.compiled import specialise
            from hystctl.rig import emulator_template

            self._kernels[key] = specialise(emulator_template, plant_output=cp.output,
                                            plant_update=cp.update)
        return self._kernels[key]

    def noise_stream(self, seed: int) -> NoiseStream:
        """The sensor noise of a session with ``seed`` (:class:`NoiseStream`)."""
        return NoiseStream(seed, self.plant.n_noise)

    def device_block(self, dt: float):
        """The device-side loop at ``dt`` (:class:`hystctl.rig.device.DeviceBlock`, memoized;
        sessions are served one at a time and reset it)."""
        if dt not in self._devices:
            from hystctl.rig.device import DeviceBlock

            self._devices[dt] = DeviceBlock(self.plant, self.library, dt)
        return self._devices[dt]

    def warm_up(self, dt: float = 1e-3) -> None:
        """Compile (or load) the kernels now, so the first session answers at once."""
        if self.library is not None:
            dev = self.device_block(self.library.info["dt"])
            out = np.zeros(2 * dev.width, dtype=np.float32)
            dev.run(np.zeros((2, max(dev.n_ref, 1))), 0, 2, np.zeros((2, max(
                self.plant.n_noise, 1))), 0, time.monotonic_ns(), 0, out)
            dev.reset()
        s = _Session(self, dt, 0)
        s.kernel.measure(s.ps, s.pp, s.buf, 0, s.y)
        n = F.put_frame(self.rx, F.COMMAND, 1, len(self.lo), 0, 0,
                        self.safe.astype(np.float32), self.scratch)
        s.kernel.serve_command(self.rx, n, 0, len(self.lo), s.ps, s.pp, s.buf, 0, self.lo,
                               self.hi, s.u, s.y, s.vals, s.meas, self.scratch, self.tx, False,
                               s.held, False, 0.0)

    @staticmethod
    def realtime(priority: int | None = None, cpu: int | None = None) -> str:
        """Serve under ``SCHED_FIFO`` at ``priority`` and/or on ``cpu``; what was obtained."""
        words = []
        if priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
                words.append(f"SCHED_FIFO {priority}")
            except (AttributeError, OSError) as exc:
                words.append(f"SCHED_OTHER (SCHED_FIFO {priority} refused: {exc})")
        else:
            words.append("SCHED_OTHER")
        if cpu is not None:
            try:
                os.sched_setaffinity(0, {int(cpu)})
                words.append(f"cpu {cpu}")
            except (AttributeError, OSError) as exc:
                words.append(f"cpu {cpu} refused: {exc}")
        return ", ".join(words)

    # -- serving -------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask :meth:`serve` to return (from a signal handler or another thread)."""
        self._stop = True

    def close(self) -> None:
        """Stop listening and close the record."""
        try:
            self._listener.close()
        finally:
            if self._record is not None:
                self._record.close()
                self._record = None

    def serve(self, sessions: int | None = None, on_event=None) -> int:
        """Serve hosts one at a time until :meth:`stop` (or ``sessions`` have ended).

        Parameters
        ----------
        sessions : int, optional
            Return after this many connections have ended.
        on_event : callable, optional
            ``on_event(text)`` for each connection's start and end (the CLI prints them).

        Returns
        -------
        int
            Connections served.
        """
        served = 0
        self._listener.settimeout(0.1)
        gc.freeze()  # what exists now (numba, the plant) is never scanned by a collection
        while not self._stop and (sessions is None or served < sessions):
            try:
                conn, addr = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                if self._stop:
                    break
                raise
            self._session_no += 1
            if on_event:
                on_event(f"session {self._session_no}: host {addr[0]}:{addr[1]} connected")
            gc_was = gc.isenabled()
            gc.disable()  # no collection pause while a host is served (real time)
            try:
                why = self._serve_connection(conn)
            finally:
                if gc_was:
                    gc.enable()
            served += 1
            if on_event:
                on_event(f"session {self._session_no}: ended ({why})")
        return served

    def _log(self, frame: int, kind: str, seq: int, values) -> None:
        if self._record is None:
            return
        vals = ",".join(f"{float(v):.9g}" for v in np.ravel(values))
        self._record.write(f"{self._session_no},{frame},{kind},{seq},{vals}\n")

    def _refuse_busy(self) -> None:
        try:
            other, _ = self._listener.accept()
        except OSError:
            return
        try:
            other.sendall(F.encode_frame("E", 0, [7]))
        except OSError:
            pass
        other.close()

    def _next_frame(self, conn, poller, wait_s: float | None) -> int:
        """The next whole frame at ``rx[0:total]``: its length; 0 at the end of the
        connection, -1 when nothing came within ``wait_s`` (None: wait forever), -2 when
        stopped. Bytes of the following frame stay in the buffer (:meth:`_consume`); bytes
        before a frame start are dropped (and answered with one E frame)."""
        rx, cap = self.rxb, len(self.rxb)
        view = self.rxv
        while True:
            have = self._have
            if have >= 2 and not (rx[0] == F.SYNC0 and rx[1] == F.SYNC1):
                start = _find_sync(rx, have)
                self._consume(start)
                self._send(conn, F.encode_frame("E", 0, [2]), self.faults.silent)
                continue
            if have >= F.HEADER:
                total = F.OVERHEAD + 4 * rx[3] * rx[4]
                if have >= total:
                    return total
            ms = 100 if wait_s is None or have else max(1, int(min(wait_s, 0.1) * 1e3))
            events = poller.poll(ms)
            if self._stop:
                return -2
            ready = False
            for fd, _ in events:
                if fd == self._listener.fileno():
                    self._refuse_busy()
                else:
                    ready = True
            if not ready:
                if wait_s is not None and not have:
                    wait_s -= ms / 1e3
                    if wait_s <= 0:
                        return -1
                continue
            try:
                n = conn.recv_into(view[have:], cap - have)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                return 0
            if n == 0:
                return 0
            self._have = have + n

    def _consume(self, n: int) -> None:
        """Drop the first ``n`` bytes held (a frame served, or garbage)."""
        rest = self._have - n
        if rest > 0:
            self.rxb[:rest] = self.rxb[n:self._have]
        self._have = max(rest, 0)

    def _serve_connection(self, conn: socket.socket) -> str:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        poller = select.poll()
        poller.register(conn.fileno(), select.POLLIN)
        poller.register(self._listener.fileno(), select.POLLIN)
        session: _Session | None = None
        fl = self.faults
        self._have = 0
        why = "the host closed the connection"
        try:
            while True:
                wait = None
                if session is not None and self.watchdog_s and not session.watchdog \
                        and not session.latched and not getattr(session, "running", False):
                    wait = max(0.0, self.watchdog_s - (time.monotonic() - session.last_frame))
                if getattr(session, "running", False):
                    # device-side control: the next block at its due time, on this clock
                    from hystctl.rig.emulator_device import EARLY_S

                    until = (session.due_ns() - time.monotonic_ns()) / 1e9 - EARLY_S
                    if until <= 0:
                        self._pump(conn, session)  # the references that are here already
                        if self._device_block(conn, session):
                            why = f"closed by the close fault at D frame {fl.close}"
                            break
                        continue
                    wait = until if wait is None else min(wait, until)
                total = self._next_frame(conn, poller, wait)
                if total == -2:
                    why = "the emulator was stopped"
                    break
                if total == -1 and getattr(session, "running", False):
                    continue
                if total == -1:
                    session.watchdog = True
                    self._log(session.frames, "W", session.k, self.safe)
                    session.u[:] = self.safe
                    continue
                if total == 0:
                    break
                ftype = self.rxb[2]
                if session is not None:
                    session.last_frame = time.monotonic()
                try:
                    session, close = self._dispatch(conn, session, ftype, total)
                finally:
                    self._consume(total)
                if close:
                    why = f"closed by the close fault at frame {fl.close}"
                    break
        finally:
            if session is not None:
                session.u[:] = self.safe
                self._log(session.frames, "D", session.k, self.safe)
            if self._record is not None:
                self._record.flush()
            try:
                conn.close()
            except OSError:
                pass
        return why

    def _dispatch(self, conn, session, ftype: int, total: int):
        """Serve one frame; ``(session, close the connection)``."""
        fl = self.faults
        if ftype == F.HELLO:
            return self._hello(conn, total, fl.silent), False
        if ftype == F.SAFE:
            self._safe(conn, session, total, fl.silent)
            return session, False
        if ftype == F.REFERENCE or getattr(session, "device", False):
            self._reference(conn, session, ftype, total)
            return session, False
        if ftype == F.COMMAND:
            if session is None or session.latched or session.watchdog:
                code = 4 if session is None else (8 if session.watchdog else 10)
                self._send(conn, F.encode_frame("E", 0, [code],
                                                status=F.ST_SAFE if session else 0), fl.silent)
                return session, False
            return session, self._command(conn, session, total)
        self._send(conn, F.encode_frame("E", 0, [2]), fl.silent)
        return session, False

    def _send(self, conn, data, silent: bool) -> None:
        if silent:
            return
        view = memoryview(data)
        end = time.monotonic() + 1.0
        while len(view):
            try:
                n = conn.send(view)
            except BlockingIOError:
                if time.monotonic() > end:
                    return
                time.sleep(0.0002)
                continue
            except OSError:
                return
            view = view[n:]

    def _hello(self, conn, total: int, silent: bool) -> _Session | None:
        plant = self.plant
        try:
            fr = F.parse_frame(bytes(self.rx[:total]))
        except F.FrameError:
            self._send(conn, F.encode_frame("E", 0, [1]), silent)
            return None
        v = fr.values.ravel()
        n_in, n_out = len(plant.input_names), len(plant.output_names)
        version = int(v[0]) if v.size else 0
        if v.size < 6 or version not in F.VERSIONS or version > self.protocol:
            self._send(conn, F.encode_frame("E", 0, [9]), silent)
            return None
        if version == F.VERSION_DEVICE:
            from hystctl.rig.emulator_device import device_hello

            seed = (int(v[4]) << 16) | int(v[5]) if self.seed is None else int(self.seed)
            session, reply = device_hello(self, v, seed)
            if session is not None:
                self._log(0, "H", 0, [session.dt, seed, session.block, session.lead,
                                      session.total])
            self._send(conn, reply, silent)
            return session
        if int(v[2]) != n_in or int(v[3]) != n_out:
            self._send(conn, F.encode_frame("E", 0, [6]), silent)
            return None
        dt = round(float(v[1])) / 1e9
        if not dt > 0:
            self._send(conn, F.encode_frame("E", 0, [5]), silent)
            return None
        seed = (int(v[4]) << 16) | int(v[5]) if self.seed is None else int(self.seed)
        session = _Session(self, dt, seed)
        session.kernel.measure(session.ps, session.pp, session.buf, 0, session.y)
        session.held[:] = session.y
        self._log(0, "H", 0, [dt, seed])
        reply = F.encode_frame("H", 0, [F.VERSION, n_in, n_out, *session.y])
        bad = self.faults.bad_hello
        if bad == "crc":
            reply = reply[:-1] + bytes([reply[-1] ^ 0xFF])
        elif bad == "seq":
            reply = F.encode_frame("H", 1, [F.VERSION, n_in, n_out, *session.y])
        elif bad == "garbage":
            reply = GARBAGE + reply
        self._send(conn, reply, silent)
        return session

    def _safe(self, conn, session: _Session | None, total: int, silent: bool) -> None:
        try:
            fr = F.parse_frame(bytes(self.rx[:total]))
        except F.FrameError:
            self._send(conn, F.encode_frame("E", 0, [1]), silent)
            return
        vals = fr.values.ravel()
        if session is None:
            self._log(0, "S", fr.seq, vals)
            self._send(conn, F.encode_frame("M", fr.seq, np.zeros(len(self.plant.output_names)),
                                            status=F.ST_SAFE), silent)
            return
        session.u[:] = np.clip(vals[:session.u.size], self.lo, self.hi)
        session.latched = True
        self._log(session.frames, "S", fr.seq, vals)
        if self._record is not None:
            self._record.flush()
        if self.faults.stall is not None and session.frames > self.faults.stall:
            return  # a stalled device answers nothing
        self._send(conn, F.encode_frame("M", fr.seq, session.y, status=F.ST_SAFE), silent)

    def _reference(self, conn, s, ftype: int, total: int) -> None:
        """A frame of a device-mode session: an R frame's references are taken; any other
        (a C frame) is malformed here. A bad one latches the safe values."""
        silent = self.faults.silent
        if s is None or not getattr(s, "device", False) or ftype != F.REFERENCE:
            code = 4 if s is None else 2
            if s is not None and getattr(s, "device", False):
                s.go_safe("a frame that is not a reference")
            self._send(conn, F.encode_frame("E", 0, [code], status=F.ST_SAFE if s else 0),
                       silent)
            return
        try:
            fr = F.parse_frame(bytes(self.rx[:total]))
        except F.FrameError:
            s.go_safe("a reference frame with a bad checksum")
            self._send(conn, F.encode_frame("E", s.have, [1], status=F.ST_SAFE), silent)
            return
        starve = self.faults.starve
        if starve is not None and s.r_frames >= starve:
            s.r_frames += 1  # lost on the way: never taken
            return
        if s.latched:
            return  # after an underrun or a fault: the host has been told
        code = s.reference(fr)
        self._log(s.r_frames, "R", fr.seq, [fr.n] if not code else [fr.n, code])
        if code:
            s.go_safe(f"reference frame error {code}")
            self._send(conn, F.encode_frame("E", fr.seq, [code], status=F.ST_SAFE), silent)

    def _pump(self, conn, s) -> None:
        """Take every R frame that has arrived (without waiting), before a block runs: a
        block is an underrun only when its references are not here, not when they are
        unread (blocks run back to back after a late one)."""
        rx, view, cap = self.rxb, self.rxv, len(self.rxb)
        while self._have < cap:
            try:
                n = conn.recv_into(view[self._have:], cap - self._have)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                return
            if n == 0:
                break  # the end of the connection: the serving loop sees it next
            self._have += n
        while self._have >= F.HEADER and rx[0] == F.SYNC0 and rx[1] == F.SYNC1 \
                and rx[2] == F.REFERENCE:
            total = F.OVERHEAD + 4 * rx[3] * rx[4]
            if self._have < total:
                return
            s.last_frame = time.monotonic()
            try:
                self._reference(conn, s, F.REFERENCE, total)
            finally:
                self._consume(total)

    def _device_block(self, conn, s) -> bool:
        """Run a device-mode session's next block and send its frame; True: close (fault)."""
        fl = self.faults
        f = s.frames
        frame, event = s.run_block()
        self._log(f, event, s.k, [frame[5]])  # samples run so far, the frame's status
        if fl.close is not None and f == fl.close:
            s.go_safe("the connection closed")
            return True
        if fl.silent or (fl.stall is not None and f >= fl.stall) or f in fl.drop:
            return False
        self._send(conn, frame, False)
        return False

    def _command(self, conn, s: _Session, total: int) -> bool:
        """Serve one command frame; True when the connection is to be closed."""
        fl = self.faults
        f = s.frames
        s.frames += 1
        n = self.rxb[3]
        row = s.noise_rows(n)
        hold = fl.stuck is not None and f >= fl.stuck
        force = fl.out_of_range is not None and f >= fl.out_of_range
        code, ntx, m, _ = s.kernel.serve_command(
            self.rx, total, s.k, s.n_in, s.ps, s.pp, s.buf, row, self.lo, self.hi, s.u,
            s.y, s.vals, s.meas, self.scratch, self.tx, hold, s.held, force,
            fl.out_of_range_value)
        if self._record is not None:
            if code == F.OK:
                vals = s.vals[:m * s.n_in].reshape(m, s.n_in)
                for i in range(m):
                    self._log(f, "C", s.k + i, vals[i])
            else:
                self._log(f, "X", s.k, [code])
        if code != F.OK:
            err = {F.BAD_CRC: 1, F.BAD_SEQ: 3}.get(code, 2)
            self._send(conn, F.encode_frame("E", s.k, [err]), fl.silent)
            return False
        s.k += m
        if not s.faulty:  # the common case: answer at once
            self._send(conn, self.txv[:ntx], False)
            return False
        if fl.close is not None and f == fl.close:
            return True
        if fl.silent or (fl.stall is not None and f >= fl.stall) or f in fl.drop:
            return False
        reply = bytes(self.txv[:ntx])
        if f in fl.bad_seq:
            fr = F.parse_frame(reply)
            reply = F.encode_frame("M", fr.seq + 1, fr.values, status=fr.status)
        if f in fl.bad_crc:
            reply = reply[:-1] + bytes([reply[-1] ^ 0xFF])
        if f in fl.late:
            time.sleep(fl.late_ms / 1e3)
        if f in fl.garbage:
            reply = GARBAGE + reply
        self._send(conn, reply, False)
        return False


def _find_sync(rx, have: int) -> int:
    """Index of the first frame start in ``rx[:have]`` (``have - 1`` when there is none: the
    last byte may be the first half of one)."""
    for i in range(1, have - 1):
        if rx[i] == F.SYNC0 and rx[i + 1] == F.SYNC1:
            return i
    return have - 1 if rx[have - 1] == F.SYNC0 else have


def read_record(path: str | os.PathLike) -> list[tuple[int, int, str, int, list[float]]]:
    """The rows of an emulator's record: ``(session, frame, kind, seq, values)``."""
    rows = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        parts = line.split(",")
        rows.append((int(parts[0]), int(parts[1]), parts[2], int(parts[3]),
                     [float(x) for x in parts[4:] if x]))
    return rows
