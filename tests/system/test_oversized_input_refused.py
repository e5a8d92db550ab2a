"""Oversized input is refused before it costs: a file or a spec that would take unbounded
memory or time is refused, with one message naming the limit (``HYSTCTL_MAX_*``), in seconds
and before anything is allocated.

YAML alias bombs, recursive aliases and duplicate keys, model files beyond their size limit,
models with too many operators, and specs whose runs, sweeps or identification would be too
long are each given to the commands that read them; each is refused within a few seconds,
exit 2, nothing written. Every test has a deadline.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from support.faults import IDENT, SLOW, deadline, leftovers, refused_fast, write


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 60 s per test."""
    with deadline(60):
        yield


def billion_laughs(first_line: str) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]")
    return first_line + "\n" + "\n".join(lines) + "\n"


def test_yaml_bombs_and_huge_files_refused_before_they_cost(tmp_path):
    """An alias bomb in a model file passed 10 GiB, in a spec 2.4 GB by 20 s; a 50 MB model
    took 53 s; a recursive alias was a traceback (5); a duplicate key silently kept the last
    value (6)."""
    bomb = write(tmp_path / "bomb.yaml", billion_laughs("kind: pi"))
    refused_fast(["invert", bomb, "--out", tmp_path / "inv.yaml"],
                 [f"{bomb}:", "aliases expand", "HYSTCTL_MAX_YAML_ALIAS_NODES"])
    spec_bomb = write(tmp_path / "spec_bomb.yaml", billion_laughs("experiment: bomb"))
    for cmd in (["validate", spec_bomb], ["track", spec_bomb, "--out", tmp_path / "o"]):
        refused_fast(cmd, ["spec_bomb.yaml:", "aliases expand"])
    assert not (tmp_path / "o").exists()
    loop = write(tmp_path / "loop.yaml", "kind: pi\nthresholds: &t [0, *t]\n")
    refused_fast(["invert", loop, "--out", tmp_path / "inv.yaml"], ["loop.yaml:2:", "alias"])
    dup = write(tmp_path / "dup.yaml", "kind: pi\nthresholds: [0, 0.5]\nweights: [1, 1]\n"
                "weights: [2, 2]\n")
    refused_fast(["invert", dup, "--out", tmp_path / "inv.yaml"],
                 ["dup.yaml:4:", "weights", "line 3"])
    huge = tmp_path / "huge.yaml"
    with huge.open("wb") as fh:  # 11 MB on paper, no disk used: refused by its size alone
        fh.truncate(11_000_000)
    refused_fast(["invert", huge, "--out", tmp_path / "inv.yaml"],
                 ["huge.yaml:", "beyond the 10 MB limit", "HYSTCTL_MAX_YAML_MB"], 1.0)
    assert not (tmp_path / "inv.yaml").exists() and leftovers(tmp_path) == []


def test_models_with_too_many_operators_refused(tmp_path):
    """A model with 2 M operators took over 60 s and 1.7 GB: refused from its lists' lengths
    before the model is built (the YAML itself is bounded by its size limit)."""
    n = 50_000
    text = f"kind: pi\nthresholds: [{', '.join(['0'] * n)}]\nweights: [{', '.join(['1'] * n)}]\n"
    many = write(tmp_path / "many.yaml", text)
    refused_fast(["invert", many, "--out", tmp_path / "inv.yaml"],
                 ["many.yaml:2: thresholds: 50,000 operators are beyond the limit of 10,000",
                  "HYSTCTL_MAX_OPERATORS=50000"])
    inline = SLOW.replace("  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]",
                          f"  thresholds: [{', '.join(['0'] * 20_000)}]")
    spec = write(tmp_path / "inline.yaml", inline)
    refused_fast(["validate", spec], ["inline.yaml:", "20,000 operators are beyond"])
    fit = write(tmp_path / "fit.yaml", IDENT.replace(
        "thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]", "n_operators: 2000000"))
    for cmd in (["validate", fit], ["identify", fit, "--out", tmp_path / "id"]):
        refused_fast(cmd, ["fit.yaml:8: model.fit.n_operators: 2,000,000 operators are beyond"])
    assert not (tmp_path / "id").exists()


HUGE = [
    ("cycles: 12", "duration: 1e6", "duration: a run of 1,000,000,000 samples"),
    ("dt: 0.001", "dt: 1.0e-9", "cycles: a run of 12,000,000,000 samples"),
    ("cycles: 12", "duration: 1e9", "duration: a run of 1,000,000,000,000 samples"),
    ("frequency: 1.0", "frequency: 1.0e-300", "cycles: a run of 1.2e+304 samples"),
    ("sweep:", "sweep:\n  reference.frequency: [" + ", ".join(["1.0"] * 100) + "]\n"
     "  reference.amplitude: [" + ", ".join(["0.1"] * 100) + "]\n"
     "  reference.offset: [" + ", ".join(["0.5"] * 100) + "]",
     "sweep: expands to 4,000,000 runs (reference.frequency: 100 x reference.amplitude: 100 "
     "x reference.offset: 100 x controller: 4)"),
]


@pytest.mark.parametrize(("old", "new", "needle"), HUGE)
def test_specs_sized_before_anything_is_allocated(tmp_path, old, new, needle):
    """``duration: 1e6`` or ``dt: 1e-9`` allocated past 10 GiB in 29 s, ``duration: 1e9``
    was a MemoryError traceback, a sweep of 1e6 runs was still expanding at 30 s."""
    spec = write(tmp_path / "huge.yaml", SLOW.replace(old, new, 1))
    res = refused_fast(["validate", spec], ["huge.yaml:", needle, "HYSTCTL_MAX_"], 2.0)
    assert len(res.output.strip().splitlines()) == 1
    refused_fast(["track", spec, "--out", tmp_path / "out", "--quiet"], [needle], 2.0)
    assert not (tmp_path / "out").exists()


def test_the_piezo_identification_is_sized_too(tmp_path):
    """The piezo paper's ``identify_crpi`` stage samples every signal over its duration."""
    root = Path(__file__).resolve().parents[2]
    text = (root / "experiments" / "piezo" / "fig7.yaml").read_text(encoding="utf-8")
    lines = text.splitlines()
    i = next(k for k, t in enumerate(lines) if t.startswith("  duration:"))
    lines[i] = "  duration: 1e9"
    spec = write(tmp_path / "crpi.yaml", "\n".join(lines) + "\n")
    refused_fast(["validate", spec], [f"crpi.yaml:{i + 1}: model.duration: a run of",
                                      "HYSTCTL_MAX_SAMPLES"], 3.0)
    refused_fast(["identify", spec, "--out", tmp_path / "id"], ["model.duration"], 3.0)
    assert not (tmp_path / "id").exists()
