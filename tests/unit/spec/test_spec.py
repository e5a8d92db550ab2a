"""Experiment specs: every bad input -> one clear ``file:line: field: message``; expand()."""

from __future__ import annotations

import itertools
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hystctl.errors import SpecError
from hystctl.noise import derive_seed
from hystctl.resources import MIN_SAMPLES_PER_PERIOD
from hystctl.spec.expand import expand
from hystctl.spec.load import load_spec

EXPERIMENTS = Path(__file__).resolve().parents[3] / "experiments" / "dea"

#: a small valid closed-loop spec; the bad-input cases below change one thing each
GOOD = """\
experiment: small
plant: {kind: dea_twin}
seed: 7
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference:
  kind: sine
  units: normalized
  amplitude: 0.4
  offset: 0.5
  frequency: 1.0
cycles: 2
score: {cycles: last}
"""


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def bad(tmp_path: Path, text: str) -> str:
    """Load a spec that must fail; return the message."""
    p = write(tmp_path, text)
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert info.value.exit_code == 2
    msg = info.value.message
    assert "Traceback" not in msg
    return msg


def line_of(text: str, needle: str) -> int:
    """1-based line of the first line containing ``needle`` (computed independently)."""
    for i, line in enumerate(textwrap.dedent(text).splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(needle)


def test_good_spec_loads(tmp_path):
    loaded = load_spec(write(tmp_path, GOOD))
    assert len(loaded.runs) == 1
    run = loaded.runs[0]
    assert run.spec.controller.kind == "feedforward"
    assert run.spec.run_duration == pytest.approx(2.0)
    assert run.seed == derive_seed(7, 1, 0)


@pytest.mark.parametrize(
    ("old", "new", "needle", "expect"),
    [
        # unknown keys, at the top and nested
        ("seed: 7", "seed: 7\nsede: 3", "sede:", r"sede: unknown key"),
        ("frequency: 1.0", "frequency: 1.0\n  freq: 2", "freq: 2", r"reference\.freq: unknown"),
        # unknown kinds list the valid ones
        ("controller: {kind: feedforward}", "controller: {kind: pid}", "controller:",
         r"controller\.kind: unknown kind 'pid'; valid kinds: none, feedforward, pi, combined"),
        ("plant: {kind: dea_twin}", "plant: {kind: piezo}", "plant:",
         r"plant\.kind: unknown kind 'piezo'; valid kinds: dea_twin, piezo_twin, hysteresis_twin"),
        ("  kind: sine", "  kind: square", "kind: square",
         r"reference\.kind: unknown kind 'square'; valid kinds: sine, staircase, sweep"),
        ("  kind: mpim", "  kind: hammerstein", "kind: hammerstein",
         r"model\.kind: unknown kind 'hammerstein'; valid kinds: file, identify, identify_crpi, "
         r"bouc_wen, bouc_wen_oscillator, gpi, lugre, mpim, pi, preisach, rdpi"),
        # wrong types
        ("dt: 0.001", "dt: fast", "dt:", r"dt: .*number"),
        ("cycles: 2", "cycles: two", "cycles:", r"cycles: .*integer"),
        # frequency <= 0
        ("frequency: 1.0", "frequency: 0", "frequency:", r"reference\.frequency: .*greater than 0"),
        ("frequency: 1.0", "frequency: -2.0", "frequency:", r"reference\.frequency: .*greater"),
        # a sample time that cannot resolve the reference (< 20 samples per period)
        ("dt: 0.001", "dt: 0.1", "dt:", r"dt: 0\.1 s resolves the 1 Hz signal with 10 samples"),
        # limits beyond the amplifier, or excluding the feedforward voltage
        ("seed: 7", "seed: 7\nlimits: [0.5, 5.0]", "limits:", r"limits: .*exceed.*0\.5, 3\.5"),
        ("seed: 7", "seed: 7\nlimits: [0.5, 2.0]", "model:",
         r"model: the feedforward voltage .* outside the limits \[0\.5, 2\] kV"),
        ("seed: 7", "seed: 7\nlimits: [3.0, 1.0]", "limits:", r"u_min < u_max"),
        # a reference outside the plant's range
        ("offset: 0.5", "offset: 0.8", "kind: sine", r"reference: spans .*outside the plant"),
        # a model that cannot be inverted (MPIM folds back)
        ("weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]",
         "weights: [-0.7243, -1.5, -0.1150, -0.0415, -0.0435]", "model:",
         r"model: mpim: not invertible"),
        # a scoring window outside the run
        ("score: {cycles: last}", "score: {cycles: [5]}", "score:", r"score\.cycles: .*out of"),
        # plant parameters are the twin's fields
        ("plant: {kind: dea_twin}", "plant: {kind: dea_twin, params: {creep: 0.1}}", "plant:",
         r"plant\.params: unknown parameter\(s\) creep.*valid: model, u_min"),
        # a feedforward without a model
        ("controller: {kind: feedforward}", "controller: {kind: feedforward}\nmodel: null",
         "controller:", r"controller: feedforward needs a model"),
    ],
)
def test_bad_spec(tmp_path, old, new, needle, expect):
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    if "model: null" in new:  # drop the inline model block instead
        text = re.sub(r"model:\n(  .*\n)+", "", text.replace("\nmodel: null", ""))
    msg = bad(tmp_path, text)
    assert re.search(expect, msg), msg
    line = line_of(text, needle)
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line}: "), msg
    assert len(msg.splitlines()) <= 2, msg


def test_yaml_syntax_error(tmp_path):
    text = GOOD.replace("cycles: 2", "cycles: [2")
    msg = bad(tmp_path, text)
    assert re.match(rf"{re.escape(str(tmp_path / 'spec.yaml'))}:\d+: YAML error", msg), msg


def test_yaml_object_tag_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    text = GOOD.replace(
        "seed: 7", f'seed: !!python/object/apply:os.system ["touch {marker}"]'
    )
    msg = bad(tmp_path, text)
    assert f"spec.yaml:{line_of(text, 'seed:')}: YAML error" in msg
    assert "tags that construct objects are refused" in msg
    assert not marker.exists()


def test_missing_file_and_not_a_mapping(tmp_path):
    with pytest.raises(SpecError, match="no such file"):
        load_spec(tmp_path / "nope.yaml")
    msg = bad(tmp_path, "- just\n- a list\n")
    assert "expected a mapping" in msg


def test_model_file_relative_to_spec(tmp_path):
    (tmp_path / "models").mkdir()
    model = textwrap.dedent(GOOD.split("model:\n", 1)[1].split("controller:")[0])
    (tmp_path / "models" / "m.yaml").write_text(model, encoding="utf-8")
    text = re.sub(r"model:\n(  .*\n)+", "model: {kind: file, path: models/m.yaml}\n", GOOD)
    loaded = load_spec(write(tmp_path, text))
    assert loaded.runs[0].spec.model.path == "models/m.yaml"
    msg = bad(tmp_path, text.replace("models/m.yaml", "models/missing.yaml"))
    assert f"spec.yaml:{line_of(text, 'model:')}: model.path: " in msg
    assert "no such file" in msg


def test_sweep_value_errors_point_at_the_sweep_entry(tmp_path):
    text = GOOD + "sweep:\n  reference.frequency: [0.5, 1.0, -3.0]\n"
    msg = bad(tmp_path, text)
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line_of(text, 'reference.frequency:')}:")
    assert "reference.frequency" in msg and "greater than 0" in msg
    assert "sweep run 2" in msg
    text = GOOD + "sweep:\n  controller:\n    - {kind: none}\n    - {kind: lqr}\n"
    msg = bad(tmp_path, text)
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line_of(text, 'kind: lqr')}:")
    assert "controller.kind: unknown kind 'lqr'; valid kinds: none, feedforward" in msg
    msg = bad(tmp_path, GOOD + "sweep:\n  seed: [1, 2]\n")
    assert "sweep.seed: 'seed' cannot be swept" in msg
    msg = bad(tmp_path, GOOD + "sweep:\n  dt: []\n")
    assert "sweep.dt: expected a non-empty list" in msg
    # a sweep to a frequency the sample time cannot resolve
    msg = bad(tmp_path, GOOD + "sweep:\n  reference.frequency: [1.0, 60.0]\n")
    assert "16.7 samples per period" in msg and str(MIN_SAMPLES_PER_PERIOD) in msg


def test_expand_order_ids_and_seeds(tmp_path):
    text = GOOD + textwrap.dedent("""\
        sweep:
          controller:
            - {kind: none, name: base, map: no_bias}
            - {kind: feedforward}
            - {kind: combined, kp: 0.5}
          reference.frequency: [0.5, 1.0]
        """)
    loaded = load_spec(write(tmp_path, text))
    runs = loaded.runs
    assert runs == expand(loaded)
    # cartesian product, first key outermost, independently enumerated
    want = list(itertools.product(["base", "feedforward", "combined"], [0.5, 1.0]))
    got = [(r.controller, r.spec.reference.frequency) for r in runs]
    assert got == want
    assert [r.index for r in runs] == list(range(6))
    assert [r.run_id for r in runs] == [
        "000-base-f0.5", "001-base-f1", "002-feedforward-f0.5", "003-feedforward-f1",
        "004-combined-f0.5", "005-combined-f1",
    ]
    # seeds: numpy SeedSequence(seed, spawn_key=(1, i)), computed here independently
    want_seeds = [
        int(np.random.SeedSequence(7, spawn_key=(1, i)).generate_state(1, dtype=np.uint32)[0])
        for i in range(6)
    ]
    assert [r.seed for r in runs] == want_seeds
    assert len(set(want_seeds)) == 6
    assert runs[5].spec.controller.kp == 0.5 and runs[5].spec.controller.ki == 4.0
    assert runs[0].spec.controller.map == "no_bias"
    assert all(r.spec.sweep == {} for r in runs)
    # deterministic: loading again gives the same runs
    again = load_spec(tmp_path / "spec.yaml").runs
    assert [(r.run_id, r.seed) for r in again] == [(r.run_id, r.seed) for r in runs]


@pytest.mark.parametrize("name", ["sweep", "staircase", "identify", "tracking", "pi_only", "creep"])
def test_shipped_experiments_validate(name):
    loaded = load_spec(EXPERIMENTS / f"{name}.yaml")
    n = {"sweep": 1, "staircase": 4, "identify": 0, "tracking": 30, "pi_only": 3, "creep": 2}
    assert len(loaded.runs) == n[name]
    for run in loaded.runs:
        if run.spec.model is not None:
            # the DEA experiments identify their model from the twin; never the twin's own
            assert run.spec.model.kind == "identify"


@pytest.mark.parametrize(
    ("edit", "needle", "expect"),
    [
        # both a reference and a drive
        (lambda t: t + "drive: {kind: staircase, frequency: 0.1}\n", "drive:",
         "drive: give reference: or drive:, not both"),
        # a drive is open loop: no controller
        (lambda t: t.replace("reference:\n", "drive:\n").replace("units: normalized", "units: kV"),
         "controller:", "controller: drive: is open loop"),
        # a staircase has a fixed length
        (lambda t: t.replace("  kind: sine", "  kind: staircase").replace(
            "  amplitude: 0.4\n  offset: 0.5\n", ""), "cycles:",
         "cycles: a staircase (DEA eq. 1) lasts one cycle per amplitude"),
        # neither duration nor cycles
        (lambda t: t.replace("cycles: 2\n", ""), "reference:", "give duration: [s] or cycles: N"),
        (lambda t: t.replace("cycles: 2\n", "cycles: 2\nduration: 3\n"), "cycles:",
         "give duration: or cycles:, not both"),
        # a reference without a controller
        (lambda t: t.replace("controller: {kind: feedforward}\n", ""), "reference:",
         "a reference needs a controller"),
    ],
)
def test_bad_spec_structure(tmp_path, edit, needle, expect):
    text = edit(GOOD)
    msg = bad(tmp_path, text)
    assert expect in msg, msg
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line_of(text, needle)}: "), msg


def test_identification_excitation_is_checked(tmp_path):
    stage = ("model:\n  kind: identify\n  excitation: {kind: staircase, frequency: 0.1}\n"
             "  fit: {kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}\n")
    base = re.sub(r"model:\n(  .*\n)+", stage, GOOD)
    assert load_spec(write(tmp_path, base)).spec.model.kind == "identify"
    text = base.replace("seed: 7", "seed: 7\nlimits: [0.5, 2.0]")
    msg = bad(tmp_path, text)
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line_of(text, 'excitation:')}: ")
    assert "model.excitation: the voltage spans [0.5, 3.5] kV, outside the limits" in msg
    text = base.replace("frequency: 0.1}", "frequency: 60}")
    msg = bad(tmp_path, text)
    assert "dt: 0.001 s resolves the 60 Hz excitation with 16.7 samples per period" in msg
    msg = bad(tmp_path, base.replace("kind: mpim, thresholds", "kind: hammerstein, thresholds"))
    assert ("model.fit.kind: unknown kind 'hammerstein'; valid kinds: bouc_wen, "
            "bouc_wen_oscillator, gpi, lugre, mpim, pi, preisach, rdpi") in msg


def test_inline_model_keys_checked_with_lines(tmp_path):
    text = GOOD.replace("  poly:", "  polly: [1]\n  poly:")
    msg = bad(tmp_path, text)
    assert msg == f"{tmp_path / 'spec.yaml'}:{line_of(text, 'polly')}: model.polly: unknown key " \
        "(not a field here; check the spelling)"
    text = GOOD.replace("poly: [-0.2657, 2.1901, 0.0012]", "poly: [1, 2]")
    msg = bad(tmp_path, text)
    assert msg.startswith(f"{tmp_path / 'spec.yaml'}:{line_of(text, 'poly:')}: model.poly: ")
