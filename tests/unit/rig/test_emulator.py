"""The emulator's side of the protocol, in this process (a thread serves, raw sockets ask).

The independent reference of what it serves is the plant's own open-loop response
(:meth:`hystctl.plants.Plant.respond`, the simulations' loop): the reply to command ``k`` is
``y(k + 1)`` of that response, to float32. Every socket has a timeout.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.noise import NOISE_BLOCK, noise_matrix
from hystctl.plants import DEATwin
from hystctl.plants.piezo_twin import PiezoTwin
from hystctl.rig import frames as F
from hystctl.rig.emulator import GARBAGE, Emulator, Faults, NoiseStream, read_record

DT = 1e-3


@pytest.mark.parametrize("channels", [1, 2])
def test_noise_stream_is_the_simulations_noise(channels):
    ns = NoiseStream(11, channels)
    parts = [ns.take(n) for n in (1, 700, NOISE_BLOCK - 701, 5, 3000)]
    got = np.concatenate(parts)
    np.testing.assert_array_equal(got, noise_matrix(11, 0, got.shape[0], channels))


class Host:
    """A raw protocol client with a timeout on every read."""

    def __init__(self, url: str) -> None:
        port = int(url.rsplit(":", 1)[1])
        self.s = socket.create_connection(("127.0.0.1", port), timeout=10)

    def send(self, data: bytes) -> None:
        self.s.sendall(data)

    def frame(self) -> F.Frame:
        head = self._exact(F.HEADER)
        rest = self._exact(F.frame_length(head[3], head[4]) - F.HEADER)
        return F.parse_frame(head + rest)

    def _exact(self, n: int) -> bytes:
        out = b""
        while len(out) < n:
            chunk = self.s.recv(n - len(out))
            if not chunk:
                raise ConnectionError("closed")
            out += chunk
        return out

    def hello(self, n_in=1, n_out=1, seed=3) -> F.Frame:
        self.send(F.encode_frame("H", 0, F.hello_values(DT, n_in, n_out, seed)))
        return self.frame()

    def close(self) -> None:
        self.s.close()


@pytest.fixture
def served(tmp_path):
    """``start(plant, **kw)`` -> the emulator, serving in a thread until the test ends."""
    made = []

    def start(plant, **kw):
        emu = Emulator(plant, record=tmp_path / "record.csv", **kw)
        emu.warm_up()
        t = threading.Thread(target=emu.serve, daemon=True)
        t.start()
        made.append((emu, t))
        return emu

    yield start
    for emu, t in made:
        emu.stop()
        t.join(10)
        emu.close()
        assert not t.is_alive()


def test_replies_are_the_plants_response(served, tmp_path):
    twin = DEATwin()
    emu = served(twin)
    u = 0.5 + 1.5 * (1 - np.cos(2 * np.pi * 2.0 * np.arange(400) * DT))
    y_ref, _ = twin.respond(u, DT, seed=3)
    h = Host(emu.url)
    hi = h.hello()
    assert hi.type == "H" and hi.values.ravel()[:3].tolist() == [F.VERSION, 1, 1]
    assert hi.values[0, 3] == np.float32(y_ref[0])
    got = []
    for k, v in enumerate(u):
        h.send(F.encode_frame("C", k, [v]))
        fr = h.frame()
        assert (fr.type, fr.seq, fr.status) == ("M", k, 0)
        got.append(fr.values[0, 0])
    # command k -> y(k + 1); u and y went through float32 (relative 6e-8)
    np.testing.assert_allclose(got[:-1], y_ref[1:], rtol=0, atol=1e-6)
    h.send(F.encode_frame("S", len(u), [0.5]))
    assert h.frame().status & F.ST_SAFE
    h.send(F.encode_frame("C", len(u), [1.0]))  # latched: no command until a new hello
    fr = h.frame()
    assert fr.type == "E" and int(fr.values[0, 0]) == 10
    h.close()
    time.sleep(0.05)
    emu.stop()
    rows = [r for r in _wait_record(tmp_path / "record.csv", "D")]
    kinds = [r[2] for r in rows]
    assert kinds[0] == "H" and kinds.count("C") == len(u) and kinds[-2:] == ["S", "D"]


def _wait_record(path, last_kind, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            rows = read_record(path)
            if rows and rows[-1][2] == last_kind:
                return rows
        time.sleep(0.02)
    raise AssertionError(f"no {last_kind} row in {path}")


def test_batched_frames_and_two_inputs(served):
    piezo = PiezoTwin()
    emu = served(piezo)
    n = 50
    u = np.column_stack([60 + 40 * np.sin(np.arange(n) * 0.2), 20 * np.cos(np.arange(n) * 0.1)])
    y_ref, _ = piezo.respond(u, DT, seed=3)
    h = Host(emu.url)
    assert h.hello(2, 2).values.shape == (1, 5)
    got = []
    for k in range(0, n, 10):  # ten samples per frame
        h.send(F.encode_frame("C", k, u[k:k + 10]))
        fr = h.frame()
        assert (fr.n, fr.width, fr.seq) == (10, 2, k)
        got.append(fr.values)
    got = np.concatenate(got)
    np.testing.assert_allclose(got[:-1], y_ref[1:], rtol=1e-5, atol=1e-4)
    h.close()


def test_protocol_errors_are_answered(served):
    emu = served(DEATwin())
    h = Host(emu.url)
    h.send(F.encode_frame("C", 0, [1.0]))  # before the hello
    assert int(h.frame().values[0, 0]) == 4
    fr = F.encode_frame("H", 0, F.hello_values(DT, 2, 1, 0))  # wrong number of inputs
    h.send(fr)
    assert int(h.frame().values[0, 0]) == 6
    h.hello()
    bad = bytearray(F.encode_frame("C", 0, [1.0]))
    bad[-1] ^= 0xFF
    h.send(bytes(bad))
    assert int(h.frame().values[0, 0]) == 1
    h.send(F.encode_frame("C", 5, [1.0]))  # expected 0
    assert int(h.frame().values[0, 0]) == 3
    other = Host(emu.url)  # a second host while this one is served
    fr = other.frame()
    assert fr.type == "E" and int(fr.values[0, 0]) == 7
    other.close()
    h.close()


def test_device_watchdog_goes_safe(served, tmp_path):
    emu = served(DEATwin(), watchdog_s=0.05)
    h = Host(emu.url)
    h.hello()
    h.send(F.encode_frame("C", 0, [1.0]))
    h.frame()
    time.sleep(0.3)  # no command: the device's watchdog applies the safe values
    h.send(F.encode_frame("C", 1, [1.0]))
    fr = h.frame()
    assert fr.type == "E" and int(fr.values[0, 0]) == 8 and fr.status & F.ST_SAFE
    h.close()
    rows = _wait_record(tmp_path / "record.csv", "D")
    assert "W" in [r[2] for r in rows]


def test_faults_of_the_replies(served):
    faults = Faults(bad_crc={1}, bad_seq={2}, garbage={3}, drop={4})
    emu = served(DEATwin(), faults=faults)
    h = Host(emu.url)
    h.hello()
    h.send(F.encode_frame("C", 0, [1.0]))
    assert h.frame().seq == 0
    h.send(F.encode_frame("C", 1, [1.0]))
    with pytest.raises(F.FrameError, match="checksum"):
        h.frame()
    h.send(F.encode_frame("C", 2, [1.0]))
    assert h.frame().seq == 3
    h.send(F.encode_frame("C", 3, [1.0]))
    raw = h._exact(len(GARBAGE) + F.frame_length(1, 1))
    assert raw.startswith(GARBAGE) and F.parse_frame(raw[len(GARBAGE):]).seq == 3
    with pytest.raises(F.FrameError, match="frame start"):
        F.parse_frame(raw)
    h.send(F.encode_frame("C", 4, [1.0]))  # dropped: nothing comes
    h.s.settimeout(0.3)
    with pytest.raises(TimeoutError):
        h._exact(1)
    h.close()


def test_only_simulated_plants_with_compiled_steps():
    from hystctl.plants.rig import RigPlant

    rig = RigPlant(url="socket://127.0.0.1:9", inputs=[{"name": "u", "range": [0, 1],
                                                        "slew": 1, "safe": 0}],
                   outputs=[{"name": "y", "range": [0, 1]}])
    with pytest.raises(InputError, match="real device"):
        Emulator(rig)


def test_binds_loopback_only(served):
    emu = served(DEATwin())
    assert emu._listener.getsockname()[0] == "127.0.0.1"
    assert emu.url.startswith("socket://127.0.0.1:")
