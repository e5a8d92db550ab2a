"""A controller kind's spec schema is derived from its dataclass's ``param()`` fields.

The constructor and the spec cannot disagree: same names, same defaults, same required keys;
and a value outside a parameter's bounds, or a key that is no parameter, is refused.
"""

from __future__ import annotations

import dataclasses
import importlib
import pickle

import annotated_types as at
import pytest
from pydantic import ValidationError

from hystctl.controllers import CONTROLLERS
from hystctl.controllers.params import param, spec_model

KINDS = [k for k in CONTROLLERS if getattr(CONTROLLERS.cls(k), "Spec", None) is not None]
#: values for the keys a spec must give
REQUIRED = {"base": {"kind": "pi"}}


def _param_fields(cls) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls) if "spec" in f.metadata}


def _minimal(kind: str, spec) -> dict:
    return {"kind": kind, **{n: REQUIRED[n] for n, f in spec.model_fields.items()
                             if f.is_required() and n != "kind"}}


def test_every_built_in_kind_has_a_derived_spec():
    assert {"none", "feedforward", "pi", "combined", "crpi_ff", "crpi_split", "ilc",
            "hammerstein_ff"} <= set(KINDS)
    for kind in KINDS:
        spec = CONTROLLERS.cls(kind).Spec
        assert spec.model_config.get("extra") == "forbid", kind
        # importable by name: a run's spec pickles to a worker process by reference
        assert getattr(importlib.import_module(spec.__module__), spec.__name__) is spec, kind


@pytest.mark.parametrize("kind", KINDS)
def test_spec_fields_are_the_dataclass_params(kind):
    cls = CONTROLLERS.cls(kind)
    spec = cls.Spec
    params = _param_fields(cls)
    assert set(spec.model_fields) - {"kind", "name"} == set(params)
    for name, f in params.items():
        sf = spec.model_fields[name]
        if f.metadata["spec"]["required"]:
            assert sf.is_required(), (kind, name)
        else:
            assert not sf.is_required(), (kind, name)
            assert sf.default == f.default, (kind, name)
            assert type(sf.default) is type(f.default), (kind, name)
    # the defaults the spec fills in are the constructor's
    dumped = spec.model_validate(_minimal(kind, spec)).model_dump()
    for name, f in params.items():
        if not f.metadata["spec"]["required"]:
            assert dumped[name] == f.default, (kind, name)
    made = pickle.loads(pickle.dumps(spec.model_validate(_minimal(kind, spec))))
    assert made.model_dump() == dumped


def _beyond(bound) -> float | None:
    """A value just outside a pydantic bound."""
    if isinstance(bound, at.Ge):
        return bound.ge - 1
    if isinstance(bound, at.Gt):
        return bound.gt
    if isinstance(bound, at.Le):
        return bound.le + 1
    if isinstance(bound, at.Lt):
        return bound.lt
    return None


@pytest.mark.parametrize("kind", KINDS)
def test_spec_refuses_out_of_range_values_and_unknown_keys(kind):
    spec = CONTROLLERS.cls(kind).Spec
    ok = _minimal(kind, spec)
    spec.model_validate(ok)
    for name, f in spec.model_fields.items():
        for bound in f.metadata:
            bad = _beyond(bound)
            if bad is None:
                continue
            with pytest.raises(ValidationError) as exc:
                spec.model_validate({**ok, name: bad})
            assert exc.value.errors()[0]["loc"] == (name,), (kind, name)
    with pytest.raises(ValidationError) as exc:
        spec.model_validate({**ok, "bogus": 1})
    assert exc.value.errors()[0]["type"] == "extra_forbidden"


def test_bad_values_of_the_dea_and_ilc_kinds():
    pi = CONTROLLERS.cls("pi").Spec
    with pytest.raises(ValidationError, match="greater than or equal to 0"):
        pi.model_validate({"kind": "pi", "kp": -0.1})
    with pytest.raises(ValidationError, match="Input should be 'normalized' or 'no_bias'"):
        CONTROLLERS.cls("none").Spec.model_validate({"kind": "none", "map": "bias"})
    ilc = CONTROLLERS.cls("ilc").Spec
    with pytest.raises(ValidationError, match="greater than or equal to 2"):
        ilc.model_validate({"kind": "ilc", "base": {"kind": "pi"}, "periods": 1})
    with pytest.raises(ValidationError, match="base"):  # the base is checked as its own kind
        ilc.model_validate({"kind": "ilc", "base": {"kind": "pi", "kd": 1.0}})
    with pytest.raises(ValidationError, match="missing"):
        ilc.model_validate({"kind": "ilc"})
    with pytest.raises(ValidationError, match="less than 1"):
        CONTROLLERS.cls("crpi_split").Spec.model_validate({"kind": "crpi_split",
                                                           "load_share": 1.0})
    # hammerstein_ff takes the learning gain and cut-off, not the rest of the ILC's settings
    hff = CONTROLLERS.cls("hammerstein_ff").Spec
    hff.model_validate({"kind": "hammerstein_ff", "iterations": 3, "gain": 0.3, "q_hz": 5.0})
    with pytest.raises(ValidationError, match="periods"):
        hff.model_validate({"kind": "hammerstein_ff", "periods": 4})


@dataclasses.dataclass
class _Toy:
    """A toy kind."""

    kind = "toy"
    spec_base = CONTROLLERS.cls("pi").spec_base
    gain: float = param(1.5, gt=0, description="a gain")
    mode: str = param(description="required")
    fixed: int = 3


def test_spec_model_of_a_class():
    S = spec_model(_Toy, "_ToySpec")
    assert set(S.model_fields) == {"kind", "name", "gain", "mode"}
    assert S.model_fields["gain"].description == "a gain"
    assert S.model_fields["mode"].is_required()
    assert _Toy(mode="x").mode == "x" and _Toy().mode is None  # the constructor's default
    assert S.__doc__.startswith("Spec of ``controller: {kind: toy}``: A toy kind.")
    with pytest.raises(ValidationError):
        S.model_validate({"kind": "toy", "mode": "a", "gain": 0.0})
