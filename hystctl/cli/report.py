"""``hystctl report``: the papers' tables and figures, one section per paper."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from hystctl.cli.app import app, console, handle_errors, print_error
from hystctl.registry import SECTIONS

__all__ = ["report"]


@app.command()
@handle_errors
def report(
    section: Annotated[
        list[str] | None,
        typer.Option("--section", metavar="NAME",
                     help="Build only this section (repeatable); registered: "
                     f"{', '.join(SECTIONS)}. Default: all, in that order."),
    ] = None,
    out: Annotated[
        Path,
        typer.Option("--out", help="Report folder: writes OUT/NAME/ per section and OUT/README.md.",
                     file_okay=False),
    ] = Path("reports"),
    jobs: Annotated[
        int,
        typer.Option("--jobs", min=1, help="Worker processes for the runs and figures (default "
                     "1: the runs take seconds, starting workers costs more)."),
    ] = 1,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress lines (CI).")] = False,
) -> None:
    """Regenerate the papers' tables and figures on the simulated twins.

    Per section (`dea`: the DEA paper), runs its experiments (`experiments/<section>/`), then
    writes `OUT/<section>/`: the paper's tables beside ours (CSV, Markdown, LaTeX), its
    figures (PNG and PDF) and its part of the index; `OUT/README.md` is recomposed from the
    parts of every section on disk. Each section is built in a staging folder and moved into
    place at the end: if an experiment fails, the message names it, `OUT/<section>/` is left
    as it was, the partial build is in `OUT/<section>.incomplete/`, and the exit code is
    non-zero.
    """
    from hystctl.report.build import build

    con = console()
    try:
        done = build(out, sections=section, jobs=jobs,
                     progress=None if quiet else (lambda line: con.print(line)))
    except KeyboardInterrupt as exc:
        where = getattr(exc, "incomplete", None)
        print_error("interrupted: the sections built before are complete; "
                    + (f"the partial build is in {where}" if where else "nothing was changed"))
        raise typer.Exit(130) from None
    con.print(f"wrote {', '.join(str(p) for p in done.values())} and {out / 'README.md'}")
