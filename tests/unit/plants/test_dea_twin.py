"""DEA twin: hysteresis = exact MPIM inverse, exact ZOH creep and mode, seeded noise, limits."""

import numpy as np
import pytest
from scipy.optimize import brentq

from hystctl.errors import InputError
from hystctl.models import MPIM, TABLE_I
from hystctl.noise import NOISE_BLOCK
from hystctl.plants import PLANTS, DEATwin, make_plant, sensor_noise

DT = 1e-3


def _h0(vn):
    """Displacement reached from rest by a monotone rise to ``vn`` (independent solve).

    From the zero state a rising input gives F_r(h) = max(h - r, 0) (DEA eq. 3).
    """

    def f(h):
        ops = np.maximum(h - TABLE_I.thresholds, 0.0)
        g1, g2, g3 = TABLE_I.poly
        return g1 * h**3 + g2 * h + g3 + TABLE_I.weights @ ops - vn

    return brentq(f, 0.0, 1.3, xtol=1e-15)


def test_hysteresis_composed_with_mpim_is_identity():
    twin = DEATwin(model=TABLE_I, creep_fraction=0.0, mode_hz=None, noise_std=0.0)
    rng = np.random.default_rng(1)
    # a random walk of reversals inside 0.5..3.5 kV exercises every operator's memory
    u = np.clip(2.0 + np.cumsum(rng.normal(0, 0.05, 4000)), 0.5, 3.5)
    y, _ = twin.respond(u, DT)
    y_n = y / twin.y_range
    assert y_n[0] == 0.0
    # without mode the output is the hysteresis delayed by one sample: MPIM(y_n[k+1]) = V_n[k]
    v_back, _ = TABLE_I.predict(y_n[1:], state="zero")
    np.testing.assert_allclose(v_back, (u[:-1] - 0.5) / 3.0, rtol=0, atol=1e-12)


def test_mode_matches_analytic_second_order_step():
    f_n, zeta = 4.0, 0.13
    twin = DEATwin(model=TABLE_I, creep_fraction=0.0, mode_hz=f_n, mode_zeta=zeta, noise_std=0.0)
    u0 = 2.6
    y, _ = twin.respond(np.full(3000, u0), DT)
    h0 = _h0((u0 - 0.5) / 3.0)
    w = 2 * np.pi * f_n
    wd = w * np.sqrt(1 - zeta**2)
    t = np.arange(3000) * DT
    envelope = np.exp(-zeta * w * t)
    p = h0 * (1 - envelope * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)))
    np.testing.assert_allclose(y / twin.y_range, p, rtol=0, atol=1e-12)


def test_creep_matches_analytic_first_order_step():
    kappa, tau = 0.06, 0.5
    twin = DEATwin(model=TABLE_I, creep_fraction=kappa, creep_tau=tau, mode_hz=None,
                   noise_std=0.0)
    u0 = 1.7
    y, _ = twin.respond(np.full(4000, u0), DT)
    h0 = _h0((u0 - 0.5) / 3.0)
    t = np.arange(4000) * DT
    expected = h0 * (1 - kappa * np.exp(-t / tau))
    assert y[0] == 0.0  # measured before the step acts
    np.testing.assert_allclose(y[1:] / twin.y_range, expected[1:], rtol=0, atol=1e-12)


def test_mode_and_creep_have_unit_dc_gain():
    ad, bd, c = DEATwin().matrices(DT)
    x_ss = np.linalg.solve(np.eye(3) - ad, bd)
    assert c @ x_ss == pytest.approx(1.0, abs=1e-10)


def test_noise_is_seeded_scaled_and_chunk_independent():
    twin = DEATwin(noise_std=0.0016)
    quiet = DEATwin(noise_std=0.0)
    u = np.full(NOISE_BLOCK + 5000, 2.0)
    y, _ = twin.respond(u, DT, seed=7)
    y0, _ = quiet.respond(u, DT, seed=7)
    n = (y - y0) / (twin.y_range * 0.0016)
    # independent reference: the block construction written out here
    b0 = np.random.default_rng([7, 0]).standard_normal(NOISE_BLOCK)
    b1 = np.random.default_rng([7, 1]).standard_normal(NOISE_BLOCK)
    np.testing.assert_allclose(n, np.concatenate([b0, b1])[: u.size], atol=1e-9)
    # chunked responses, continuing the state and the sample index, equal one call exactly
    k = NOISE_BLOCK - 17
    ya, s = twin.respond(u[:k], DT, seed=7)
    yb, _ = twin.respond(u[k:], DT, seed=7, state=s, start=k)
    np.testing.assert_array_equal(np.concatenate([ya, yb]), y)
    assert not np.array_equal(sensor_noise(8, 0, 10), sensor_noise(7, 0, 10))


def test_saturation_to_limits():
    twin = DEATwin()
    rng = np.random.default_rng(3)
    u = rng.uniform(-1.0, 6.0, 3000)
    ya, _ = twin.respond(u, DT, seed=1)
    yb, _ = twin.respond(np.clip(u, 0.5, 3.5), DT, seed=1)
    np.testing.assert_array_equal(ya, yb)
    assert twin.limits == (0.5, 3.5)
    assert twin.control_signal(3.5) == pytest.approx(1.75)  # 3.5 kV / 2000


def test_registry_and_bad_parameters():
    assert PLANTS.cls("dea_twin") is DEATwin
    assert make_plant("dea_twin", mode_hz=None).mode_hz is None
    with pytest.raises(InputError, match="dea_twin"):
        make_plant("piezo_rig")
    with pytest.raises(InputError, match="creep_fraction"):
        DEATwin(creep_fraction=1.5)
    with pytest.raises(InputError, match="u_min < u_max"):
        DEATwin(u_min=3.0, u_max=1.0)
    bad = MPIM(thresholds=[0.0, 0.5], weights=[-3.0, 0.0], poly=[0.0, 1.0, 0.0])
    with pytest.raises(InputError, match="not increasing"):
        DEATwin(model=bad)
    d = DEATwin().to_dict()
    assert d["kind"] == "dea_twin" and d["mode_hz"] == 5.0 and d["model"]["kind"] == "mpim"


def test_a_model_that_cannot_reach_u_max_holds_its_largest_displacement():
    """Table I's weights 5 % larger (as a Monte-Carlo study draws them): the MPIM's largest
    output on its rising branch is below V_n = 1, so at 3.5 kV the twin's exact inverse has no
    solution; the displacement stays at the fold (it used to double away to ~1e61 mm)."""
    model = MPIM(thresholds=TABLE_I.thresholds, weights=TABLE_I.weights * 1.05,
                 poly=TABLE_I.poly, direction="inverse")
    twin = DEATwin(model=model, creep_fraction=0.0, mode_hz=None, noise_std=0.0)
    h = np.linspace(0.0, 1.5, 150001)
    g1, g2, g3 = model.poly
    top = model.weights @ np.maximum(h[None, :] - model.thresholds[:, None], 0.0) \
        + g3 + h * (g2 + g1 * h * h)
    assert top.max() < 1.0
    u = np.concatenate([np.linspace(0.5, 3.5, 1000), np.full(3000, 3.5),
                        np.linspace(3.5, 2.0, 500)])
    y, _ = twin.respond(u, DT)
    y_n = y / twin.y_range
    assert np.all(np.isfinite(y_n)) and y_n.max() < 1.2
    np.testing.assert_allclose(y_n[1000:4000], h[np.argmax(top)], rtol=0, atol=2e-5)
    # and back on the branch: MPIM(h) = V_n again once the command is within reach
    assert y_n[-1] < y_n[3999]


def test_identified_twin_gives_back_table_i():
    """Table I is what the paper *identified*: identifying the default twin by the report's
    procedure (experiments/dea/identify.yaml: staircases, stable region, fit) must return the
    paper's published Table I within 0.01 in every identifiable parameter (a1 and g2 only as
    their sum). The reference is the paper's table (hystctl.report.dea.paper), typed apart."""
    from pathlib import Path

    from hystctl.engine.track import identify_model
    from hystctl.report.dea import paper
    from hystctl.spec.load import load_spec

    spec = Path(__file__).resolve().parents[3] / "experiments" / "dea" / "identify.yaml"
    m = identify_model(load_spec(spec), plant=DEATwin()).model_
    a, g = paper.TABLE_I["a"], paper.TABLE_I["g"]
    np.testing.assert_allclose(m.weights[1:], a[1:], rtol=0, atol=0.01)
    np.testing.assert_allclose([m.poly[0], m.poly[1] + m.weights[0], m.poly[2]],
                               [g[0], g[1] + a[0], g[2]], rtol=0, atol=0.01)
    # and the twin's own internal MPIM is not Table I: the creep and the mode are compensated
    assert np.max(np.abs(DEATwin().model.weights - TABLE_I.weights)) > 0.02
