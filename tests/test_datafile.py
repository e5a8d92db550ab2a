"""Data files: formats, selection, time, and one clear DataError per bad input."""

import numpy as np
import pandas as pd
import pytest
import scipy.io

from hystctl.datafile import read_table, write_table
from hystctl.errors import DataError, InputError


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def test_csv_with_header_by_name_and_index(tmp_path):
    p = _write(tmp_path / "a.csv", "# comment line\nt,u,y\n0,1.5,2\n0.1,2.5,3e-1\n0.2,-1,4\n")
    df = read_table(p, columns={"u": "u", "y": 2}, time="t")
    assert list(df.columns) == ["t", "u", "y"]
    np.testing.assert_array_equal(df["u"], [1.5, 2.5, -1.0])
    np.testing.assert_array_equal(df["y"], [2.0, 0.3, 4.0])
    assert df.attrs["dt"] == pytest.approx(0.1) and df.attrs["source"] == str(p)
    df2 = read_table(p, columns=["y", "1"])  # list: keep the file's names; no time
    assert list(df2.columns) == ["y", "u"]


def test_tsv_and_whitespace_without_header(tmp_path):
    p = _write(tmp_path / "a.tsv", "1\t10\n2\t20\n3\t30\n")
    df = read_table(p, columns={"u": 0, "y": "1"}, sample_rate=100.0)
    np.testing.assert_array_equal(df["t"], [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(df["y"], [10, 20, 30])
    p2 = _write(tmp_path / "b.txt", "1.0   10\n 2.0 20\n3.0\t\t30\n")
    np.testing.assert_array_equal(read_table(p2, columns=[1])["1"], [10, 20, 30])
    p3 = _write(tmp_path / "c.csv", "u;y\n1;2\n3;4\n")
    np.testing.assert_array_equal(read_table(p3, columns=["y"])["y"], [2, 4])


def test_mat_vectors(tmp_path):
    p = tmp_path / "a.mat"
    scipy.io.savemat(p, {"u": np.arange(4.0)[:, None], "z": np.arange(4.0)[None, :] * 2,
                         "t": np.arange(4.0) / 10})
    df = read_table(p, columns={"u": "u", "z": "z"}, time="t")
    np.testing.assert_array_equal(df["z"], [0, 2, 4, 6])
    np.testing.assert_array_equal(df["t"], [0, 0.1, 0.2, 0.3])


def test_write_table_roundtrip_and_atomic(tmp_path):
    df = pd.DataFrame({"t": np.arange(5) * 0.1, "y": np.random.default_rng(1).normal(size=5)})
    for name in ["x.csv", "x.tsv", "x.mat"]:
        write_table(df, tmp_path / name)
        back = read_table(tmp_path / name, columns=["y"], time="t")
        np.testing.assert_array_equal(back["y"].to_numpy(), df["y"].to_numpy())  # bit for bit
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv", "x.mat", "x.tsv"]
    with pytest.raises(DataError, match="does not exist"):
        write_table(df, tmp_path / "nope" / "x.csv")
    with pytest.raises(DataError, match="unsupported"):
        write_table(df, tmp_path / "x.xlsx")


@pytest.mark.parametrize(
    ("text", "kw", "pattern"),
    [
        ("t,u\n0,1\n", {}, r"a.csv: 1 sample\(s\); at least 2"),
        ("t,u\n0,1\n1,abc\n", {}, r"a.csv:3: column 'u': 'abc' is not a number"),
        ("t,u\n0,1\n1,\n", {}, r"a.csv:3: column 'u': an empty field is not a number"),
        ("t,u\n0,1\n1,nan\n2,3\n", {}, r"a.csv:3: column 'u': value 'nan' is NaN or infinite"),
        ("t,u\n0,1\n1,inf\n", {}, r"a.csv:3: column 'u': value 'inf'"),
        ("t,u\n0,1\n1,2\n1,3\n", {}, r"a.csv:4: time column 't': t = 1.0 s does not increase"),
        ("t,u\n0,1\n1,2,3\n", {}, r"a.csv:3: expected 2 fields .* found 3"),
        ("t,u\n0,1\n1,2\n", {"columns": ["v"]},
         r"a.csv: data column 'v' not found; available columns: 't', 'u'"),
        ("t,u\n0,1\n1,2\n", {"columns": [5]}, r"a.csv: data column index 5 out of range"),
        ("t,u\n0,1\n1,2\n", {"time": "time"}, r"a.csv: time column 'time' not found"),
        ("t,u,u\n0,1,1\n1,2,2\n", {}, r"a.csv:1: duplicate column name"),
        ("# only a comment\n", {}, r"a.csv: the file has no data rows"),
    ],
)
def test_bad_text_files(tmp_path, text, kw, pattern):
    p = _write(tmp_path / "a.csv", text)
    args = {"columns": ["u"], "time": "t", **kw}
    with pytest.raises(DataError, match=pattern):
        read_table(p, **args)


def test_missing_unreadable_and_bad_options(tmp_path):
    with pytest.raises(DataError, match=r"nope.csv: no such file"):
        read_table(tmp_path / "nope.csv", columns=[0])
    with pytest.raises(DataError, match="is a directory"):
        read_table(tmp_path, columns=[0])
    (tmp_path / "bin.csv").write_bytes(b"\x00\x01\x02\xff")
    with pytest.raises(DataError, match="bin.csv: cannot read: binary"):
        read_table(tmp_path / "bin.csv", columns=[0])
    (tmp_path / "latin.csv").write_bytes("u\n1\n\xe9\n".encode("latin-1"))
    with pytest.raises(DataError, match="latin.csv: cannot read: not UTF-8"):
        read_table(tmp_path / "latin.csv", columns=[0])
    (tmp_path / "junk.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(DataError, match="junk.mat: cannot read as a MATLAB"):
        read_table(tmp_path / "junk.mat", columns=["u"])
    p = _write(tmp_path / "ok.csv", "u\n1\n2\n")
    with pytest.raises(InputError, match="--sample-rate"):
        read_table(p, columns=["u"], sample_rate=-1.0)
    with pytest.raises(InputError, match="not both"):
        read_table(p, columns=["u"], sample_rate=1.0, time="u")


def test_bad_mat_files(tmp_path):
    p = tmp_path / "a.mat"
    scipy.io.savemat(p, {"u": np.arange(4.0), "z": np.arange(3.0), "M": np.ones((3, 2)),
                         "n": np.array([1.0, np.nan, 2.0]), "t": np.array([0.0, 1.0, 1.0, 2.0])})
    with pytest.raises(DataError, match=r"variable 'q' not found; variables in the file: 'M'"):
        read_table(p, columns=["q"])
    with pytest.raises(DataError, match=r"unequal lengths \(variable 'u' has 4, variable 'z'"):
        read_table(p, columns=["u", "z"])
    with pytest.raises(DataError, match=r"'M' has shape \(3, 2\)"):
        read_table(p, columns=["M"])
    with pytest.raises(DataError, match=r"variable 'n': element 1"):
        read_table(p, columns=["n"])
    with pytest.raises(DataError, match=r"a.mat: element 2: time variable 't'"):
        read_table(p, columns=["u"], time="t")


def _make_data_module(data_dir):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_data", data_dir / "make_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shipped_data_are_listed_and_reproduce(data_dir):
    readme = (data_dir / "README.md").read_text()
    shipped = sorted(p.name for p in data_dir.iterdir()
                     if p.is_file() and p.name not in ("README.md", "make_data.py"))
    for name in shipped:
        assert f"`{name}`" in readme, f"{name} has no provenance entry in data/README.md"
        assert (data_dir / name).stat().st_size < 1_000_000
    files = _make_data_module(data_dir).make_all(data_dir)
    assert sorted(files) == shipped
    for name, df in files.items():
        back = read_table(data_dir / name, columns=list(df.columns))
        for c in df.columns:
            # the DEA displacement is stored rounded to 1e-10; a solver that differs in the last
            # bit can flip that rounding, which moves V_kV = 3.5 TABLE_I(y) by < 3.5 * 2.2e-10
            np.testing.assert_allclose(back[c], df[c], rtol=0, atol=1e-9, err_msg=name)
