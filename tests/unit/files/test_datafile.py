"""Data files: formats, selection, time, and one clear DataError per bad input."""

import numpy as np
import pandas as pd
import pytest
import scipy.io

from hystctl.errors import DataError, InputError
from hystctl.files.datafile import read_table, write_table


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
    with pytest.raises(DataError, match="latin.csv:3: cannot read: not UTF-8 .*--encoding cp1252"):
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
        # a dSPACE capture's time axis is its X (hystctl/files/dspace.py)
        cols = {c: "X" if c == "t" and name.startswith("dspace_") else c for c in df.columns}
        back = read_table(data_dir / name, columns=cols)
        for c in df.columns:
            # the DEA displacement is stored rounded to 1e-10; a solver that differs in the last
            # bit can flip that rounding, which moves V_kV = 3.5 TABLE_I(y) by < 3.5 * 2.2e-10
            np.testing.assert_allclose(back[c], df[c], rtol=0, atol=1e-9, err_msg=name)


# -- decimal commas, delimiters, quotes: never silently misread ------------------------------
@pytest.mark.parametrize(
    ("text", "expected", "decimal", "delimiter"),
    [
        ("u;y\n1,5;2,5\n3;-4,25\n", [[1.5, 3.0], [2.5, -4.25]], ",", ";"),
        ("1,5;2,5\n3,5;4,5\n", [[1.5, 3.5], [2.5, 4.5]], ",", ";"),  # headerless
        ("0;0,5\n0,1;1,5e-3\n", [[0.0, 0.1], [0.5, 1.5e-3]], ",", ";"),
        ("1,5\t2,5\n3,5\t4,5\n", [[1.5, 3.5], [2.5, 4.5]], ",", "tab"),
        ("1,5 2,5\n3,5  4,5\n", [[1.5, 3.5], [2.5, 4.5]], ",", "space"),
        ('"u","y"\n"1,5","2,5"\n"3","4,5"\n', [[1.5, 3.0], [2.5, 4.5]], ",", ","),
        ("u,y\n1.5,2\n3,4e1\n", [[1.5, 3.0], [2.0, 40.0]], ".", ","),
        ("u;y\n1;2\n3;4\n", [[1.0, 3.0], [2.0, 4.0]], ".", ";"),  # integers: either reading
    ],
)
def test_decimal_comma_and_delimiters_detected(tmp_path, text, expected, decimal, delimiter):
    df = read_table(_write(tmp_path / "a.csv", text), columns=[0, 1])
    np.testing.assert_array_equal(df.iloc[:, 0], expected[0])
    np.testing.assert_array_equal(df.iloc[:, 1], expected[1])
    assert df.attrs["decimal"] == decimal and df.attrs["delimiter"] == delimiter


def test_decimal_separator_errors_name_line_and_option(tmp_path):
    p = _write(tmp_path / "a.csv", "u;y\n1,5;2\n" + "3;4\n" * 300 + "1.5;2\n")
    # detected from the first rows; a later field written the other way is never a number
    with pytest.raises(DataError, match=r"a.csv:303: column 'u': '1.5' is not a number; .*"
                                        r"decimal comma .*mixed separators"):
        read_table(p, columns=["u"])
    p = _write(tmp_path / "b.csv", "u;y\n1;2\n" + "3;4\n" * 300 + "1,5;2\n")
    with pytest.raises(DataError, match=r"b.csv:303: column 'u': '1,5' is not a number; .*"
                                        r"give --decimal ,"):
        read_table(p, columns=["u"])
    np.testing.assert_array_equal(read_table(p, columns=["u"], decimal=",")["u"][-1:], [1.5])
    with pytest.raises(DataError, match=r"c.csv: mixed decimal separators: line 2 has '1.5', "
                                        r"line 3 has '2,5'"):
        read_table(_write(tmp_path / "c.csv", "u;y\n1.5;2\n2,5;3\n"), columns=["u"])
    with pytest.raises(DataError, match=r"d.csv:2: column 'u': '1,5' is not a number"):
        read_table(_write(tmp_path / "d.csv", "u;y\n1,5;2,5\n"), columns=["u"], decimal=".")
    with pytest.raises(InputError, match=r"--decimal ,: .*e.csv: the fields are separated by "
                                         r"commas"):
        read_table(_write(tmp_path / "e.csv", "1,5,2,5\n"), columns=[0], decimal=",")
    with pytest.raises(InputError, match="--decimal: "):
        read_table(p, columns=["u"], decimal=";")
    with pytest.raises(InputError, match="--delimiter: "):
        read_table(p, columns=["u"], delimiter="x")


def test_headerless_semicolon_file_forced_to_commas_gets_a_hint(tmp_path):
    # a semicolon file forced to commas once gave "duplicate column name(s)" without a hint
    p = _write(tmp_path / "a.csv", "0,0;0,0\n0,1;1,5\n")
    with pytest.raises(DataError, match=r"a.csv:1: duplicate column name\(s\) \['0'\].*"
                                        r"--delimiter ';' --decimal ','"):
        read_table(p, columns=[0], delimiter=",")
    df = read_table(p, columns=[0, 1])  # detected: semicolons and decimal commas
    np.testing.assert_array_equal(df["1"], [0.0, 1.5])


def test_quoted_fields_with_newlines_and_comments(tmp_path):
    # a quoted field holding a line break once gave a traceback
    text = ('# exported by a logger\nt,"u\n[V]",note\n0,1,"first\nsecond"\n# mid comment\n'
            '0.1,2,"x, y"\n\n0.2,3,plain\n')
    p = _write(tmp_path / "a.csv", text)
    df = read_table(p, columns={"u": "u\n[V]"}, time="t")
    np.testing.assert_array_equal(df["u"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(df["t"], [0.0, 0.1, 0.2])
    bad = _write(tmp_path / "b.csv", text.replace("0.2,3,plain", "0.2,three,plain"))
    with pytest.raises(DataError, match=r"b.csv:9: column 'u\\n\[V\]': 'three' is not a number"):
        read_table(bad, columns=["u\n[V]"])
    short = _write(tmp_path / "c.csv", text.replace("0.2,3,plain", "0.2,3"))
    with pytest.raises(DataError, match=r"c.csv:9: expected 3 fields \(as the header\), found 2"):
        read_table(short, columns=["t"])
    # '#' inside a data line is no comment: a selected field holding it is not a number
    with pytest.raises(DataError, match=r"d.csv:3: column 'y': '2 #x' is not a number"):
        read_table(_write(tmp_path / "d.csv", "u,y\n1,2\n3,2 #x\n"), columns=["y"])


def test_short_long_and_cut_rows_found_on_the_fast_path(tmp_path):
    rows = "".join(f"{k},{k * 0.5},{-k}\n" + ("\n" if k % 97 == 0 else "") for k in range(5000))
    base = "t,u,y\r\n" + rows.replace("\n", "\r\n")
    lines = base.split("\r\n")
    i = lines.index("4321,2160.5,-4321")
    for bad, found in (("4321,2160.5", 2), ("4321,2160.5,-4321,7", 4)):
        text = "\r\n".join(lines[:i] + [bad] + lines[i + 1:])
        with pytest.raises(DataError, match=rf"a.csv:{i + 1}: expected 3 fields \(as the "
                                            rf"header\), found {found}"):
            read_table(_write(tmp_path / "a.csv", text), columns=["t"])
    with pytest.raises(DataError, match=r"cut off while being written"):
        read_table(_write(tmp_path / "b.csv", "t,u,y\n0,1,2\n0.1,2,3\n0.2,0."), columns=["t"])
    with pytest.raises(DataError, match=rf"c.csv:{i + 1}: column 'y': an empty field"):
        text = "\r\n".join(lines[:i] + ["4321,2160.5,"] + lines[i + 1:])
        read_table(_write(tmp_path / "c.csv", text), columns=["y"])


@pytest.mark.parametrize(
    ("value", "pattern"),
    [("NA", r"'NA' is not a number"), ("True", r"'True' is not a number"),
     ("1e400", r"value '1e400' is NaN or infinite"), ("-inf", r"value '-inf' is NaN"),
     ("0x1F", r"'0x1F' is not a number")],
)
def test_bad_values_keep_their_text_and_line(tmp_path, value, pattern):
    p = _write(tmp_path / "a.csv", f"u,y\n1,2\n\n3,{value}\n5,6\n")
    with pytest.raises(DataError, match=rf"a.csv:4: column 'y': {pattern}"):
        read_table(p, columns=["y"])


def test_fast_and_quoted_paths_agree_bit_for_bit(tmp_path):
    rng = np.random.default_rng(7)
    x = rng.standard_normal((3000, 3)) * 10.0 ** rng.integers(-8, 8, (3000, 3))
    plain = "a,b,c\n" + "".join(f"{r[0]!r},{r[1]!r},{r[2]!r}\n" for r in x.tolist())
    quoted = '"a","b","c"\n' + "".join(f'"{r[0]!r}",{r[1]!r},"{r[2]!r}"\n' for r in x.tolist())
    for name, text in (("p.csv", plain), ("q.csv", quoted)):
        df = read_table(_write(tmp_path / name, text), columns=["a", "b", "c"])
        np.testing.assert_array_equal(df.to_numpy(), x)


def test_rows_wider_than_the_header_and_preambles(tmp_path):
    # pandas would take a wider first row's leading field for an index: refused first
    with pytest.raises(DataError, match=r"a.csv:2: expected 2 fields \(as the header\), "
                                        r"found 3"):
        read_table(_write(tmp_path / "a.csv", "u,y\n1,2,3\n4,5,6\n"), columns=["u"])
    rows = "".join(f"{k},{2 * k}\n" for k in range(300))
    for pre in ("# logger v2\n# 5 kHz\n", "# logger\n\n  \n", '# "quoted" note\n', ""):
        for head in ("u,y\n", ""):
            p = _write(tmp_path / "b.csv", pre + head + rows)
            df = read_table(p, columns=[0, 1])
            np.testing.assert_array_equal(df.iloc[:, 1], 2.0 * np.arange(300))
            bad = _write(tmp_path / "c.csv", pre + head + rows + "7,x\n")
            line = (pre + head + rows).count("\n") + 1
            with pytest.raises(DataError, match=rf"c.csv:{line}: column '(y|1)': 'x'"):
                read_table(bad, columns=[0, 1])


def test_problems_beyond_the_head_are_found_with_their_line(tmp_path):
    rows = "".join(f"{k},{k % 7}\n" for k in range(60_000))  # about 600 KB
    p = tmp_path / "a.csv"
    p.write_bytes(("u,y\n" + rows).encode() + b"1,\xe9\n")
    with pytest.raises(DataError, match=r"a.csv:60002: cannot read: not UTF-8 text"):
        read_table(p, columns=["u"])
    p.write_bytes(("u,y\n" + rows).encode() + b"1,2\x00\n")
    with pytest.raises(DataError, match=r"a.csv: cannot read: binary content \(a NUL byte"):
        read_table(p, columns=["u"])
    p.write_text("u,y\n" + rows + "# a comment at the end\n3\n")
    with pytest.raises(DataError, match=r"a.csv:60003: expected 2 fields"):
        read_table(p, columns=["u"])
    # an empty field in an unselected last column is no error (only selected values are)
    p.write_text("u,y\n" + rows + "3,\n")
    assert read_table(p, columns=["u"])["u"].iloc[-1] == 3.0


def test_encoding_time_unit_and_window(tmp_path):
    p = tmp_path / "a.csv"
    p.write_bytes("t [ms];Weg [\u00b5m]\n0;1,5\n1;2,5\n2;3,5\n3;4,5\n".encode("cp1252"))
    with pytest.raises(DataError, match=r"a.csv:1: cannot read: not UTF-8 .*--encoding cp1252"):
        read_table(p, columns=[1])
    df = read_table(p, columns={"y": "Weg [\u00b5m]"}, time="t [ms]", time_unit="ms",
                    encoding="cp1252", start=0.001, stop=0.003)
    np.testing.assert_array_equal(df["t"], [0.001, 0.002])
    np.testing.assert_array_equal(df["y"], [2.5, 3.5])
    assert df.attrs["first_row"] == 1 and df.attrs["dt"] == pytest.approx(0.001)
    q = _write(tmp_path / "b.csv", "u\n" + "".join(f"{k}\n" for k in range(10)))
    df = read_table(q, columns=["u"], sample_rate=2.0, start=1.0, stop=2.5)  # t = k / 2
    np.testing.assert_array_equal(df["u"], [2.0, 3.0, 4.0])
    with pytest.raises(InputError, match=r"--start/--stop: a time window needs the time axis"):
        read_table(q, columns=["u"], start=1.0)
    with pytest.raises(InputError, match=r"--start/--stop: the window \[20, end\) s holds 0 "
                                         r"sample\(s\) of .*b.csv \(its time runs from 0 to "
                                         r"4.5 s\); at least 2"):
        read_table(q, columns=["u"], sample_rate=2.0, start=20.0)
    with pytest.raises(InputError, match="start < stop"):
        read_table(q, columns=["u"], sample_rate=2.0, start=2.0, stop=1.0)
    with pytest.raises(InputError, match="--time-unit: 'h'"):
        read_table(q, columns=["u"], time="u", time_unit="h")
    with pytest.raises(InputError, match="--encoding: unknown encoding"):
        read_table(q, columns=["u"], encoding="klingon")


# -- binary formats ---------------------------------------------------------------------------
def test_mat_v73_hdf5_and_npz(tmp_path):
    from support.measured import write_mat73

    t = np.arange(6) / 10
    u = np.sin(np.arange(6.0))
    write_mat73(tmp_path / "r.mat", {"t": t, "u": u, "rec": {"y": 2 * u},
                                     "M": np.ones((6, 2)), "name": np.array(["ab"])})
    assert scipy.io.matlab.matfile_version(tmp_path / "r.mat")[0] == 2  # what MATLAB writes
    df = read_table(tmp_path / "r.mat", columns={"u": "u", "y": "rec.y"}, time="t")
    np.testing.assert_array_equal(df["u"], u)
    np.testing.assert_array_equal(df["y"], 2 * u)
    np.testing.assert_array_equal(df["t"], t)
    with pytest.raises(DataError, match=r"r.mat: variable 'M' has shape \(6, 2\); expected a "
                                        r"vector"):
        read_table(tmp_path / "r.mat", columns=["M"])
    with pytest.raises(DataError, match=r"variable 'q' not found; variables in the file: 'M', "
                                        r"'name', 'rec.y', 't', 'u'"):
        read_table(tmp_path / "r.mat", columns=["q"])
    with pytest.raises(DataError, match=r"variable 'name' is char, expected real numbers"):
        read_table(tmp_path / "r.mat", columns=["name"])
    # MATLAB v5 structs: the same dotted names
    scipy.io.savemat(tmp_path / "s.mat", {"rec": {"u": u, "y": 2 * u}})
    df = read_table(tmp_path / "s.mat", columns={"u": "rec.u", "y": "rec.y"})
    np.testing.assert_array_equal(df["y"], 2 * u)
    np.savez(tmp_path / "a.npz", u=u, y=2 * u, M=np.ones((2, 3)))
    df = read_table(tmp_path / "a.npz", columns={"u": "u", "y": "y"}, sample_rate=10.0)
    np.testing.assert_array_equal(df["t"], t)
    with pytest.raises(DataError, match=r"a.npz: variable 'M' has shape \(2, 3\)"):
        read_table(tmp_path / "a.npz", columns=["M"])
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(DataError, match="bad.npz: cannot read as a NumPy .npz file"):
        read_table(tmp_path / "bad.npz", columns=["u"])
    (tmp_path / "bad.h5").write_bytes(b"nope" * 100)
    with pytest.raises(DataError, match="bad.h5: cannot read as a MATLAB v7.3 / HDF5 file"):
        read_table(tmp_path / "bad.h5", columns=["u"])
