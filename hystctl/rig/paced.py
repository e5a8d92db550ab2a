"""The paced real-time loop: one frame exchange per sample time, on absolute deadlines.

Per cycle ``k`` (frame period ``P = batch * Ts``), with ``d_k = d_0 + k P`` fixed in advance
(a late cycle never shifts the next deadline, so the grid does not drift)::

    sleep until d_k - spin, then spin on time.perf_counter until d_k
    t_k    = perf_counter()                      measured: data.csv's t is t_k - d_0
    frame  = command kernel(k, t_k, y(k))        compiled: controller, slew + clip, float32
    send frame; read the reply by t_k + timeout  (else a fault)
    accept kernel(reply)                         compiled: checks, y(k+1), statistics

Lateness is ``t_k - d_k``; a cycle whose reply comes after ``d_{k+1}`` is an *overrun* (each
is recorded, the first :data:`MAX_OVERRUNS` with their sample). Nothing in the cycle
allocates arrays, formats text or logs: the two kernels work in preallocated buffers
(:mod:`hystctl.rig.kernels`), rows go to a preallocated ring that a writer thread drains
(:mod:`hystctl.rig.recorder`), statistics go to 1 us histograms. While the loop runs the
garbage collector is off and the interpreter's thread switch interval is 50 us (so the writer
thread never holds the interpreter lock through a deadline); with ``realtime_priority`` the
loop's thread runs under ``SCHED_FIFO`` (measured on a loaded 2-core machine: the difference
between a p99 lateness of milliseconds and of tens of microseconds; ``benchmarks/README.md``).

Safety (docs/rig_protocol.md):

* every command goes through the compiled slew-and-clip of every loop and stays inside its
  limits after the float32 rounding of the frame;
* on any fault (a late, missing, garbled or out-of-sequence reply, a device error or status,
  a sensor out of its range, stuck or NaN, a non-finite command, an exception of a controller,
  a full disk) the safe values are sent at once, before anything is written or reported;
* a watchdog thread sends them when no cycle finishes for ``watchdog_s`` (a loop stalled
  outside the link's timeouts), and the loop then stops;
* the first Ctrl-C (or SIGTERM, SIGHUP) stops the loop at the end of the current cycle, the
  second at once; either way the safe values are sent, every recorded row is written, and the
  run is INTERRUPTED.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import HystctlError
from hystctl.interrupts import Interrupted, signal_reason
from hystctl.loop import previewed
from hystctl.rig import frames as F
from hystctl.rig import kernels as K
from hystctl.rig.faults import RigError, RigFault, kernel_fault
from hystctl.rig.link import Link, LinkClosed, LinkIOError, LinkTimeout

__all__ = ["PacedLoop", "Stop", "PhaseResult", "MAX_OVERRUNS", "timing_summary"]

#: overruns recorded with their sample (all are counted)
MAX_OVERRUNS = 1000
#: the interpreter's thread switch interval while the loop runs [s]
SWITCH_INTERVAL = 50e-6


class Stop:
    """Stop requests from signals: the first one ends the loop after its cycle, the second
    raises :class:`hystctl.interrupts.Interrupted` (a :class:`KeyboardInterrupt` carrying the
    signal, so that the command exits with 128 + signal) at once (:meth:`install`)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.closing = False

    def _handle(self, signum, frame) -> None:
        if self.closing:
            return  # the safe values are out and the data is being written: let it finish
        if self.signum is not None:
            self.signum = signum
            raise Interrupted(signum)
        self.signum = signum

    def install(self) -> dict:
        """Install the handlers (main thread only); the previous ones, to restore."""
        old: dict = {}
        if threading.current_thread() is not threading.main_thread():
            return old
        for sig in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is None:
                continue
            prev = signal.getsignal(sig)
            if prev is signal.SIG_IGN:
                continue  # nohup / a background job: keep ignoring it
            old[sig] = prev
            signal.signal(sig, self._handle)
        return old

    @staticmethod
    def restore(old: dict) -> None:
        for sig, prev in old.items():
            signal.signal(sig, prev)

    @property
    def reason(self) -> str:
        """``"interrupted (Ctrl-C)"``, ``"interrupted (SIGTERM)"``, ..."""
        return signal_reason(self.signum)


@dataclass
class PhaseResult:
    """How a phase of paced samples ended.

    Attributes
    ----------
    samples : int
        Samples whose commands were sent (their rows recorded: ``t, r, u, y`` are known;
        after a fault the frame's later measurements and round trip may be NaN).
    fault : RigFault or None
        Why it stopped early (the safe values were sent), or None.
    stopped : bool
        A stop request (a signal) ended it.
    """

    samples: int
    fault: RigFault | None = None
    stopped: bool = False


@dataclass
class _Watchdog:
    loop: PacedLoop
    limit_s: float
    tripped: str | None = None
    native_id: int | None = None
    _stop: threading.Event = field(default_factory=threading.Event)

    def start(self) -> threading.Thread:
        t = threading.Thread(target=self._run, name="hystctl-watchdog", daemon=True)
        t.start()
        return t

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        self.native_id = threading.get_native_id()
        loop = self.loop
        last, since = loop.beat, time.perf_counter()
        while not self._stop.wait(self.limit_s / 4):
            beat = loop.beat
            now = time.perf_counter()
            if beat != last:
                last, since = beat, now
                continue
            if now - since >= self.limit_s:
                with loop.lock:
                    if self._stop.is_set():
                        return
                    self.tripped = (f"watchdog: no cycle finished for {now - since:.3g} s "
                                    f"(limit {self.limit_s:g} s) after sample {beat}")
                    loop.send_safe_locked()
                return


class PacedLoop:
    """One session with a rig: hello, paced phases, safe values (module docstring).

    Parameters
    ----------
    link : Link
        The open connection.
    plant : hystctl.plants.rig.RigPlant
        Names, units, limits, safe values, timeouts (its ``params``).
    controller : Controller or None
        None for an open-loop drive.
    dt : float
        Sample time ``Ts`` [s].
    seed : int
        The run's seed (sent in the hello: an emulator seeds its sensor noise with it).
    """

    def __init__(self, link: Link, plant, controller, dt: float, *, seed: int = 0) -> None:
        from hystctl.loop import loop_path

        self.link = link
        self.plant = plant
        self.controller = controller
        self.dt = float(dt)
        self.seed = int(seed)
        p = plant.params
        self.batch = p.batch if controller is None else 1
        self.period = self.batch * self.dt
        self.timeout = float(p.timeout)
        # at most a quarter period of busy-waiting: a loop that spins all the time under
        # SCHED_FIFO runs into the kernel's real-time throttling (measured: 35-45 ms stalls
        # once a second at 5-20 kHz with a 250 us spin)
        self.spin = min(float(p.spin_us) * 1e-6, 0.25 * self.period)
        self.watchdog_s = float(p.watchdog_s) if p.watchdog_s else max(0.05, 20 * self.period,
                                                                        3 * self.timeout)
        names = plant.input_names
        lim = plant.input_limits
        self.lo = np.array([lim[n][0] for n in names], dtype=float)
        self.hi = np.array([lim[n][1] for n in names], dtype=float)
        self.slew = np.array([plant.slew[n] * self.dt for n in names], dtype=float)
        self.safe = plant.safe.astype(float)
        rng = plant.output_ranges
        self.ylo = np.array([rng[n][0] for n in plant.output_names], dtype=float)
        self.yhi = np.array([rng[n][1] for n in plant.output_names], dtype=float)
        self.n_in, self.n_out = len(names), len(plant.output_names)
        self.stuck_n = (int(round(p.stuck_s / self.dt)) if p.stuck_s else 0)
        commands = tuple(controller.commands) if controller is not None else ()
        self.n_ref = len(controller.references) if controller is not None else 0
        self.cmd_to_in = np.array([names.index(c) for c in commands], dtype=np.int64)
        # what runs the controller, and the loop's other kernels (one generated module)
        from hystctl.loop.compiled import specialise
        from hystctl.loop.nulls import null_step
        from hystctl.rig import host_template

        self.kernel = None
        self.cstate = np.zeros(0)
        cc = None
        if controller is not None:
            # as the simulated loops do (hystctl.loop): the sample time, then the plant (a
            # Python step may need the plant's layout, e.g. the index of a measured load)
            controller.bind(self.dt)
            if hasattr(controller, "bind_plant"):
                controller.bind_plant(plant)
            path, _, cc = loop_path(_NullPlantFor(plant), controller, self.dt)
        self.kernels = specialise(host_template,
                                  controller_step=cc.step if cc is not None else null_step)
        if controller is not None:
            self.cstate = np.array(controller.initial_state(), dtype=float)
            if cc is not None:
                self.kernel = self.kernels.command
                self.cparams = cc.params
                self.path = "paced (compiled controller step)"
            else:
                self.path = "paced (Python controller step: " + path.partition("(")[2].rstrip(
                    ")") + ")"
        else:
            self.path = "paced (open-loop drive" + (f", {self.batch} samples per frame)"
                                                    if self.batch > 1 else ")")
        # buffers (the loop allocates nothing)
        # bytearrays seen as uint8 arrays: the kernels write them, Python reads bytes as ints
        self.txb = bytearray(F.frame_length(F.MAX_SAMPLES, max(self.n_in, 6)))
        self.rxb = bytearray(F.frame_length(F.MAX_SAMPLES, max(self.n_out + 3, 1)))
        self.tx = np.frombuffer(self.txb, dtype=np.uint8)
        self.rx = np.frombuffer(self.rxb, dtype=np.uint8)
        self.txv, self.rxv = memoryview(self.txb), memoryview(self.rxb)
        self.vals = np.zeros(F.MAX_SAMPLES * max(self.n_in, 6), dtype=np.float32)
        self.meas = np.zeros(F.MAX_SAMPLES * max(self.n_out, 1))
        self.scratch = np.zeros(1, dtype=np.float32)
        self.u = self.safe.copy()
        self.u_last = self.safe.copy()  # the device is at its safe values after the hello
        self.u_prev = np.zeros(self.n_in)
        self.y = np.zeros(self.n_out)
        self.c = np.zeros(max(len(commands), 1) if controller is not None else 0)
        self.stuck_count = np.zeros(self.n_out, dtype=np.int64)
        self.info = np.zeros(4)
        self.stats = np.zeros(8)
        self.hist_late = np.zeros(K.HIST_US, dtype=np.int64)
        self.hist_rtt = np.zeros(K.HIST_US, dtype=np.int64)
        self.overruns = np.zeros((MAX_OVERRUNS, 3))
        self.empty_c = np.zeros(0)
        self.empty_idx = np.zeros(0, dtype=np.int64)
        self.empty_ref = np.zeros((1, 1))
        self.seq = 0  # samples sent since the hello
        self.beat = 0
        self.lock = threading.Lock()
        self.safe_sent = False
        self.safe_acked = False
        self.safe_error: str | None = None
        self.origin: float | None = None  # perf_counter of the phase's first deadline
        self.watchdog: _Watchdog | None = None
        self.scheduling = "SCHED_OTHER"

    # -- compiling before the clock starts ---------------------------------------------------
    def warm_up(self) -> None:
        """Call every kernel once on copies (compiles or loads them: a first call inside the
        loop would take seconds); nothing is sent, no state changes."""
        n = 2
        ref = np.zeros((n, max(self.n_ref, 1)))
        exo = np.tile(self.safe, (n, 1))
        rec = np.zeros((4, 1 + self.n_ref + self.n_in + self.n_out + 1))
        info = np.zeros(4)
        tx = np.zeros_like(self.tx)
        args = (ref, self.n_ref, exo, self.cmd_to_in, self.lo, self.hi, self.slew,
                self.u_last.copy(), self.u.copy(), self.u_prev.copy(), self.y.copy())
        if self.kernel is not None:
            self.kernel(0, 0, 0.0, ref, *args, self.c.copy(), self.cstate.copy(), self.cparams,
                        self.vals.copy(), self.scratch.copy(), tx, rec, 0, info)
        elif self.controller is not None:
            self.kernels.command_python(0, 0, 0.0, self.c.copy(), *args, self.vals.copy(),
                                        self.scratch.copy(), tx, rec, 0, info)
        else:
            self.kernels.command_open(0, 0, 1, 0.0, self.dt, self.empty_c, self.empty_idx,
                            self.empty_ref, exo, self.lo, self.hi, self.slew, self.u_last.copy(),
                            self.u.copy(), self.u_prev.copy(), self.y.copy(), self.vals.copy(),
                            self.scratch.copy(), tx, rec, 0, 4, info)
        reply = np.frombuffer(bytearray(F.encode_frame("M", 0, np.zeros((1, self.n_out)))),
                              dtype=np.uint8)
        self.kernels.reply(reply, reply.size, 0, 1, 0.0, 0.0, self.period, self.y.copy(),
                           self.ylo, self.yhi, self.stuck_n, self.stuck_count.copy(),
                           self.meas.copy(), self.scratch.copy(), rec, 0, 4, rec.shape[1] - 1,
                           1 + self.n_ref + self.n_in, np.zeros(8),
                           np.zeros(K.HIST_US, dtype=np.int64),
                           np.zeros(K.HIST_US, dtype=np.int64), np.zeros((1, 3)), info)

    # -- the hello --------------------------------------------------------------------------
    def hello(self) -> np.ndarray:
        """Open the session; the device's first measurement ``y(0)``.

        Raises
        ------
        RigError
            No answer within ``connect_timeout``, or an answer that is not a valid hello for
            this rig (exit code 2: nothing has been commanded).
        """
        p = self.plant.params
        url = self.link.url
        frame = F.encode_frame("H", 0, F.hello_values(self.dt, self.n_in, self.n_out,
                                                       self.seed))
        try:
            self.link.send(frame)
            got = self.link.read_into(self.rxv[:F.HEADER], time.perf_counter() + p.connect_timeout)
            if self.rx[0] != F.SYNC0 or self.rx[1] != F.SYNC1:
                raise RigError(f"plant.params.url: {url}: the device's answer is not a frame "
                               f"(garbage bytes {bytes(self.rx[:got]).hex(' ')}); is it running "
                               "the hystctl rig protocol (docs/rig_protocol.md) at this baud "
                               "rate?")
            total = F.frame_length(int(self.rx[3]), int(self.rx[4]))
            self.link.read_into(self.rxv[F.HEADER:total],
                                time.perf_counter() + p.connect_timeout)
        except LinkTimeout:
            raise RigError(f"plant.params.url: {url}: the device never answered the hello "
                           f"within {p.connect_timeout:g} s (connect_timeout); is its firmware "
                           "running the hystctl rig protocol (docs/rig_protocol.md)?") from None
        except (LinkClosed, LinkIOError) as exc:
            raise RigError(f"plant.params.url: {url}: {exc}") from None
        try:
            fr = F.parse_frame(bytes(self.rx[:total]))
        except F.FrameError as exc:
            raise RigError(f"plant.params.url: {url}: bad hello from the device: {exc}") from None
        if fr.type == "E":
            what = F.ERROR_CODES.get(int(fr.values[0, 0]), f"code {int(fr.values[0, 0])}")
            raise RigError(f"plant.params.url: {url}: the device refused the hello: {what}")
        if fr.type != "H" or fr.seq != 0:
            raise RigError(f"plant.params.url: {url}: the device answered the hello with a "
                           f"{fr.type!r} frame of sequence {fr.seq}, expected 'H' 0")
        v = fr.values.ravel()
        if v.size < 3 or int(v[0]) != F.VERSION:
            raise RigError(f"plant.params.url: {url}: the device speaks protocol version "
                           f"{v[0] if v.size else '?'}, hystctl {F.VERSION}")
        if int(v[1]) != self.n_in or int(v[2]) != self.n_out or v.size != 3 + self.n_out:
            raise RigError(f"plant.params.url: {url}: the device has {int(v[1])} input(s) and "
                           f"{int(v[2])} output(s); the rig declares {self.n_in} "
                           f"({', '.join(self.plant.input_names)}) and {self.n_out} "
                           f"({', '.join(self.plant.output_names)})")
        self.y[:] = v[3:]
        for i, name in enumerate(self.plant.output_names):
            if not (np.isfinite(self.y[i]) and self.ylo[i] <= self.y[i] <= self.yhi[i]):
                lo, hi = self.plant.output_ranges[name]
                raise RigError(f"plant.params.outputs: {name} reads {self.y[i]:g} at the "
                               f"hello, outside its range [{lo:g}, {hi:g}]: the rig is not at "
                               "rest or its sensor is out of order")
        return self.y.copy()

    # -- the safe values ----------------------------------------------------------------
    def send_safe_locked(self) -> None:
        """Send the safe frame (the caller holds :attr:`lock`); never raises."""
        frame = F.encode_frame("S", self.seq, self.safe)
        try:
            self.link.send(frame)
            self.safe_sent = True
        except OSError as exc:
            self.safe_error = str(exc)

    def send_safe(self, *, ack_s: float = 0.05) -> None:
        """Send the safe values now (once), then read the device's acknowledgement briefly."""
        with self.lock:
            if self.safe_sent:
                return
            self.send_safe_locked()
        if not self.safe_sent:
            return
        try:
            end = time.perf_counter() + ack_s
            # skip a reply still in flight (a frame answered after its cycle's deadline)
            for _ in range(4):
                self.link.read_into(self.rxv[:F.HEADER], end)
                if self.rx[0] != F.SYNC0 or self.rx[1] != F.SYNC1:
                    return
                total = F.frame_length(int(self.rx[3]), int(self.rx[4]))
                self.link.read_into(self.rxv[F.HEADER:total], end)
                if self.rx[2] == F.MEASURE and self.rx[5] & F.ST_SAFE:
                    self.safe_acked = True
                    return
        except OSError:
            return

    # -- the paced phases ---------------------------------------------------------------------
    def run(self, ref, exo, n: int, recorder, stop: Stop, *,
            deadline0: float | None = None, ahead=None) -> PhaseResult:
        """Run ``n`` paced samples of a phase; rows go to ``recorder``.

        Parameters
        ----------
        ref : ndarray, shape (n, n_ref)
            References (closed loop; ignored open loop).
        exo : ndarray, shape (n, n_in)
            Signals of every input (commanded ones are overwritten).
        recorder : Recorder
        stop : Stop
        deadline0 : float, optional
            ``perf_counter`` of the phase's first deadline (default: 20 ms from now, or right
            after the previous phase's last deadline).
        ahead : ndarray, optional
            The references after this phase's last (the next phase's first), for a controller
            with ``preview > 0``: it is handed ``r(k + preview)`` as in the simulations
            (:func:`hystctl.loop.previewed`; without ``ahead`` the last reference is held).

        Returns
        -------
        PhaseResult
            On a fault the safe values have been sent; on KeyboardInterrupt (a second stop
            request) too, and it propagates.
        """
        if deadline0 is None:
            deadline0 = (self._next_deadline if getattr(self, "_next_deadline", None)
                         else time.perf_counter() + 0.02)
        self.origin = deadline0  # the phase's t = 0 (data.csv and preroll.csv each from 0)
        ref = np.ascontiguousarray(ref, dtype=float)
        p = int(getattr(self.controller, "preview", 0) or 0)
        ref_c = np.ascontiguousarray(previewed(ref, ahead, p)) if p > 0 else ref
        exo = np.ascontiguousarray(exo, dtype=float)
        if self.watchdog is None:
            self.watchdog = _Watchdog(self, self.watchdog_s)
            self.watchdog.start()
        sched = self._realtime(recorder)
        gc_was = gc.isenabled()
        switch = sys.getswitchinterval()
        gc.disable()
        sys.setswitchinterval(SWITCH_INTERVAL)
        self.sent = self.answered = 0
        try:
            done, fault = self._cycles(ref, ref_c, exo, n, recorder, stop, deadline0)
            recorder.done = done
        except BaseException:  # a second stop request, or a bug: the actuator goes safe first
            self.send_safe()
            # the rows of a frame sent but not answered are kept (their commands acted)
            if self.sent > self.answered:
                rec = recorder.rec
                self._unanswered(rec, self.answered % recorder.size, recorder.size,
                                 self.sent - self.answered, rec.shape[1] - 1,
                                 1 + self.n_ref + self.n_in, rtt=True)
            recorder.done = self.sent
            raise
        finally:
            sys.setswitchinterval(switch)
            if gc_was:
                gc.enable()
            self._normal(sched)
        if fault is not None:
            self.send_safe()
        stopped = fault is None and done < n
        return PhaseResult(done, fault, stopped)

    def _cycles(self, ref, ref_c, exo, n, recorder, stop, d0):
        """The loop itself: returns ``(samples done, fault or None)``."""
        pc = time.perf_counter
        sleep = time.sleep
        link = self.link
        lock = self.lock
        wd = self.watchdog
        dt, nb, spin, timeout, period = self.dt, self.batch, self.spin, self.timeout, self.period
        txv, rxv, rx, rxb = self.txv, self.rxv, self.rx, self.rxb
        HEADER = F.HEADER
        rxcap = self.rx.shape[0]
        rec, size, block = recorder.rec, recorder.size, recorder.block_rows
        rtt_col = rec.shape[1] - 1
        y_col = 1 + self.n_ref + self.n_in
        kernel, controller = self.kernel, self.controller
        accept = self.kernels.reply
        command_python, command_open = self.kernels.command_python, self.kernels.command_open
        u, u_last, u_prev, y, c = self.u, self.u_last, self.u_prev, self.y, self.c
        lo, hi, slew, info = self.lo, self.hi, self.slew, self.info
        vals, scratch, tx = self.vals, self.scratch, self.tx
        cmd_to_in, n_ref = self.cmd_to_in, self.n_ref
        ylo, yhi, stuck_n, stuck_count, meas = self.ylo, self.yhi, self.stuck_n, \
            self.stuck_count, self.meas
        stats, hl, hr, ovr = self.stats, self.hist_late, self.hist_rtt, self.overruns
        cs, cp = self.cstate, getattr(self, "cparams", None)
        one_ref = n_ref == 1
        one_out = self.n_out == 1
        next_commit = block
        k = 0
        while k < n:
            d = d0 + k * dt
            rem = d - pc()
            if rem > spin:
                sleep(rem - spin)
            while pc() < d:
                pass
            t = pc()
            seq = self.seq
            row = k % size
            m = nb if k + nb <= n else n - k  # the last frame of a drive may be shorter
            # -- the command ---------------------------------------------------------------
            try:
                if kernel is not None:
                    code, ntx = kernel(k, seq, t - self.origin, ref, ref_c, n_ref, exo, cmd_to_in,
                                       lo, hi, slew, u_last, u, u_prev, y, c, cs, cp, vals,
                                       scratch, tx, rec, row, info)
                elif controller is not None:
                    r = ref_c[k, 0] if one_ref else ref_c[k].copy()
                    out, cs = controller.step(r, y[0] if one_out else y.copy(), cs)
                    c[:] = out
                    code, ntx = command_python(k, seq, t - self.origin, c, ref, n_ref, exo,
                                                cmd_to_in, lo, hi, slew, u_last, u, u_prev, y,
                                                vals, scratch, tx, rec, row, info)
                else:
                    code, ntx = command_open(k, seq, m, t - self.origin, dt, self.empty_c,
                                                self.empty_idx, self.empty_ref, exo, lo, hi, slew,
                                                u_last, u, u_prev, y, vals, scratch, tx, rec,
                                                row, size, info)
            except HystctlError as exc:
                return k, RigFault(f"the controller failed at sample {k}: {exc.message}",
                                   "exception")
            except Exception as exc:  # noqa: BLE001 - a user's controller may raise anything
                return k, RigFault(f"the controller raised at sample {k}: "
                                   f"{type(exc).__name__}: {exc}", "exception")
            if code:
                return k, kernel_fault(code, info, k=k, t=k * dt, plant=self.plant,
                                       url=link.url)
            # -- the exchange --------------------------------------------------------------
            with lock:
                if wd.tripped is not None:
                    return k, RigFault(wd.tripped, "watchdog")
                try:
                    link.send(txv[:ntx])
                except OSError as exc:
                    return k, self._link_fault(exc, k, "sending")
            self.seq = seq + m
            self.sent = k + m
            # from here the frame's commands are out: its rows are recorded whatever follows
            try:
                end = t + timeout
                link.read_into(rxv[:HEADER], end)
                total = 12 + 4 * rxb[3] * rxb[4]
                if rxb[0] == 0xA5 and rxb[1] == 0x5A and total <= rxcap:
                    link.read_into(rxv[HEADER:total], end)
                else:
                    total = HEADER  # garbage or an impossible length: the kernel says which
            except OSError as exc:
                self._unanswered(rec, row, size, m, rtt_col, y_col, rtt=True)
                return k + m, self._link_fault(exc, k, "waiting for its reply")
            t2 = pc()
            code = accept(rx, total, seq, m, t - d, t2 - t, period, y, ylo, yhi, stuck_n,
                          stuck_count, meas, scratch, rec, row, size, rtt_col, y_col, stats, hl,
                          hr, ovr, info)
            if code:
                self._unanswered(rec, row, size, m, rtt_col, y_col, rtt=False)
                return k + m, kernel_fault(code, info, k=k, t=k * dt, plant=self.plant,
                                            url=link.url)
            k += m
            self.answered = k
            self.beat += 1
            if k >= next_commit:
                if not recorder.commit(k):
                    return k, self._writer_fault(recorder, k)
                next_commit += block
            if stop.signum is not None:
                break
        self._next_deadline = d0 + k * dt
        return k, None

    def _unanswered(self, rec, row, size, nb, rtt_col, y_col, *, rtt: bool) -> None:
        """Rows of a frame sent but not (validly) answered: the round trip (when no reply
        came) and the measurements after its first sample are unknown (NaN)."""
        for i in range(nb):
            r = (row + i) % size
            if rtt:
                rec[r, rtt_col] = np.nan
            if i:
                rec[r, y_col:y_col + self.n_out] = np.nan

    def _link_fault(self, exc: OSError, k: int, what: str) -> RigFault:
        url = self.link.url
        at = f"at sample {k} (t = {k * self.dt:.6g} s)"
        if isinstance(exc, LinkTimeout):
            return RigFault(f"timeout: no reply from the device at {url} within "
                            f"{self.timeout * 1e3:g} ms {at} ({exc}): a dropped frame, a stalled "
                            "or too slow device", "timeout")
        if isinstance(exc, LinkClosed):
            return RigFault(f"the device at {url} closed the connection {at} while hystctl was "
                            f"{what}", "closed")
        return RigFault(f"I/O error with the device at {url} {at} while {what}: {exc}", "io")

    @staticmethod
    def _writer_fault(recorder, k: int) -> RigFault:
        if recorder.error is not None:
            return RigFault(f"writing the data failed at sample {k}: {recorder.error.message}",
                            "writer")
        return RigFault(f"the data writer fell a whole ring ({recorder.size} rows) behind at "
                        f"sample {k}: the disk is slower than the run", "writer")

    # -- scheduling -------------------------------------------------------------------------
    def _realtime(self, recorder=None):
        """The loop thread's CPU and priority as the rig asks; what to restore.

        With a priority, the writer and watchdog threads get the next lower one (on any CPU):
        they hold the interpreter lock now and then, and a holder preempted by an ordinary
        process would stall the loop behind it (a priority inversion through the GIL).
        """
        p = self.plant.params
        words, old = [], {}
        if p.cpu is not None and hasattr(os, "sched_setaffinity"):
            try:
                old["cpus"] = os.sched_getaffinity(0)
                os.sched_setaffinity(0, {p.cpu})  # this thread only (Linux)
                words.append(f"cpu {p.cpu}")
            except OSError as exc:
                words.append(f"cpu {p.cpu} refused: {exc.strerror or exc}")
        prio = p.realtime_priority
        if prio and hasattr(os, "sched_setscheduler"):
            try:
                old["sched"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
                words.insert(0, f"SCHED_FIFO {prio}")
                helpers = [getattr(recorder, "native_id", None),
                           getattr(self.watchdog, "native_id", None)]
                old["helpers"] = [t for t in helpers if t is not None]
                for tid in old["helpers"]:
                    try:
                        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(max(1, prio - 1)))
                    except OSError:
                        pass
            except OSError as exc:
                old.pop("sched", None)
                words.insert(0, f"SCHED_OTHER (SCHED_FIFO {prio} refused: "
                                f"{exc.strerror or exc})")
        else:
            words.insert(0, "SCHED_OTHER")
        self.scheduling = ", ".join(words)
        return old

    @staticmethod
    def _normal(old) -> None:
        try:
            if "sched" in old:
                os.sched_setscheduler(0, old["sched"][0], os.sched_param(old["sched"][1]))
            for tid in old.get("helpers", ()):
                try:
                    os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                except OSError:
                    pass  # the thread has ended
            if "cpus" in old:
                os.sched_setaffinity(0, old["cpus"])
        except OSError:
            pass

    # -- the end ------------------------------------------------------------------------------
    def stop_watchdog(self) -> None:
        """Stop the watchdog thread (after the safe values are out)."""
        if self.watchdog is not None:
            self.watchdog.stop()

    def timing(self) -> dict:
        """The timing statistics so far (:func:`timing_summary`)."""
        return timing_summary(self.stats, self.hist_late, self.hist_rtt, self.overruns,
                              period=self.period, dt=self.dt, batch=self.batch,
                              scheduling=self.scheduling, spin_us=self.spin * 1e6,
                              timeout_s=self.timeout, watchdog_s=self.watchdog_s)


class _NullPlantFor:
    """The rig seen by :func:`hystctl.loop.loop_path`: it 'has' a compiled step, so the
    answer is about the controller alone."""

    def __init__(self, plant) -> None:
        self._plant = plant
        self.output_names = plant.output_names
        self.input_names = plant.input_names
        self.kind = plant.kind

    def compiled(self, dt):
        from hystctl.loop.compiled import CompiledPlant
        from hystctl.loop.nulls import NULL_PARAMS, null_output, null_update

        return CompiledPlant(null_output, null_update, NULL_PARAMS)

    def __getattr__(self, name):
        return getattr(self._plant, name)


def _quantile_us(hist: np.ndarray, q: float) -> float | None:
    total = int(hist.sum())
    if total == 0:
        return None
    idx = int(np.searchsorted(np.cumsum(hist), q * total, side="left"))
    return float(idx)


def timing_summary(stats, hist_late, hist_rtt, overruns, *, period: float, dt: float,
                   batch: int, scheduling: str, spin_us: float, timeout_s: float,
                   watchdog_s: float) -> dict:
    """The ``timing`` block of a rig run's ``meta.json``.

    Lateness (cycle start - deadline) and round trip (start - reply) in us: median and p99
    from 1 us histograms (the bin's lower edge), max exact; every overrun counted, the first
    :data:`MAX_OVERRUNS` listed as ``[sample, lateness_us, rtt_us]``; the load average when
    the numbers were taken.
    """
    n = int(stats[0])
    m = int(stats[3])
    load = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return {
        "cycles": n,
        "rate_hz": 1.0 / dt,
        "frame_period_s": period,
        "samples_per_frame": batch,
        "lateness_us": {"median": _quantile_us(hist_late, 0.5), "p99": _quantile_us(hist_late,
                                                                                     0.99),
                        "max": round(float(stats[1]) * 1e6, 1) if n else None,
                        "mean": round(float(stats[4]) / n * 1e6, 2) if n else None},
        "rtt_us": {"median": _quantile_us(hist_rtt, 0.5), "p99": _quantile_us(hist_rtt, 0.99),
                   "max": round(float(stats[2]) * 1e6, 1) if n else None},
        "overruns": m,
        "overrun_list": [[int(r[0]), round(float(r[1]) * 1e6, 1), round(float(r[2]) * 1e6, 1)]
                         for r in overruns[:min(m, MAX_OVERRUNS)]],
        "scheduling": scheduling,
        "spin_us": spin_us,
        "timeout_s": timeout_s,
        "watchdog_s": watchdog_s,
        "load_average": load,
        "histogram_resolution_us": 1,
    }
