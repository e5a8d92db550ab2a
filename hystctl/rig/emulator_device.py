"""Device-side control in ``hystctl emulate``: the generated C closing the loop on the
emulator's own clock (docs/rig_protocol.md, "Device-side control").

A version-2 hello with the device mode starts a :class:`DeviceSession`: the plant at rest,
the generated controller at ``NAME_init``, its commands at their safe values. The host's R
frames (references, in order) fill a buffer; when ``lead`` of them have arrived (or the whole
run) the session's clock starts (``t0``, CLOCK_MONOTONIC) and block ``j`` of samples
``j B .. j B + B - 1`` is due at ``t0 + j B Ts``. At that time the emulator runs the block in
one compiled call (:class:`hystctl.rig.device.DeviceBlock`: the plant's steps and the
library's ``NAME_step``, no Python per sample) and sends its D frame (``y``, ``u``, the
lateness of each sample on its clock, its status bits). A block whose references are not all
there at its due time is an *underrun*: the commands go to their safe values (``NAME_safe``),
latched, and the host is told with ``E 11`` (status SAFE | UNDERRUN). A non-finite command
(the step's ``NAME_NONFINITE``) ends the loop at the safe values with status FAULT | SAFE. A
safe frame, the end of the connection or the emulator's watchdog latch the safe values too.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.rig import frames as F

__all__ = ["DeviceSession", "device_hello"]

#: the emulator sleeps until this long before a block's due time, then spins [s]
SPIN_S = 200e-6
#: and stops waiting for frames this long before it [s] (poll's resolution is 1 ms)
EARLY_S = 1.5e-3


class DeviceSession:
    """One host's device-mode session (module docstring).

    Its ``u``, ``y``, ``latched``, ``watchdog``, ``frames``, ``k`` and ``last_frame`` are what
    the emulator's common code reads of a session (the safe frame, the watchdog, the end).
    """

    device = True

    def __init__(self, emu, dt: float, seed: int, *, block: int, lead: int,
                 samples: int) -> None:
        self.dt = dt
        self.dt_ns = int(round(dt * 1e9))
        self.dev = emu.device_block(dt)
        self.dev.reset()
        self.block, self.lead, self.total = block, lead, samples
        self.ref = np.zeros((samples, max(self.dev.n_ref, 1)))
        self.have = 0  # references received (samples)
        self.k = 0  # samples run
        self.t0: int | None = None  # the clock of sample 0 [ns]
        self.frames = 0  # D frames sent
        self.r_frames = 0  # R frames received
        self.latched = False
        self.watchdog = False
        self.stopped = ""  # why the loop stopped before the end (underrun, fault)
        self.noise = emu.noise_stream(seed)
        self.buf = self.noise.take(4096)
        self.base = 0
        self.out = np.zeros(F.MAX_SAMPLES * self.dev.width, dtype=np.float32)
        self.y = self.dev.measure(self.buf, 0)
        self.u = self.dev.u  # the inputs the plant holds (the safe frame writes them)
        self.last_frame = time.monotonic()

    @property
    def running(self) -> bool:
        """The clock runs and samples remain."""
        return self.t0 is not None and not self.latched and self.k < self.total

    def due_ns(self) -> int:
        """The due time of the next block's first sample (CLOCK_MONOTONIC, ns)."""
        return self.t0 + self.k * self.dt_ns

    def _noise_row(self, n: int) -> int:
        """The buffer row of sample ``k``, with rows for ``n`` samples from there."""
        if self.k - self.base + n > self.buf.shape[0]:
            keep = self.buf[self.k - self.base:]
            self.buf = np.ascontiguousarray(np.concatenate([keep, self.noise.take(max(4096,
                                                                                      n))]))
            self.base = self.k
        return self.k - self.base

    def reference(self, fr: F.Frame) -> int:
        """Take an R frame; 0, or the error code to answer (its safe values applied)."""
        n_ref = self.dev.n_ref
        if fr.type != "R" or fr.width != n_ref or fr.n > self.block \
                or self.have + fr.n > self.total:
            return 2
        if fr.seq != self.have:
            return 3
        self.ref[self.have:self.have + fr.n, :n_ref] = fr.values
        self.have += fr.n
        self.r_frames += 1
        if self.t0 is None and (self.have >= self.lead * self.block or self.have == self.total):
            self.t0 = time.monotonic_ns()  # the device's clock starts: sample 0 is due now
        return 0

    def go_safe(self, why: str) -> None:
        """``NAME_safe``: the commands at their safe values, latched."""
        self.dev.safe()
        self.latched = True
        self.stopped = self.stopped or why

    def run_block(self) -> tuple[bytes | None, str]:
        """Wait for the next block's due time and run it: ``(frame to send, event)``.

        The frame is its D frame, or the E 11 of an underrun; the event names it for the
        record (``B`` a block, ``U`` an underrun, ``F`` a fault).
        """
        due = self.due_ns()
        rem = (due - time.monotonic_ns()) / 1e9
        if rem > SPIN_S:
            time.sleep(rem - SPIN_S)
        while time.monotonic_ns() < due:
            pass
        k0 = self.k
        n = min(self.block, self.total - k0)
        if self.have < k0 + n:
            self.go_safe(f"underrun at sample {self.have}")
            return (F.encode_frame("E", self.have, [F.E_UNDERRUN],
                                   status=F.ST_SAFE | F.ST_UNDERRUN), "U")
        row = self._noise_row(n)
        done, status = self.dev.run(self.ref, k0, n, self.buf, row, self.t0, k0, self.out)
        self.k += done
        self.frames += 1
        self.y = self.dev.y.copy()
        event = "B"
        if status & F.ST_FAULT:
            self.go_safe(f"non-finite command at sample {k0 + done - 1}")
            event = "F"
        vals = self.out[:done * self.dev.width].reshape(done, self.dev.width)
        return F.encode_frame("D", k0, vals, status=status), event


def device_hello(emu, values: np.ndarray, seed: int):
    """A version-2 hello's session and reply: ``(session or None, reply bytes)``."""
    plant = emu.plant
    n_in, n_out = len(plant.input_names), len(plant.output_names)
    v = values
    if v.size < 12 or int(v[6]) != F.MODE_DEVICE:
        return None, F.encode_frame("E", 0, [2])
    if emu.library is None:
        return None, F.encode_frame("E", 0, [F.E_NO_DEVICE_MODE])
    if int(v[2]) != n_in or int(v[3]) != n_out:
        return None, F.encode_frame("E", 0, [6])
    dt = round(float(v[1])) / 1e9
    if not dt > 0:
        return None, F.encode_frame("E", 0, [5])
    n_ref, block, lead = int(v[7]), int(v[8]), int(v[9])
    samples = (int(v[10]) << 16) | int(v[11])
    lib = emu.library
    if n_ref != lib.n_ref or not 1 <= block <= F.MAX_SAMPLES or lead < 1 or samples < 1:
        return None, F.encode_frame("E", 0, [F.E_CONTROLLER])
    if abs(lib.info["dt"] - dt) > 1e-9 * dt + 1e-12:
        return None, F.encode_frame("E", 0, [5])  # the controller was generated for its Ts
    s = DeviceSession(emu, dt, seed, block=block, lead=lead, samples=samples)
    bits = 32 if lib.dtype is np.float32 else 64
    reply = F.encode_frame("H", 0, [F.VERSION_DEVICE, n_in, n_out, lib.n_ref,
                                    lib.info["preview"], bits, lib.info.get("id", 0), *s.y])
    return s, reply
