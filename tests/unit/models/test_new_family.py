"""A model family added in three files, none of them in the package.

The family is an *asymmetric-play* PI model, which hystctl does not have: plays whose rising
and falling thresholds differ (``p = max(u - a_i, min(u + d_i, p_prev))``), plus a linear
input term and an offset::

    y(k) = c u(k) + b + sum_i w_i p_i(k)

Its three files are written to ``tmp_path``: the model class with its compiled step and
solve (``asym_model.py``), its fitter (``asym_fit.py``) and the one registry line
(``asym_register.py``, imported at test time). The test then uses the family everywhere a
family is used -- fit, model file, the ``hysteresis_twin`` physics, the exact inverse, the
feedforward of the compiled loop -- and checks each against an independent reference: the
planted parameters, the model file read back, the twin's one-sample delay, ``forward ∘
inverse`` and ``inverse ∘ forward`` (identity on the model's range).
"""

from __future__ import annotations

import importlib
import sys
import textwrap

import numpy as np
import pytest

MODEL_FILE = '''
"""Asymmetric-play PI: y = c u + b + sum_i w_i p_i, p_i = max(u - a_i, min(u + d_i, p_i))."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from hystctl.models.base import HysteresisModel
from hystctl.models.compiled import CompiledModel

_EPS = 2.220446049250313e-16


@njit(inline="always", cache=True)
def asym_step(u, s, p):
    # p = (a, d, w, c, b); advances the play states s in place
    y = p[3] * u + p[4]
    for i in range(p[0].shape[0]):
        v = max(u - p[0][i], min(u + p[1][i], s[i]))
        s[i] = v
        y += p[2][i] * v
    return y


@njit(inline="always", cache=True)
def _value(u, s, p):
    y = p[3] * u + p[4]
    for i in range(p[0].shape[0]):
        y += p[2][i] * max(u - p[0][i], min(u + p[1][i], s[i]))
    return y


@njit(inline="always", cache=True)
def asym_solve(z, s, p):
    # increasing in u (c > 0, w >= 0): bracket from 0, then bisect to a few ulps
    lo = 0.0
    hi = 0.0
    width = 1.0
    if _value(0.0, s, p) < z:
        for _ in range(200):
            hi = lo + width
            if _value(hi, s, p) >= z:
                break
            lo = hi
            width *= 2.0
        else:
            return np.nan
    else:
        for _ in range(200):
            lo = hi - width
            if _value(lo, s, p) <= z:
                break
            hi = lo
            width *= 2.0
        else:
            return np.nan
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if hi - lo <= 4.0 * _EPS * max(1.0, abs(mid)):
            break
        if _value(mid, s, p) < z:
            lo = mid
        else:
            hi = mid
    x = 0.5 * (lo + hi)
    asym_step(x, s, p)
    return x


@dataclass
class AsymPlayModel(HysteresisModel):
    kind: ClassVar[str] = "asym_play"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical",)
    play_operators: ClassVar[bool] = True

    down: np.ndarray = field(default_factory=lambda: np.zeros(1))
    slope: float = 1.0
    bias: float = 0.0
    input_range: tuple[float, float] | None = None

    def _check(self):
        self.down = np.atleast_1d(np.asarray(self.down, dtype=float))

    def compiled(self):
        return CompiledModel(asym_step, asym_solve, (
            np.ascontiguousarray(self.thresholds), np.ascontiguousarray(self.down),
            np.ascontiguousarray(self.weights), float(self.slope), float(self.bias)))

    def check_inverse(self, input_range=None):
        from hystctl.errors import NotInvertibleError

        if not (self.slope > 0 and np.all(self.weights >= 0)):
            raise NotInvertibleError("asym_play: needs slope > 0 and weights >= 0")
'''

FIT_FILE = '''
"""Least squares for the asymmetric-play PI at fixed thresholds."""

import time

import numpy as np

from asym_model import AsymPlayModel
from hystctl.identify.result import FitResult, errors


def fit(u, y, *, thresholds=None, input=None, output=None, direction=None, down=None):
    t0 = time.perf_counter()
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    a = np.asarray(thresholds, dtype=float)
    d = np.asarray(down, dtype=float)
    cols = [AsymPlayModel(thresholds=[a[i]], down=[d[i]], weights=[1.0], slope=0.0)(u)
            for i in range(a.size)]
    A = np.column_stack([*cols, u, np.ones_like(u)])
    x, *_ = np.linalg.lstsq(A, y, rcond=None)
    model = AsymPlayModel(thresholds=a, down=d, weights=x[:a.size], slope=x[a.size],
                          bias=x[a.size + 1], input_range=(float(u.min()), float(u.max())))
    return FitResult(model, "lsq", **errors(y, model(u)), cond=float(np.linalg.cond(A)),
                     seconds=time.perf_counter() - t0, n_samples=u.size)
'''

REGISTER_FILE = '''
from hystctl.models.catalog import MODELS

MODELS.add("asym_play", "asym_model:AsymPlayModel", "asymmetric-play PI (a test's family)",
           fit="asym_fit:fit")
'''

DT = 1e-3
PLANTED = dict(thresholds=[0.2, 0.6, 1.5, 3.0], down=[0.1, 1.2, 0.4, 2.0],
               weights=[0.3, 0.25, 0.2, 0.1], slope=0.5, bias=0.4)
# (no play with both thresholds 0: it would be the input itself, merged with the slope)


@pytest.fixture
def family(tmp_path, monkeypatch):
    """The three files, importable from ``tmp_path``, the kind registered for the test."""
    from hystctl.models.catalog import MODELS

    for name, text in (("asym_model", MODEL_FILE), ("asym_fit", FIT_FILE),
                       ("asym_register", REGISTER_FILE)):
        (tmp_path / f"{name}.py").write_text(textwrap.dedent(text).lstrip())
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        importlib.import_module("asym_register")
        yield importlib.import_module("asym_model").AsymPlayModel
    finally:
        MODELS.remove("asym_play")
        for name in ("asym_model", "asym_fit", "asym_register"):
            sys.modules.pop(name, None)


def _excitation(n=6000, seed=0):
    # a decaying sine with a random walk on it: minor loops in both directions, in [0, 10]
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    u = 5.0 + 4.5 * np.exp(-t / 3.0) * np.sin(2 * np.pi * 1.7 * t)
    return np.clip(u + np.cumsum(rng.normal(0, 0.02, n)) * 0.1, 0.0, 10.0)


def test_a_family_in_three_files_fits_saves_runs_and_inverts(family, tmp_path):
    from hystctl.controllers.feedforward import Feedforward
    from hystctl.files.modelfile import load_model, save_model
    from hystctl.identify import fit
    from hystctl.inverse import InverseModel, check_invertible, invert
    from hystctl.loop import simulate, simulate_reference
    from hystctl.plants import HysteresisTwin

    planted = family(**PLANTED, input_range=(0.0, 10.0))
    u = _excitation()
    y = planted(u)

    # fit: the planted parameters back, through hystctl's own fit() and the registry
    res = fit("asym_play", u, y, thresholds=PLANTED["thresholds"],
              options={"down": PLANTED["down"]})
    m = res.model_
    assert type(m) is family
    np.testing.assert_allclose(m.weights, PLANTED["weights"], atol=1e-9)
    assert m.slope == pytest.approx(PLANTED["slope"], abs=1e-9)
    assert m.bias == pytest.approx(PLANTED["bias"], abs=1e-9)
    assert res.rms_pct < 1e-8

    # model file: the schema is derived from the dataclass; read back, the same model
    path = tmp_path / "asym.yaml"
    save_model(m, path)
    back = load_model(path)
    assert type(back) is family and back.to_dict() == m.to_dict()
    assert "down" in path.read_text() and "slope" in path.read_text()
    np.testing.assert_array_equal(back(u), m(u))

    # the default predict is the compiled step over the samples: the same as one step at a
    # time in Python (the maps called sample by sample)
    cm = planted.compiled()
    s = cm.state(planted.initial_state())
    one = np.array([cm.step(float(x), s, cm.params) for x in u[:500]])
    np.testing.assert_array_equal(one, y[:500])

    # the exact inverse: forward(inverse(z)) = z and inverse(forward(u)) = u on the range
    check_invertible(planted)
    inv = invert(planted)
    assert isinstance(inv, InverseModel)
    u_back = inv(y)
    np.testing.assert_allclose(u_back, u, atol=1e-9)
    np.testing.assert_allclose(planted(u_back), y, atol=1e-12)

    # the hysteresis twin's physics and the feedforward of the compiled loop: DIHC from the
    # exact inverse tracks the reference up to the twin's one-sample delay (no noise)
    twin = HysteresisTwin(model=planted, u_min=0.0, u_max=10.0)
    n = 2000
    t = np.arange(n) * DT
    r = planted(np.array([2.0]))[0] + 0.6 * (planted(np.array([8.0]))[0] - 2.0) * (
        0.5 - 0.5 * np.cos(2 * np.pi * 1.3 * t))
    ff = Feedforward(model=planted, dt=DT, limits=(0.0, 10.0))
    res_c, _ = simulate(twin, ff, r, DT)
    res_p, _ = simulate_reference(twin, ff, r, DT)
    assert res_c.path == "compiled" and res_p.path.startswith("python")
    np.testing.assert_allclose(res_c.y[1:], r[:-1], atol=1e-9)
    np.testing.assert_allclose(res_c.y, res_p.y, atol=1e-12)
    np.testing.assert_allclose(res_c.u, res_p.u, atol=1e-12)


def test_the_registry_line_is_the_only_wiring(family):
    from hystctl.files.modelfile import model_from_dict
    from hystctl.models.catalog import MODELS

    assert "asym_play" in MODELS.kinds("fit")
    assert MODELS.fitter_target("asym_play") == "asym_fit:fit"
    # an unknown key is refused as for every kind (the derived schema forbids extras)
    from hystctl.errors import ModelFileError

    with pytest.raises(ModelFileError, match="colour"):
        model_from_dict({"kind": "asym_play", "thresholds": [0.0], "weights": [1.0],
                         "colour": "red"})
