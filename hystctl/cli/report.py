"""``hystctl report``: the papers' tables and figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import app, console, handle_errors, print_error

__all__ = ["report"]


@app.command()
@handle_errors
def report(
    out: Annotated[
        Path,
        typer.Option("--out", help="Report folder: writes OUT/dea/ and OUT/README.md.",
                     file_okay=False),
    ] = Path("reports"),
    jobs: Annotated[
        int,
        typer.Option("--jobs", min=1, help="Worker processes for the runs and figures (default "
                     "1: the runs take seconds, starting workers costs more)."),
    ] = 1,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress lines (CI).")] = False,
) -> None:
    """Regenerate the DEA paper's tables and figures on the simulated twin.

    Runs the experiments of `experiments/dea/` (identification, sweep, staircase, tracking,
    PI only, creep), then writes `OUT/dea/`: Table I and Table II beside the paper's numbers
    (CSV, Markdown, LaTeX), Figs. 4, 5, 8, 10, 12, 13, 14 (PNG and PDF), and the index
    `OUT/README.md`. Built in a staging folder and moved into place at the end: if an
    experiment fails, the message names it, `OUT/dea/` is left as it was, the partial build is
    in `OUT/dea.incomplete/`, and the exit code is non-zero.
    """
    from hystctl.report.dea import build_report

    con = console()
    try:
        final = build_report(out, quiet=quiet, jobs=jobs,
                             progress=None if quiet else (lambda line: con.print(line)))
    except KeyboardInterrupt:
        print_error(f"interrupted: {out / 'dea'} is unchanged; the partial build is in "
                    f"{out / 'dea.incomplete'}")
        raise typer.Exit(130) from None
    con.print(f"wrote {final} and {out / 'README.md'}")
