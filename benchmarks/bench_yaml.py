"""Model-file loading: a 1 MB model (25 000 operators) through
``hystctl.files.modelfile.load_model``
against PyYAML's pure-Python loader parsing the same file once, in the same run.

Before the bounded YAML reader the file was parsed twice by the pure-Python parser (a 50 MB
model took 53 s); now it is one libyaml (C) parse with the line index taken from it.
Target: load_model (parse, line index, validation, the model built) at least 3x faster than
one pure-Python parse alone, and under 1 s.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads)
import numpy as np
import yaml

from hystctl.files.modelfile import load_model

TARGET_RATIO = 3.0
TARGET_SECONDS = 1.0


def main() -> int:
    _pin.header("bench_yaml")
    n = 25_000
    th = np.linspace(0.0, 1.0, n)
    w = np.full(n, 1.0 / n)
    text = (f"kind: pi\nthresholds: [{', '.join(repr(x) for x in th.tolist())}]\n"
            f"weights: [{', '.join(repr(x) for x in w.tolist())}]\n")
    os.environ["HYSTCTL_MAX_OPERATORS"] = str(n)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.yaml"
        path.write_text(text, encoding="utf-8")
        size = path.stat().st_size
        t_ours = _pin.best_of(lambda: load_model(path), repeat=3)
        t_ref = _pin.best_of(lambda: yaml.load(path.read_text(), Loader=yaml.SafeLoader),
                             repeat=2)
    ratio = t_ref / t_ours
    ok = ratio >= TARGET_RATIO and t_ours <= TARGET_SECONDS
    print(f"model file of {size / 1e6:.2f} MB, {n} operators")
    print(f"{'hystctl.files.modelfile.load_model':36s} {t_ours:8.3f} s")
    print(f"{'yaml.SafeLoader (pure Python), once':36s} {t_ref:8.3f} s")
    print(f"ratio {ratio:.1f}x; {'ok' if ok else 'MISSED'} (>= {TARGET_RATIO:g}x and "
          f"<= {TARGET_SECONDS:g} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
