"""How a data file is read is declared once (hystctl.cli.options.ReadOptions) and every command
that reads one takes the same options.

References: the options' declarations compared across commands (one help text, one default),
and the same recording written two ways (points and commas, commas and semicolons) read to
the same numbers.
"""

import click
import numpy as np
import typer
from support.reference import plain_pi, reversal_input
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.cli.options import ReadOptions, read_options

READ = ("--sample-rate", "--time", "--time-unit", "--decimal", "--delimiter", "--encoding",
        "--start", "--stop")
#: the commands that read a measured record, and the read options they leave out
READERS = {"identify": (), "predict": (), "compare": (), "plot": (),
           "import": ("--start", "--stop")}


def _params(name):
    group = typer.main.get_command(app)
    cmd = group.get_command(click.Context(group, info_name="hystctl"), name)
    return {opt: p for p in cmd.params for opt in getattr(p, "opts", [])}


def test_every_command_that_reads_a_file_takes_the_same_read_options():
    first = _params("identify")
    for name, without in READERS.items():
        params = _params(name)
        for opt in READ:
            if opt in without:
                assert opt not in params, (name, opt)
                continue
            assert opt in params, (name, opt)
            assert params[opt].help == first[opt].help, (name, opt)
            assert params[opt].default == first[opt].default, (name, opt)


def test_the_command_gets_one_read_options_object():
    seen = []
    toy = typer.Typer()

    @toy.command()
    @read_options(exclude=("start", "stop"))
    def show(name: str = "x", read: ReadOptions = ReadOptions()) -> None:
        seen.append((name, read))

    res = CliRunner().invoke(toy, ["--name", "y", "--time", "T", "--time-unit", "ms",
                                   "--decimal", ",", "--delimiter", ";"])
    assert res.exit_code == 0, res.output
    assert seen == [("y", ReadOptions(time="T", time_unit="ms", decimal=",", delimiter=";"))]
    assert seen[0][1].record() == {"time": "T", "decimal": ",", "delimiter": ";",
                                   "time_unit": "ms"}
    res = CliRunner().invoke(toy, ["--start", "1"])  # excluded: not an option of the command
    assert res.exit_code == 2 and "No such option" in res.output


def test_compare_reads_a_decimal_comma_file_as_its_point_twin(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    u = reversal_input(7, -1.0, 1.0, n_reversals=30)
    y = plain_pi(u, [0.0, 0.3, 0.6], [0.9, 0.3, 0.2])
    y = y + 0.01 * np.random.default_rng(7).standard_normal(u.size)
    rows = [(f"{a:.12f}", f"{b:.12f}") for a, b in zip(u, y, strict=True)]
    (tmp_path / "point.csv").write_text("u,y\n" + "".join(f"{a},{b}\n" for a, b in rows))
    (tmp_path / "comma.csv").write_text(
        "u;y\n" + "".join(f"{a.replace('.', ',')};{b.replace('.', ',')}\n" for a, b in rows))
    args = ["compare", "--input", "u", "--output", "y", "--models", "pi", "--split", "0.6"]
    a = CliRunner().invoke(app, [*args, "--data", "point.csv"])
    b = CliRunner().invoke(app, [*args, "--data", "comma.csv", "--decimal", ",",
                                 "--delimiter", ";"])
    assert a.exit_code == 0 and b.exit_code == 0, (a.output, b.output)

    def numbers(text):  # the table's numbers, without the file name and the fit time
        lines = [ln.split() for ln in text.splitlines() if ln.split()[:2] == ["1", "pi"]]
        return lines[0][:7]  # rank, family, params, held rms/max, fit rms/max

    assert numbers(a.stdout) == numbers(b.stdout)
    assert float(numbers(a.stdout)[3]) > 0.0  # a real held-out error was printed
