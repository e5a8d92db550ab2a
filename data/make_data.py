"""Regenerate every example data file under data/ from the models' maths (deterministic).

Run from the repository root::

    .venv/bin/python data/make_data.py            # rewrites data/*.csv and data/*.mat
    .venv/bin/python data/make_data.py --check    # verifies the shipped files are unchanged

The files are synthetic: no measurement is involved. See data/README.md for what each file
holds, its units and sample rate. The DEA files use the published MPIM of the DEA paper
(Table I, ``hystctl.models.TABLE_I``) and its exact inverse; the piezo files use the classical
PI model of the piezo paper's Table 2. Noise, where added, comes from a fixed seed.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl import signals
from hystctl.files.datafile import write_table
from hystctl.inverse.kernels import solve_sequence
from hystctl.models import TABLE_I, PIModel, Signal

HERE = Path(__file__).resolve().parent

#: normalization of the DEA voltage: the peak of the eq. 1 staircase, 3.5 kV
V_MAX_KV = 3.5
#: DEA sampling: computed at 1 ms, stored at 10 ms (every 10th sample; see _decimate)
DT_DEA, DECIMATE = 1e-3, 10
#: decimals kept of the DEA displacement (about 1e-10 of its range; see dea_frame)
Y_DECIMALS = 10
#: --check accepts value differences up to this (see main)
CHECK_ATOL = 1e-9
#: sensor noise of the noisy DEA file: 0.16 % of the displacement range (the DEA twin's
#: noise level), seed 0
NOISE_FRACTION, SEED = 0.0016, 0
#: piezo sampling, 10 kHz
DT_PIEZO = 1e-4

#: the classical PI model of the piezo paper, Table 2 (u in V -> z in the table's output
#: units, nominally um; 50 V gives about 44.5 of them)
TABLE_2_PI = PIModel(
    thresholds=np.array([0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0]),
    weights=np.array([0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367]),
    input=Signal("u", "V"),
    output=Signal("z", "um"),
    notes="piezo paper, Table 2, classical PI (published values)",
)


#: the dSPACE ControlDesk capture: its file, and its signals' block paths as ControlDesk writes
#: them (Y(1) the amplifier's command, Y(2) the displacement sensor)
CAPTURE = "dspace_capture.mat"
CAPTURE_NAMES = {"Pdrag": '"Model Root"/"Pdrag"/"In1"', "Sensor": '"Model Root"/"Sensor"/"Out1"'}
CAPTURE_UNITS = {"Pdrag": "V", "Sensor": "um"}


def write_capture(df: pd.DataFrame, path: Path) -> None:
    """``df`` (``t`` and the columns of CAPTURE_NAMES) as a ControlDesk capture.

    Its columns are named as a reader selects them (the block names; ``t`` is the capture's
    ``X``), so the file reads back as ``df`` with ``columns={"t": "X", "Pdrag": "Pdrag", ...}``.

    The struct layout ControlDesk saves (hystctl/files/dspace.py): ``X`` the time axis,
    ``Y`` a 1 x K struct array (``Name`` the block path, ``Data`` a 1 x n row, ``Unit``),
    ``Capture.SamplingPeriod``. A fixed header text, as ``write_table``, so that equal data
    give equal bytes.
    """
    import scipy.io

    t = df["t"].to_numpy(dtype=float)
    y = np.zeros((1, len(CAPTURE_NAMES)), dtype=[("Name", "O"), ("Type", "O"),
                                                  ("Raster", "O"), ("Data", "O"),
                                                  ("Unit", "O"), ("XIndex", "O")])
    for i, (col, name) in enumerate(CAPTURE_NAMES.items()):
        y[0, i] = (name, "Signal", "Periodic Task 1", df[col].to_numpy(dtype=float)[None, :],
                   CAPTURE_UNITS[col], 1.0)
    x = np.zeros((1, 1), dtype=[("Name", "O"), ("Type", "O"), ("Data", "O"), ("Unit", "O")])
    x[0, 0] = ("Time", "Time", t[None, :], "s")
    capture = {"X": x, "Y": y,
               "Capture": {"SamplingPeriod": float(t[1] - t[0]), "Length": float(t.size)}}
    scipy.io.savemat(path, {"capture": capture})
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 5.0 MAT-file, written by data/make_data.py".ljust(116, b" "))


def write(df: pd.DataFrame, path: Path) -> None:
    """One data file: the capture's struct, or ``write_table``'s columns."""
    if path.name == CAPTURE:
        write_capture(df, path)
    else:
        write_table(df, path)


def dea_displacement(v_n: np.ndarray) -> np.ndarray:
    """Normalized displacement ``y`` whose Table I MPIM voltage is ``v_n`` (exact inverse).

    Table I maps displacement to voltage (the DIHC direction), so a voltage-driven actuator
    that *is* this hysteresis moves by its inverse; the compiled solver advances the operator
    states exactly as the forward model does, so ``TABLE_I(y) == v_n`` to rounding.
    """
    g1, g2, g3 = TABLE_I.poly
    y, _ = solve_sequence(
        np.ascontiguousarray(v_n), TABLE_I.thresholds, TABLE_I.weights, g1, g2, g3,
        np.zeros(TABLE_I.n_operators), True, 1.0, 0.0,
    )
    back, _ = TABLE_I.predict(y)
    assert np.max(np.abs(back - v_n)) < 1e-12, "MPIM inverse is not exact"
    return y


def _decimate(df: pd.DataFrame) -> pd.DataFrame:
    # Exact for these signals: the play operators are rate independent and every extremum of
    # the input (t = k/(2f)) lies on the coarse grid, so between stored samples the input is
    # monotone and the operator states at stored samples are unchanged (checked in dea_frame).
    return df.iloc[::DECIMATE].reset_index(drop=True)


def dea_frame(t: np.ndarray, v_kv: np.ndarray) -> pd.DataFrame:
    """Stored DEA table: ``y`` from the exact inverse, then ``V`` from the forward model.

    ``y`` is rounded to ``Y_DECIMALS`` decimals so that the files do not depend on the last
    bits of the inverse solver (its implementation may change); ``V = TABLE_I(y)`` is then
    recomputed by the forward model, so the stored pair satisfies Table I exactly (to
    rounding of the forward sum) and stays within 1e-8 of the eq. 1 voltage.
    """
    v_target = v_kv / V_MAX_KV
    y = dea_displacement(v_target)
    df = _decimate(pd.DataFrame({"t": t, "target": v_target, "y": y}))
    y = np.round(df["y"].to_numpy(), Y_DECIMALS)
    v_n, _ = TABLE_I.predict(y)
    assert np.max(np.abs(v_n - df["target"].to_numpy())) < 1e-8, "decimation changed the loops"
    return pd.DataFrame({"t": df["t"], "V_kV": v_n * V_MAX_KV, "V": v_n, "y": y})


def make_all(out: Path) -> dict[str, pd.DataFrame]:
    files: dict[str, pd.DataFrame] = {}
    # DEA identification data: eq. 1 staircase at 0.1 Hz (50 s)
    t, v = signals.staircase(0.1, DT_DEA)
    stair = dea_frame(t, v)
    files["dea_staircase.csv"] = stair
    noisy = stair.copy()
    rng = np.random.default_rng(SEED)
    span = float(stair["y"].max() - stair["y"].min())
    noise = rng.normal(0.0, NOISE_FRACTION * span, size=len(stair))
    noisy["y"] = np.round(stair["y"] + noise, Y_DECIMALS)
    files["dea_staircase_noisy.csv"] = noisy
    # DEA held-out data: 3 cycles of a 0.2 Hz sine between 0.8 and 3.2 kV
    t = signals.time_vector(15.0, DT_DEA)
    v = signals.sine(t, amplitude=1.2, offset=2.0, frequency=0.2, phase=-np.pi / 2)
    files["dea_validation.csv"] = dea_frame(t, v)
    # piezo identification data: Fig. 4b multi-loop voltage through the Table 2 PI model
    t, u = signals.multi_loop(DT_PIEZO)
    z, _ = TABLE_2_PI.predict(u)
    multi = pd.DataFrame({"t": t, "u": u, "z": z})
    files["piezo_multiloop.csv"] = multi
    files["piezo_multiloop.mat"] = multi
    # the same as a dSPACE ControlDesk capture (signals Pdrag = u, Sensor = z)
    files[CAPTURE] = pd.DataFrame({"t": t, "Pdrag": u, "Sensor": z})
    # piezo held-out data: the paper's identification excitation 50 sin(5 pi t), 0..0.2 s
    t = signals.time_vector(0.2, DT_PIEZO, endpoint=True)
    u = signals.sine(t, amplitude=50.0, frequency=2.5)
    z, _ = TABLE_2_PI.predict(u)
    files["piezo_validation.csv"] = pd.DataFrame({"t": t, "u": u, "z": z})
    return files


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE, help="folder to write (default: data/)")
    p.add_argument("--check", action="store_true",
                   help="regenerate into a temporary folder and compare with the shipped files")
    args = p.parse_args(argv)
    if args.check:
        import tempfile

        from hystctl.files.datafile import read_table

        with tempfile.TemporaryDirectory() as tmp:
            files = make_all(Path(tmp))
            bad, close = [], []
            for name, df in files.items():
                write(df, Path(tmp) / name)
                if not (HERE / name).exists():
                    bad.append(f"{name} (missing)")
                elif name == CAPTURE and _digest(HERE / name) != _digest(Path(tmp) / name):
                    bad.append(name)  # computed by the PI model alone: must match bit for bit
                elif _digest(HERE / name) != _digest(Path(tmp) / name):
                    # the DEA y is rounded to 1e-10: a last-bit change of the inverse solver can
                    # flip one rounding; accept differences below CHECK_ATOL, report them
                    back = read_table(HERE / name, columns=list(df.columns))
                    diff = max(float(np.max(np.abs(back[c].to_numpy() - df[c].to_numpy())))
                               for c in df.columns)
                    (close if diff <= CHECK_ATOL else bad).append(f"{name} (max diff {diff:.3g})")
        if bad:
            print("differ from the shipped files:", ", ".join(bad))
            return 1
        if close:
            print(f"equal within {CHECK_ATOL:g} but not byte for byte:", ", ".join(close))
        else:
            print(f"all {len(files)} files reproduce byte for byte")
        return 0
    for name, df in make_all(args.out).items():
        write(df, args.out / name)
        size = (args.out / name).stat().st_size
        print(f"{name}: {len(df)} rows, {size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
