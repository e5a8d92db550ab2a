"""Bounded YAML: alias bombs, recursive aliases, duplicate keys, size and depth.

Every hostile file must be refused quickly, with ``file:line`` and exit code 2, and every
valid file must load to exactly what PyYAML's stock SafeLoader gives (the independent
reference for the fast loader's shortcuts).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
import yaml
from support.faults import deadline

from hystctl.errors import ModelFileError, SpecError
from hystctl.files.modelfile import load_model
from hystctl.files.yamlio import load_yaml


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 20 s per test."""
    with deadline(20):
        yield


def billion_laughs(levels: int = 9) -> str:
    """The classic bomb: 9 levels of 9 references, 9**9 (3.9e8) strings from ~700 bytes."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "kind: pi\n" + "\n".join(lines) + "\n"


def write(tmp_path: Path, text: str, name: str = "model.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_billion_laughs_model_file_refused_fast(tmp_path):
    p = write(tmp_path, billion_laughs())
    assert p.stat().st_size < 1000
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError) as info:
        load_model(p)
    assert time.perf_counter() - t0 < 1.0  # was: past 10 GiB of memory
    msg = str(info.value)
    assert msg.startswith(f"{p}:")
    assert "aliases expand" in msg and "billion laughs" in msg
    assert "HYSTCTL_MAX_YAML_ALIAS_NODES" in msg
    assert info.value.exit_code == 2


def test_billion_laughs_spec_refused_by_validate(tmp_path):
    from typer.testing import CliRunner

    from hystctl.cli import app

    spec = write(tmp_path, billion_laughs().replace("kind: pi", "experiment: bomb"), "s.yaml")
    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["validate", str(spec)])
    assert time.perf_counter() - t0 < 5.0  # was: 2.4 GB by 20 s
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert "s.yaml:" in res.output and "aliases expand" in res.output


def test_small_alias_use_is_fine():
    text = "base: &b {dt: 0.001, seed: 3}\nrun:\n  <<: *b\n  seed: 4\nalso: *b\n"
    doc = load_yaml(text, error=SpecError)
    assert doc.data == yaml.safe_load(text)
    assert doc.data["run"] == {"dt": 0.001, "seed": 4}


@pytest.mark.parametrize(
    ("text", "line", "anchor_line"),
    [
        ("kind: pi\nweights: &w [1, *w]\n", 2, 2),
        ("kind: pi\nfit: &f\n  nested:\n    back: *f\n", 4, 2),
    ],
)
def test_recursive_alias_is_a_message_not_a_recursion_error(tmp_path, text, line, anchor_line):
    p = write(tmp_path, text)
    with pytest.raises(ModelFileError) as info:
        load_model(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}:{line}: recursive YAML alias")
    assert f"anchored at line {anchor_line}" in msg


def test_duplicate_key_in_model_file_names_both_lines(tmp_path):
    # the case: the second weights were used, silently
    text = ("kind: pi\nthresholds: [0.0, 0.5]\nweights: [1.0, 0.5]\nbias: 0.0\n"
            "weights: [9.0, 9.0]\n")
    p = write(tmp_path, text)
    with pytest.raises(ModelFileError) as info:
        load_model(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}:5: duplicate key 'weights' (first at line 3)")
    assert info.value.exit_code == 2


@pytest.mark.parametrize(
    ("text", "line", "first"),
    [
        ("a:\n  b: 1\n  c: 2\n  b: 3\n", 4, 2),         # nested block mapping
        ("a: {x: 1, y: 2, x: 3}\n", 1, 1),              # flow mapping
        ("- {k: 1}\n- k: 1\n  j: 2\n  k: 3\n", 4, 2),    # inside a list item
        ("1: a\n1.0: b\n", 2, 1),                        # one key of the constructed dict
        ("<<: {a: 1}\n<<: {b: 2}\n", 2, 1),             # two merge keys
    ],
)
def test_duplicate_keys_everywhere(text, line, first):
    with pytest.raises(SpecError, match=rf"^spec\.yaml:{line}: duplicate key .*first at line "
                                        rf"{first}\)"):
        load_yaml(text, source="spec.yaml", error=SpecError)


def test_file_beyond_size_limit_refused_before_parsing(tmp_path, monkeypatch):
    p = write(tmp_path, "kind: pi\nweights: [" + ", ".join(["1.0"] * 2000) + "]\n")
    monkeypatch.setenv("HYSTCTL_MAX_YAML_MB", "0.001")
    with pytest.raises(ModelFileError) as info:
        load_model(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: {p.stat().st_size:,} bytes is beyond the 0.001 MB limit")
    assert "refused before parsing" in msg and "HYSTCTL_MAX_YAML_MB" in msg
    monkeypatch.setenv("HYSTCTL_MAX_YAML_MB", "1")
    with pytest.raises(ModelFileError, match="thresholds"):  # parsed now: a real model error
        load_model(p)


def test_endless_input_is_read_only_up_to_the_limit():
    # /dev/zero has no size: the reader stops one byte past the limit instead of forever
    with pytest.raises(SpecError, match=r"^/dev/zero: more than that is beyond"):
        load_yaml(Path("/dev/zero"), error=SpecError, max_bytes=1000)


def test_bad_limit_in_environment(monkeypatch):
    monkeypatch.setenv("HYSTCTL_MAX_YAML_MB", "lots")
    with pytest.raises(SpecError, match=r"HYSTCTL_MAX_YAML_MB='lots': expected a positive"):
        load_yaml("a: 1\n", error=SpecError)


def test_deep_nesting_refused():
    text = "a: " + "[" * 150 + "]" * 150 + "\n"
    with pytest.raises(SpecError, match=r"^s\.yaml:1: YAML nesting is deeper than 100"):
        load_yaml(text, source="s.yaml", error=SpecError)
    load_yaml("a: " + "[" * 50 + "]" * 50 + "\n", error=SpecError)


def test_not_utf8_is_a_message(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_bytes(b"kind: pi\nnotes: caf\xe9\n")
    with pytest.raises(ModelFileError, match=r"m\.yaml:2: cannot read: not UTF-8"):
        load_model(p)


SCALARS = ["1", "1.5", "-1.5e+3", "1e3", "1.0e3", ".inf", "-.Inf", ".NaN", "1_000.5",
           "190:20:30.15", "0x1F", "0o17", "yes", "No", "~", "null", "''", "'1.5'",
           "2001-12-14", "1__0.5", "+1.5", "1.", "-0", "0.", "1e", "3.14e-2", "TRUE", "12:30"]


def test_fast_loader_gives_what_pyyaml_gives():
    """Every value equals (and has the type of) PyYAML's pure SafeLoader's reading."""
    text = "".join(f"k{i}: {v}\n" for i, v in enumerate(SCALARS))
    text += "seq: [" + ", ".join(SCALARS[:10]) + "]\n"
    want = yaml.load(text, Loader=yaml.SafeLoader)  # noqa: S506 - the reference
    got = load_yaml(text, error=SpecError).data
    assert list(got) == list(want)
    for key in want:
        a, b = want[key], got[key]
        for x, y in zip(a if isinstance(a, list) else [a], b if isinstance(b, list) else [b],
                        strict=True):
            assert type(x) is type(y), (key, x, y)
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), key


def test_large_valid_model_refused_then_loaded_with_the_limit_raised(tmp_path, monkeypatch):
    """A 1 MB model (25 000 operators) is beyond the default operator limit (10 000): refused
    by default, loaded exactly once the user raises the limit. Its load time (before: the
    pure-Python parser ran twice, a 50 MB file took 53 s) is measured by
    ``benchmarks/bench_yaml.py`` against the pure-Python parser, not asserted here."""
    import numpy as np

    n = 25_000
    th = np.linspace(0.0, 1.0, n)
    w = np.full(n, 1.0 / n)
    text = (f"kind: pi\nthresholds: [{', '.join(repr(x) for x in th.tolist())}]\n"
            f"weights: [{', '.join(repr(x) for x in w.tolist())}]\n")
    p = write(tmp_path, text)
    assert p.stat().st_size > 5e5
    monkeypatch.delenv("HYSTCTL_MAX_OPERATORS", raising=False)
    with pytest.raises(ModelFileError, match=r"model.yaml:2: thresholds: 25,000 operators are "
                       r"beyond the limit of 10,000.*HYSTCTL_MAX_OPERATORS=25000"):
        load_model(p)
    monkeypatch.setenv("HYSTCTL_MAX_OPERATORS", "25000")
    m = load_model(p)
    np.testing.assert_array_equal(m.thresholds, th)
