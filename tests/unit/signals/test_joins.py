"""The pre-roll's ramps (``hystctl.signals.joins``) against their analytic curves.

``join: slope`` against the continuous power law ``p(t) = rest + d ((t + T) / T)^(s T / d)``,
which starts at rest (``p(-T) = rest``, ``p'(-T) = 0``) and meets the reference in position and
slope (``p(0) = r(0)``, ``p'(0) = s``): the sampled ramp converges to it at first order in
``dt`` and its sampled joint is exact. ``join: value`` against the half-cosine. Bad values: one
message naming the field and what would be right, through the spec and the CLI.
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.engine.preroll import preroll_reference
from hystctl.errors import SpecError
from hystctl.plants import DEATwin
from hystctl.signals.joins import JoinError, join_exponent, ramp_to

REST, R0, SLOPE, T = 0.0, 10.0, 480.0, 0.1  # um, um, um/s, s: the piezo paper's Fig. 8


def _triangle(dt: float, n: int = 50) -> np.ndarray:
    return R0 + SLOPE * dt * np.arange(n)  # its rising ramp, z = 480 t + 10


def _analytic(t: np.ndarray) -> np.ndarray:
    """The continuous join: p(0) = R0, p'(0) = m d / T = SLOPE, p(-T) = REST, p'(-T) = 0."""
    d = R0 - REST
    return REST + d * ((t + T) / T) ** (SLOPE * T / d)


def test_the_slope_join_starts_at_rest_and_meets_the_reference_in_position_and_slope():
    dt = 1e-4
    r = _triangle(dt)
    pre = ramp_to(r, dt, ramp=T, hold=0.0, rest=REST, join="slope")
    assert pre.size == 1000 and pre[0] == REST
    # leaves rest at zero velocity: the first step is nothing against the slope's
    assert (pre[1] - pre[0]) / dt < 1e-9 * SLOPE
    # rises without a reversal, into the reference without one, and accelerates throughout
    joined = np.concatenate([pre, r])
    assert np.all(np.diff(joined) > 0) and np.all(np.diff(pre, 2) >= 0)
    # the sampled joint: the last step into r(0) is the reference's own first step
    assert (r[0] - pre[-1]) == pytest.approx(r[1] - r[0], rel=1e-9)
    # the analytic curve at the samples' times (t = (k - n) dt), to first order in dt: the
    # exponents differ by about m (m - 1) / (2 n), so the curves by at most about
    # (m - 1) / (2 e m) SLOPE dt (0.146 of a reference step at m = 4.8)
    t = (np.arange(pre.size) - pre.size) * dt
    gap = np.max(np.abs(pre - _analytic(t)))
    assert gap < 0.2 * SLOPE * dt


def test_the_slope_join_converges_to_the_analytic_curve_at_first_order():
    gaps = []
    for dt in (4e-4, 2e-4, 1e-4):
        pre = ramp_to(_triangle(dt), dt, ramp=T, hold=0.0, rest=REST, join="slope")
        t = (np.arange(pre.size) - pre.size) * dt
        gaps.append(np.max(np.abs(pre - _analytic(t))))
    ratios = np.array(gaps[:-1]) / np.array(gaps[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), gaps  # halving dt halves the gap


def test_the_shortest_slope_join_is_the_constant_acceleration_ramp():
    # from rest at zero velocity, the shortest ramp that arrives with slope s is T = 2 d / s
    # (constant acceleration, m = 2): one sample more joins with m just above 2, two fewer
    # cannot join and say so
    dt, d = 1e-4, R0 - REST
    n = int(np.ceil(2 * d / SLOPE / dt)) + 1
    r = _triangle(dt)
    pre = ramp_to(r, dt, ramp=n * dt, hold=0.0, rest=REST, join="slope")
    assert pre.size == n and np.all(np.diff(np.concatenate([pre, r])) > 0)
    m = join_exponent(REST, r[0], r[1] - r[0], n, dt)
    assert 2.0 <= m < 2.01
    with pytest.raises(JoinError, match=r"give ramp >= 0\.0416667 s") as exc:
        ramp_to(r, dt, ramp=(n - 2) * dt, hold=0.0, rest=REST, join="slope")
    assert exc.value.field == "ramp"


def test_the_value_join_is_the_half_cosine_and_starts_at_the_plants_rest():
    plant = DEATwin()
    r = np.array([1.2, 1.3])
    pre = preroll_reference(plant, r, 0.001, ramp=0.01, hold=0.005, rest=0.2, join="value")
    k = np.arange(10)
    np.testing.assert_allclose(pre[:10], 0.2 + 1.0 * 0.5 * (1 - np.cos(np.pi * k / 10)),
                               rtol=0, atol=1e-15)
    rest = float(plant.output(plant.initial_state(), np.zeros(max(plant.n_noise, 1)))[0])
    slope = preroll_reference(plant, np.array([1.2, 1.23]), 0.001, ramp=0.1, hold=0.0,
                              join="slope")
    assert slope[0] == rest and slope.size == 100


@pytest.mark.parametrize("r, kw, field, says", [
    ([10.0, 10.0], {}, "join", "first slope is 0"),
    ([10.0, 9.952], {}, "join", "without a reversal"),
    ([10.0, 10.048], {"ramp": 0.01}, "ramp", "give ramp >= 0.0416667 s"),
    ([10.0, 10.048], {"hold": 0.01}, "hold", "give hold: 0"),
    ([10.0, 10.048], {"ramp": 0.0}, "ramp", "ramp > 0"),
    ([10.0, 10.048], {"join": "speed"}, "join", "use one of value, slope"),
])
def test_a_join_that_cannot_be_made_names_its_field(r, kw, field, says):
    args = {"ramp": T, "hold": 0.0, "rest": REST, "join": "slope", **kw}
    with pytest.raises(JoinError, match=says) as exc:
        ramp_to(np.array(r), 1e-4, **args)
    assert exc.value.field == field
    with pytest.raises(SpecError, match=rf"^preroll\.{field}: "):
        preroll_reference(None, np.array(r), 1e-4, **args)


SPEC = """\
experiment: join
plant: {kind: dea_twin}
dt: 0.001
controller: {kind: pi, kp: 0.4, ki: 4.0}
preroll: {ramp: 0.5, hold: 0, join: slope}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0, phase: 0}
cycles: 1
"""


@pytest.mark.parametrize("old, new, field, says", [
    ("hold: 0, join", "hold: 0.1, join", "hold", "give hold: 0"),
    ("ramp: 0.5", "ramp: 0.1", "ramp", "too short"),
    ("phase: 0}", "phase: 3.141592653589793}", "join", "without a reversal"),
    ("join: slope", "join: speed", "join", "value"),
])
def test_a_bad_join_in_a_spec_is_one_message_with_file_line_and_field(tmp_path, old, new,
                                                                      field, says):
    from typer.testing import CliRunner

    from hystctl.cli import app
    from hystctl.spec.load import load_spec

    good = tmp_path / "good.yaml"
    good.write_text(SPEC)
    load_spec(good)  # 2.5 mm from rest at 12.6 mm/s: a 0.5 s ramp joins it (>= 0.4 s)
    bad = tmp_path / "bad.yaml"
    bad.write_text(SPEC.replace(old, new))
    with pytest.raises(SpecError, match=rf"bad\.yaml:5: preroll\.{field}: .*{says}"):
        load_spec(bad)
    res = CliRunner().invoke(app, ["validate", str(bad)])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert f"preroll.{field}" in res.output
