"""Controllers: linear map, DIHC, PI discretization and anti-windup, limits, registry."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hystctl.controllers import CONTROLLERS, make_controller
from hystctl.errors import InputError, NotInvertibleError
from hystctl.models import MPIM, TABLE_I, PIModel
from hystctl.units import Normalization

NZ = Normalization(u_zero=0.5, u_span=3.0, y_zero=0.0, y_range=5.0)
#: the DEA twin's amplifier window [kV] (stepped without a loop, a controller needs its limits)
LIM = (0.5, 3.5)


def steps(c, refs, ys=None, state=None):
    """The commands of ``c`` stepped over ``refs`` (measured ``ys``, default 0) from
    ``state`` (default: its initial state), and the final state."""
    s = c.initial_state() if state is None else state
    out = []
    for k, r in enumerate(refs):
        u, s = c.step(r, 0.0 if ys is None else ys[k], s)
        out.append(u)
    return out, s


def test_none_maps():
    c = make_controller("none", normalization=NZ, limits=LIM)
    r_n = np.array([0.1, 0.5, 0.9])
    u, _ = steps(c, 5.0 * r_n)
    np.testing.assert_allclose(u, 0.5 + 3.0 * r_n, atol=1e-15)
    c = make_controller("none", map="no_bias", normalization=NZ, limits=LIM)
    u, _ = steps(c, 5.0 * r_n)
    np.testing.assert_allclose(u, [0.5, 1.5, 2.7], atol=1e-15)  # 3 r_n kV, clipped at 0.5
    with pytest.raises(InputError, match="normalized, no_bias"):
        make_controller("none", map="bias")


def test_pi_matches_hand_computed_sequence():
    c = make_controller("pi", kp=0.4, ki=4.0, dt=1e-3, normalization=NZ, limits=LIM)
    # errors 0.1, 0.2, -0.05 (normalized), y = 0
    u, state = steps(c, [5.0 * e for e in (0.1, 0.2, -0.05)])
    # I = 0.0004, 0.0012; v = 0.0404, 0.0812 -> u = 0.5 + 3 v
    # third: I would be 0.001, v = -0.019 < 0 with e < 0: integral held at 0.0012, u clipped
    assert u[0] == pytest.approx(0.6212, abs=1e-14)
    assert u[1] == pytest.approx(0.7436, abs=1e-14)
    assert u[2] == 0.5
    assert state[0] == pytest.approx(0.0012, abs=1e-16)


def test_pi_anti_windup_conditional_integration():
    c = make_controller("pi", kp=0.4, ki=4.0, dt=1e-3, normalization=NZ, limits=LIM)
    # 10 s of a large positive error with the actuator saturated at 3.5 kV
    s = c.initial_state()
    for _ in range(10_000):
        u, s = c.step(5.0 * 3.0, 0.0, s)
        assert u == 3.5
    integral = s[0]
    # the integral stops once kp e + I exceeds v_max = 1 (a plain integrator would reach 120)
    assert integral <= 1.0 + 4.0 * 1e-3 * 3.0
    # as soon as the error turns negative the command leaves saturation
    u, _ = c.step(-5.0 * 0.05, 0.0, s)
    assert u < 3.5
    # unsaturated, it integrates normally: I(k) = I(k-1) + ki Ts e
    _, s = c.step(5.0 * 0.01, 0.0, c.initial_state())
    assert s[0] == pytest.approx(4.0 * 1e-3 * 0.01, abs=1e-18)


def test_feedforward_is_the_model_on_the_reference():
    c = make_controller("feedforward", model=TABLE_I, normalization=NZ, limits=LIM)
    t = np.arange(3000) * 1e-3
    r_n = 0.5 - 0.4 * np.cos(2 * np.pi * t)
    u = np.array(steps(c, 5.0 * r_n)[0])
    v, _ = TABLE_I.predict(r_n)
    np.testing.assert_allclose(u, np.clip(0.5 + 3.0 * v, 0.5, 3.5), atol=1e-13)


def test_feedforward_inverts_a_forward_model():
    # a forward MPIM (voltage -> displacement); the controller applies its exact inverse
    fwd = MPIM(thresholds=[0.0, 0.2, 0.5], weights=[0.6, 0.2, 0.1], poly=[0.05, 0.1, 0.0])
    c = make_controller("feedforward", model=fwd, normalization=NZ, limits=(0.5, 3.5))
    rng = np.random.default_rng(5)
    r_n = np.clip(0.4 + np.cumsum(rng.normal(0, 0.01, 2000)), 0.05, 0.8)
    u = np.array(steps(c, 5.0 * r_n)[0])
    v = (u - 0.5) / 3.0
    np.testing.assert_allclose(fwd.predict(v)[0], r_n, atol=1e-12)
    # the same through B's InverseModel wrapper (kind "inverse"): identical commands
    from hystctl.inverse import InverseModel

    c2 = make_controller("feedforward", model=InverseModel(of=fwd), normalization=NZ,
                         limits=LIM)
    u2 = np.array(steps(c2, 5.0 * r_n)[0])
    np.testing.assert_array_equal(u2, u)
    pim = PIModel(thresholds=[0.0, 0.1], weights=[1.0, -1.5])
    with pytest.raises(NotInvertibleError, match="operator 2"):
        make_controller("feedforward", model=pim)


def test_registry_and_errors():
    assert list(CONTROLLERS)[:4] == ["none", "feedforward", "pi", "combined"]
    with pytest.raises(InputError, match="none, feedforward, pi, combined, crpi_ff, crpi_split"):
        make_controller("pid")
    with pytest.raises(InputError, match="unknown parameter"):
        make_controller("pi", kd=1.0)
    with pytest.raises(InputError, match="model is required"):
        make_controller("combined")
    with pytest.raises(InputError, match="takes no model"):
        make_controller("pi", model=TABLE_I)
    with pytest.raises(InputError, match="limits"):
        make_controller("none", limits=(3.0, 1.0))
    with pytest.raises(InputError, match="no limits"):  # generic: no actuator's range built in
        make_controller("none", normalization=NZ).step(1.0, 0.0, np.zeros(2))
    c = make_controller("hystctl.controllers.pi:PIController", ki=2.0)
    assert c.kind == "pi" and c.to_dict()["ki"] == 2.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["none", "feedforward", "pi", "combined"]),
    kp=st.floats(0.0, 50.0),
    ki=st.floats(0.0, 500.0),
    lo=st.floats(0.5, 2.0),
    width=st.floats(0.01, 1.5),
    refs=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=50),
    ys=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=50),
)
def test_step_never_leaves_limits(kind, kp, ki, lo, width, refs, ys):
    params = {"limits": (lo, lo + width), "dt": 1e-3}
    if kind in ("pi", "combined"):
        params.update(kp=kp, ki=ki)
    model = TABLE_I if kind in ("feedforward", "combined") else None
    c = make_controller(kind, model=model, **params)
    s = c.initial_state()
    for r, y in zip(refs, ys * (len(refs) // len(ys) + 1), strict=False):
        u, s = c.step(r, y, s)
        assert lo <= u <= lo + width
