"""``hystctl track`` of a Monte-Carlo study (a spec with ``variations:``).

:func:`track_study` is what ``track`` calls for such a spec: it picks the backend
(``--jobs``, ``--scheduler``; :mod:`hystctl.engine.backends`), runs :func:`hystctl.engine.study.
run_study` and prints the study's table (the percentiles of e_rms and e_m per run).
"""

from __future__ import annotations

from pathlib import Path

from hystctl.cli.app import console

__all__ = ["track_study", "study_line"]


def study_line(loaded) -> str:
    """``"a study of 200 variations x 1 run(s) (seed 7) drawing creep_fraction, ..."``."""
    var = loaded.variations
    names = ", ".join(d.path.removeprefix("plant.params.") for d in var.draws)
    return (f"a study of {var.n:,} variations x {len(loaded.runs)} run(s) (seed {var.seed}) "
            f"drawing {names}")


def track_study(loaded, out: Path, *, jobs: int | None, scheduler: str | None,
                timeout: float, force: bool, resume: bool, quiet: bool) -> None:
    """Run the study, print its table, raise :class:`~hystctl.errors.RunError` (exit 1) when a
    variation did not complete."""
    from hystctl.cli.app import exit_interrupted, print_note, stoppable
    from hystctl.cli.progress import SampleBar
    from hystctl.engine.backends import backend_for
    from hystctl.engine.study import run_study
    from hystctl.errors import RunError
    from hystctl.report.montecarlo import save_bands

    tasks = len(loaded.runs) * loaded.variations.n
    backend = backend_for(jobs, scheduler, tasks=tasks, timeout=timeout)
    try:
        with stoppable(), SampleBar(Path(loaded.path).stem) as bar:
            study = run_study(loaded, out, backend, force=force, resume=resume,
                              on_progress=None if quiet else bar, on_note=print_note,
                              draw=save_bands)
    except KeyboardInterrupt as exc:
        raise exit_interrupted(exc, "the finished variations are in summary.csv (--resume "
                               f"runs the others); {out}") from None
    con = console()
    if not quiet:
        from rich.table import Table

        t = Table(title=f"{loaded.path}: {study_line(loaded)}; e_rms and e_m in %",
                  title_justify="left")
        for name in ("run", "ok", "failed", "e_rms p5", "p50", "p95", "worst", "e_m p50",
                     "worst"):
            t.add_column(name, justify="left" if name == "run" else "right")
        for r in study.table.to_dict("records"):
            t.add_row(str(r["run"]), str(r["completed"]), str(r["failed"]),
                      *(f"{r[k]:.3g}" for k in ("e_rms_pct_p5", "e_rms_pct_p50",
                                                 "e_rms_pct_p95", "e_rms_pct_worst",
                                                 "e_m_pct_p50", "e_m_pct_worst")))
        con.print(t)
    rate = (f", {study.ran / study.seconds:.0f} runs/s" if study.ran and study.seconds
            else "")
    con.print(f"wrote {out / 'summary.csv'} ({len(study.summary)} variation runs, "
              f"{study.ran} run now), {out / 'study.csv'}"
              + (f", {study.figure['png']}" if study.figure else "")
              + f"; {study.backend}{rate}")
    bad = study.failed
    if bad:
        errs = dict(zip(study.summary["run"].astype(str), study.summary["error"], strict=True))
        lines = [f"  {r}: {errs.get(r) or 'failed'}" for r in bad[:10]]
        more = f"\n  ... and {len(bad) - 10} more (summary.csv)" if len(bad) > 10 else ""
        raise RunError(f"{len(bad)} variation(s) did not complete:\n" + "\n".join(lines) + more)
