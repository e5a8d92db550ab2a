"""The Bouc–Wen oscillator's inverse against the static CRPI inverse on the piezo twin, 50-200 Hz.

Usage::

    python scripts/piezo_dynamic_ff.py OUT

runs, each with ``hystctl track`` into ``OUT/sine/NAME/run`` (the spec copied beside it,
``OUT/sine/NAME/spec.yaml``):

1. ``experiments/piezo/oscillator_ff.yaml``: a piezo-form Bouc–Wen oscillator identified by
   output error on the twin's open-loop response to a 5-400 Hz sweep (**fitted**), then its
   per-sample inverse (controller ``oscillator_ff``) on sines of 10 -> 46 um at 50, 100, 150,
   200 Hz (**predicted**: the tracking runs are not fitted to);
2. ``experiments/piezo/crpi_fast.yaml``: the paper's CRPI identification (Fig. 8's, at 2.5 Hz,
   **fitted**), its inverse (``crpi_ff``, analytic and exact) and the baseline without
   compensator on the same references (**predicted**);
3. the same CRPI model with its rate terms set to zero (``h1`` an RDPI at zero rate, i.e. a
   static PI: the static inverse proper; ``OUT/crpi_static/model.yaml``), by a spec written to
   ``OUT/crpi_static/spec.yaml`` (the second's, with that model file).

then the same three on triangles of 10 -> 46 um (the shape of Fig. 8) at the same
frequencies (``OUT/triangle/``, the specs rewritten there: ``reference: {kind: triangle, ...}``
swept over its period), and prints mean and max ``|r - y|`` [um] over each run's scored (last)
cycle, from the runs' ``summary.csv``. Every run sees the same sensor noise (``common_noise``,
seed 48).
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "experiments" / "piezo"
#: (label, experiment folder, controller name in summary.csv)
ROWS = (("none (u = z / g)", "crpi_fast", "none"),
        ("CRPI, analytic inverse (eqs. 19-21)", "crpi_fast", "crpi"),
        ("CRPI, exact inverse", "crpi_fast", "crpi_exact"),
        ("CRPI at zero rate, analytic", "crpi_static", "crpi"),
        ("CRPI at zero rate, exact", "crpi_static", "crpi_exact"),
        ("oscillator_ff (Bouc-Wen oscillator)", "oscillator_ff", "oscillator_ff"))


def track(spec: Path, out: Path) -> None:
    """``hystctl track SPEC --out OUT`` with this interpreter's hystctl (its environment's
    console script)."""
    cmd = [str(Path(sys.executable).with_name("hystctl")), "track", str(spec), "--out",
           str(out), "--quiet", "--force"]
    subprocess.run(cmd, check=True, cwd=ROOT)


def static_crpi(crpi_run: Path, spec: dict, folder: Path) -> Path:
    """The CRPI model of the run folder ``crpi_run`` with ``h1``'s rate slopes zeroed, and
    ``spec`` (crpi_fast's) with that model file, written to ``folder``."""
    model = yaml.safe_load((crpi_run / "identify" / "model.yaml").read_text())
    model["h1"]["slopes"] = [0.0] * len(model["h1"]["slopes"])
    model.pop("fit", None)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.yaml").write_text(yaml.safe_dump(model, sort_keys=False))
    spec = dict(spec, experiment="piezo-crpi-static",
                description="the CRPI model of crpi_fast with its rate terms zeroed",
                model={"kind": "file", "path": "model.yaml"})
    spec["sweep"] = dict(spec["sweep"], controller=[c for c in spec["sweep"]["controller"]
                                                    if c["name"] != "none"])
    return write_spec(spec, folder)


def write_spec(spec: dict, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def triangles(spec: dict) -> dict:
    """``spec`` on triangles of 10 -> 46 um at the frequencies its sines were swept over."""
    spec = dict(spec)
    freqs = spec["sweep"]["reference.frequency"]
    spec.pop("cycles")
    spec["reference"] = {"kind": "triangle", "units": "um", "low": 10, "high": 46,
                         "period": 1.0 / freqs[0], "cycles": 6}
    sweep = {k: v for k, v in spec["sweep"].items() if k != "reference.frequency"}
    sweep["reference.period"] = [1.0 / f for f in freqs]
    spec["sweep"] = sweep
    return spec


def run_shape(out: Path, shape: str) -> dict:
    """The three experiments on one reference shape; their summaries."""
    specs = {name: yaml.safe_load((SPECS / f"{name}.yaml").read_text())
             for name in ("oscillator_ff", "crpi_fast")}
    folder = out / shape
    for name, spec in specs.items():
        if shape == "triangle":
            spec = triangles(spec)
        track(write_spec(spec, folder / name), folder / name / "run")
    crpi = triangles(specs["crpi_fast"]) if shape == "triangle" else specs["crpi_fast"]
    path = static_crpi(folder / "crpi_fast" / "run", crpi, folder / "crpi_static")
    track(path, folder / "crpi_static" / "run")
    return {name: summary(folder / name / "run")
            for name in ("oscillator_ff", "crpi_fast", "crpi_static")}


def summary(folder: Path) -> dict[tuple[str, float], tuple[float, float]]:
    """``{(controller, frequency): (mean_abs, max_abs)}`` of a run folder's summary.csv."""
    out = {}
    with open(folder / "summary.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            out[(row["controller"], float(row["frequency_hz"]))] = (
                float(row["mean_abs"]), float(row["max_abs"]))
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    out = Path(argv[0]).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for shape in ("sine", "triangle"):
        tables = run_shape(out, shape)
        freqs = sorted({f for (_, f) in tables["oscillator_ff"]})
        print(f"\nmean / max |r - y| [um] over the last cycle, {shape}s 10 -> 46 um "
              "(predicted)")
        print(f"{'compensator':40s}" + "".join(f"{f:>16.0f} Hz" for f in freqs))
        for label, exp, name in ROWS:
            cells = ["{:8.3f} / {:6.3f}".format(*tables[exp][(name, f)]) for f in freqs]
            print(f"{label:40s}" + "".join(f"{c:>19s}" for c in cells))
        fit = yaml.safe_load((out / shape / "oscillator_ff" / "run" / "identify" /
                              "model.yaml").read_text())["fit"]
        print(f"oscillator fit (fitted, on the sweep): rms {fit['rms']:.3f} um, max "
              f"{fit['max_abs']:.3f} um")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
