"""The generated reference pages (docs/cli.md, docs/spec.md) are what the code says today.

Every command's options and every spec field are read from the code by
``scripts/make_reference.py``; a new option or field that is not in the pages fails here, with
the command that regenerates them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_reference_pages_are_current():
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_reference.py"),
                          "--check"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_every_option_of_every_command_is_in_the_command_reference():
    # independent of the generator: what `hystctl COMMAND --help` lists
    import click
    import typer

    from hystctl.cli import app

    page = (ROOT / "docs" / "cli.md").read_text()
    group = typer.main.get_command(app)
    ctx = click.Context(group, info_name="hystctl")
    for name in group.list_commands(ctx):
        assert f"## hystctl {name}\n" in page, name
        for p in group.get_command(ctx, name).params:
            for opt in getattr(p, "opts", []):
                if opt.startswith("--") and opt != "--help":
                    assert f"`{opt}`" in page, (name, opt)
