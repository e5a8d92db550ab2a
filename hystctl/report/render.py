"""Render one report section from finished run folders: its tables and its figures.

:func:`render` reads nothing but the run folders (:class:`~hystctl.report.rundata.RunSet`),
so a report can be redrawn from kept runs without running anything. Figures are independent
of each other; with ``jobs`` > 1 they are dealt to worker processes, costliest first.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

from hystctl.report.rundata import RunSet
from hystctl.report.section import FigureResult, Section, SectionResult
from hystctl.report.tables import write_table

__all__ = ["render", "draw_figures"]


def render(section: Section, runs_dir: str | Path, dest: str | Path, *, figures: bool = True,
           jobs: int | None = 1) -> SectionResult:
    """Write a section's tables and figures from finished run folders.

    Parameters
    ----------
    section : Section
    runs_dir : path
        Folder with one sub-folder per experiment (:mod:`hystctl.report.rundata`).
    dest : path
        Existing folder for ``<table>.csv/md/tex`` and ``<figure>.png/pdf``.
    figures : bool
        Draw the figures (tables only when false; used by the golden test).
    jobs : int or None
        Worker processes for the figures (default 1: in this process; ``None``: all cores).

    Returns
    -------
    SectionResult

    Raises
    ------
    DataError
        A run folder a table needs is missing or incomplete.
    """
    runs = RunSet(runs_dir)
    dest = Path(dest)
    result = SectionResult(section, dest, runs)
    t0 = time.perf_counter()
    for t in section.tables:
        frame = t.build(runs)
        result.tables[t.stem] = frame
        result.files[t.stem] = write_table(frame, dest, t.stem, t.display(frame))
    result.seconds["tables"] = time.perf_counter() - t0
    if figures:
        t0 = time.perf_counter()
        result.figures = draw_figures(section, Path(runs_dir), dest, jobs=jobs)
        result.seconds["figures"] = time.perf_counter() - t0
    return result


def _draw_and_save(section: Section, stems: Sequence[str], runs_dir: Path, dest: Path
                   ) -> dict[str, FigureResult]:
    """Draw and save some figures (also the body of a worker process: reads its own data)."""
    from hystctl.report.figure import save

    runs = RunSet(runs_dir)
    out = {}
    for fd in section.figures:
        if fd.stem not in stems:
            continue
        drawn = fd.draw(runs)
        if drawn is None:
            continue
        caption = fd.caption_for(drawn.info)
        files = save(drawn, dest, fd.stem)
        out[fd.stem] = FigureResult(fd.stem, fd.label, caption, files["png"], files["pdf"])
    return out


def draw_figures(section: Section, runs_dir: Path, dest: Path, *, jobs: int | None = 1
                 ) -> dict[str, FigureResult]:
    """All figures of ``section`` (in its order); with ``jobs`` > 1 over worker processes."""
    stems = [f.stem for f in section.figures]
    n = min(len(stems), jobs if jobs is not None else (os.cpu_count() or 1))
    if n <= 1:
        return _draw_and_save(section, stems, runs_dir, dest)
    from joblib import Parallel, delayed

    # the costliest figures first, dealt round-robin so the workers finish together
    ordered = [f.stem for f in sorted(section.figures, key=lambda f: -f.cost)]
    parts = [ordered[k::n] for k in range(n)]
    results = Parallel(n_jobs=n, backend="loky")(
        delayed(_draw_and_save)(section, p, runs_dir, dest) for p in parts
    )
    merged = {k: v for r in results for k, v in r.items()}
    return {s: merged[s] for s in stems if s in merged}
