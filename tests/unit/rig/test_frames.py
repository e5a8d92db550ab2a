"""The rig protocol and the compiled per-cycle kernels, against independent references.

* frames: the CRC's published check value, the compiled encoder against the plain-Python
  ``struct`` one (random frames), every corruption reported by the right code;
* the command kernel: random commands (NaN, inf and huge ones included) never leave the
  declared range or slew band, after the float32 rounding of the frame, and the frame carries
  exactly the recorded command; the simulated loop and the rig use one clip;
* the reply kernel: range, NaN and stuck sensors, sequence, device status and errors.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hystctl.rig import frames as F
from hystctl.rig import kernels as K

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=32)


def test_crc_is_ccitt_false():
    # the published check value of CRC-16/CCITT-FALSE
    assert F.crc16_py(b"123456789") == 0x29B1
    buf = np.frombuffer(b"123456789", dtype=np.uint8)
    assert F.crc16(buf, 0, 9) == 0x29B1


@settings(max_examples=60, deadline=None)
@given(ftype=st.sampled_from("HCSME"), seq=st.integers(0, 2**32 - 1), status=st.integers(0, 255),
       n=st.integers(1, 6), w=st.integers(1, 5), data=st.data())
def test_compiled_frame_equals_struct_frame(ftype, seq, status, n, w, data):
    vals = np.array(data.draw(st.lists(finite, min_size=n * w, max_size=n * w)))
    ref = F.encode_frame(ftype, seq, vals.reshape(n, w), status=status)
    buf = np.zeros(F.frame_length(n, w) + 8, dtype=np.uint8)
    length = F.put_frame(buf, ord(ftype), n, w, status, seq, vals.astype(np.float32),
                         np.zeros(1, np.float32))
    assert bytes(buf[:length]) == ref
    fr = F.parse_frame(ref)
    assert (fr.type, fr.n, fr.width, fr.status, fr.seq) == (ftype, n, w, status, seq)
    np.testing.assert_array_equal(fr.values.ravel(), vals.astype(np.float32))
    want = ord(ftype) if ftype != "E" else ord("M")
    code = F.check_frame(np.frombuffer(ref, np.uint8), len(ref), want, seq, n, w)
    assert code == (F.DEVICE_ERROR if ftype == "E" else F.OK)


def _frame(seq=7, values=(1.5,), status=0):
    return np.frombuffer(bytearray(F.encode_frame("M", seq, np.array(values).reshape(1, -1),
                                                  status=status)), dtype=np.uint8).copy()


@pytest.mark.parametrize("corrupt, code", [
    (lambda b: b.__setitem__(0, 0x00), F.BAD_SYNC),
    (lambda b: b.__setitem__(12, b[12] ^ 0x01), F.BAD_CRC),   # a value byte
    (lambda b: b.__setitem__(-1, b[-1] ^ 0xFF), F.BAD_CRC),   # the checksum itself
    (lambda b: b.__setitem__(6, 8), F.BAD_CRC),               # seq changed, CRC not redone
])
def test_corruptions_are_named(corrupt, code):
    b = _frame()
    corrupt(b)
    assert F.check_frame(b, b.size, F.MEASURE, 7, 1, 1) == code
    with pytest.raises(F.FrameError):
        F.parse_frame(bytes(b))


def test_wrong_sequence_type_shape_and_short():
    b = _frame(seq=8)
    assert F.check_frame(b, b.size, F.MEASURE, 7, 1, 1) == F.BAD_SEQ
    assert F.check_frame(b, b.size, F.COMMAND, 8, 1, 1) == F.BAD_TYPE
    assert F.check_frame(b, b.size, F.MEASURE, 8, 1, 2) == F.BAD_SHAPE
    assert F.check_frame(b, b.size - 1, F.MEASURE, 8, 1, 1) == F.SHORT


def test_hello_values_are_exact_in_float32():
    v = F.hello_values(1e-3, 2, 2, 3509516835)
    assert np.array_equal(v.astype(np.float32).astype(float), v)
    assert (int(v[4]) << 16 | int(v[5])) == 3509516835 and v[1] == 1_000_000


# -- the command kernel: the limits ---------------------------------------------------------
def _command(c, lo, hi, slew, u_last):
    n_in = lo.size
    out = {}
    rec = np.zeros((1, 1 + n_in + 1 + 1))
    info = np.zeros(4)
    tx = np.zeros(64, dtype=np.uint8)
    vals = np.zeros(n_in, dtype=np.float32)
    ul = u_last.copy()
    u = np.zeros(n_in)
    code, ntx = K.command_given(0, 3, 0.0, np.asarray(c, float), np.zeros((1, 1)), 0,
                                np.tile(u_last, (1, 1)), np.arange(n_in, dtype=np.int64), lo, hi,
                                slew, ul, u, np.zeros(n_in), np.zeros(1), vals,
                                np.zeros(1, np.float32), tx, rec, 0, info)
    out.update(code=code, ntx=ntx, u=u, u_last=ul, tx=tx, info=info, rec=rec)
    return out


limits = st.tuples(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3)).map(lambda p: (p[0], p[0] + p[1]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lim=st.lists(limits, min_size=1, max_size=3), data=st.data())
def test_random_commands_never_leave_the_limits(lim, data):
    lo = np.array([a for a, _ in lim])
    hi = np.array([b for _, b in lim])
    slew = np.array([data.draw(st.one_of(st.just(np.inf), st.floats(1e-3, 1e3)))
                     for _ in lim])
    u_last = np.array([np.float32(data.draw(st.floats(a, b))) for a, b in lim], dtype=float)
    u_last = np.clip(u_last, lo, hi)
    u_last = np.array([min(max(float(np.float32(v)), a), b) for v, a, b in
                       zip(u_last, lo, hi, strict=True)])
    wild = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                     st.floats(-1e40, 1e40, allow_nan=False))
    c = np.array([data.draw(wild) for _ in lim])
    r = _command(c, lo, hi, slew, u_last)
    assert r["code"] == K.F_NONE
    fr = F.parse_frame(bytes(r["tx"][:r["ntx"]]))
    sent = fr.values.ravel()
    np.testing.assert_array_equal(sent, r["u"])          # the frame is what is recorded
    np.testing.assert_array_equal(r["u_last"], r["u"])
    assert np.all(sent >= lo) and np.all(sent <= hi)     # the range, exactly
    step = np.abs(sent - u_last)
    assert np.all(step <= slew)                          # the slew band, exactly
    # the value is the clip of the wanted one, to float32's resolution
    want = np.clip(np.clip(c, u_last - slew, u_last + slew), lo, hi)
    np.testing.assert_allclose(sent, want, rtol=2e-7, atol=1e-30)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_command_is_a_fault_not_a_frame(bad):
    r = _command([bad], np.array([0.0]), np.array([1.0]), np.array([np.inf]), np.array([0.5]))
    assert r["code"] == K.F_COMMAND and r["ntx"] == 0
    np.testing.assert_array_equal(r["u_last"], [0.5])  # nothing applied


def test_the_simulated_loop_uses_the_same_clip():
    # slew-limited simulation: each step of u is at most slew * dt, inside the range
    from hystctl.controllers import make_controller
    from hystctl.loop import simulate
    from hystctl.plants import DEATwin

    twin = DEATwin()
    dt = 1e-3
    r = np.full(500, twin.normalization.y_from_n(0.9))
    res, _ = simulate(twin, make_controller("pi", kp=5.0, ki=50.0, dt=dt,
                                            normalization=twin.normalization), r, dt,
                      slew={"u": 20.0})
    du = np.diff(np.concatenate([[twin.rest_input()[0]], res.u]))
    assert np.max(np.abs(du)) <= 20.0 * dt + 1e-12
    assert res.u.min() >= 0.5 and res.u.max() <= 3.5
    # and the kernel applies the same rule to the same numbers
    lo, hi, slew = np.array([0.5]), np.array([3.5]), np.array([20.0 * dt])
    prev = twin.rest_input().astype(float)
    from hystctl.loop.limits import slew_and_clip

    for want in (10.0, -3.0, 0.51):
        u = np.array([want])
        ul = prev.copy()
        slew_and_clip(u, ul, lo, hi, slew)
        k = _command([want], lo, hi, slew, prev)
        assert k["u"][0] == pytest.approx(u[0], rel=1e-7)
        prev = k["u"].copy()


# -- the reply kernel -----------------------------------------------------------------------
def _accept(frame, *, y=0.0, lo=-1.0, hi=1.0, stuck_n=0, stuck=0, seq=7):
    yv = np.array([y])
    count = np.array([stuck], dtype=np.int64)
    rec = np.zeros((2, 4))
    info = np.zeros(4)
    code = K.accept(frame, frame.size, seq, 1, 0.0, 1e-4, 1e-3, yv, np.array([lo]),
                    np.array([hi]), stuck_n, count, np.zeros(4), np.zeros(1, np.float32), rec, 0,
                    2, 3, 2, np.zeros(8), np.zeros(K.HIST_US, np.int64),
                    np.zeros(K.HIST_US, np.int64), np.zeros((4, 3)), info)
    return code, yv, info, count


def test_reply_checks():
    assert _accept(_frame(values=(0.25,)))[0] == K.F_NONE
    assert _accept(_frame(values=(0.25,)))[1][0] == np.float32(0.25)
    code, _, info, _ = _accept(_frame(values=(1.5,)))
    assert code == K.F_SENSOR_RANGE and info[1] == 1.5
    assert _accept(_frame(values=(np.nan,)))[0] == K.F_SENSOR_NAN
    code, _, info, _ = _accept(_frame(seq=9))
    assert code == K.F_SEQ and info[0] == 9
    assert _accept(_frame(status=F.ST_WATCHDOG))[0] == K.F_DEVICE_STATUS
    err = np.frombuffer(bytearray(F.encode_frame("E", 7, [3])), np.uint8).copy()
    code, _, info, _ = _accept(err)
    assert code == K.F_DEVICE_ERROR and info[0] == 3
    # stuck: the same reading stuck_n times in a row
    assert _accept(_frame(values=(0.25,)), y=0.25, stuck_n=3, stuck=1)[0] == K.F_NONE
    assert _accept(_frame(values=(0.25,)), y=0.25, stuck_n=3, stuck=2)[0] == K.F_SENSOR_STUCK
    assert _accept(_frame(values=(0.5,)), y=0.25, stuck_n=3, stuck=2)[3][0] == 0
