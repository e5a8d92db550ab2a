"""The report builder: validate, run, render, stage and move every chosen section into place.

``build("reports", sections=["dea"])`` does, in order:

1. resolve the sections in :data:`hystctl.report.SECTIONS` (an unknown name lists the
   registered ones) and validate **every** spec of **every** chosen section: nothing runs if
   one is invalid;
2. per section, run its experiments through :func:`hystctl.engine.track.run_spec` (``track``) and
   :func:`hystctl.engine.track.identify_spec` (``identify``) into ``<staging>/runs/<experiment>/``;
3. :func:`~hystctl.report.render.render` its tables and figures from those run folders alone
   and write its part of the index, ``<staging>/index.md``;
4. move the staging folder into place as ``<out>/<section>/`` and regenerate
   ``<out>/README.md`` from the parts of all sections on disk.

Each section is built in a hidden staging folder next to its destination. On any failure,
Ctrl-C included, the previous ``<out>/<section>/`` is left untouched, the partial build is moved
to ``<out>/<section>.incomplete/`` with an ``INCOMPLETE.md`` saying which experiment failed and
why, and the error propagates (the CLI prints it and exits non-zero). Sections finished before
the failure stay finished. Nothing half-built ever looks complete.

Progress goes through the ``progress`` callable (one short line per step); nothing here prints.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import pandas as pd

from hystctl.errors import HystctlError, InputError, RunError
from hystctl.report.index import PART_FILE, write_index
from hystctl.report.render import render
from hystctl.report.section import ExperimentDef, Section

__all__ = ["BuildInterrupted", "registered_sections", "resolve_sections", "run_experiments",
           "build"]

#: the only status of a finished run (hystctl.rundir.folder: RUNNING -> COMPLETED | FAILED |
# INTERRUPTED)
_DONE_STATUS = "COMPLETED"

Progress = Callable[[str], None] | None


class BuildInterrupted(KeyboardInterrupt):
    """Ctrl-C during a build: ``incomplete`` is where the partial section was put aside."""

    def __init__(self, incomplete: Path) -> None:
        super().__init__(str(incomplete))
        self.incomplete = incomplete


def registered_sections() -> list[tuple[str, str]]:
    """``(name, summary)`` of every registered section, in build order."""
    from hystctl.report import SECTIONS
    return [(k, SECTIONS[k].summary) for k in SECTIONS]


def resolve_sections(names: Sequence[str] | None = None) -> list[Section]:
    """The registered sections called ``names`` (all of them when ``None``), in that order.

    Raises
    ------
    InputError
        An unknown name (the message lists the registered sections; exit code 2).
    """
    from hystctl.report import SECTIONS
    wanted = list(SECTIONS) if not names else list(dict.fromkeys(names))
    out = []
    for name in wanted:
        if name not in SECTIONS:
            raise InputError(f"--section: unknown report section {name!r}; registered: "
                             f"{', '.join(SECTIONS) or '(none)'}")
        section = SECTIONS.get(name)
        if not isinstance(section, Section):
            raise InputError(f"report section {name!r}: {SECTIONS[name].target} is not a "
                             "hystctl.report.section.Section")
        section.check()
        out.append(section)
    return out


# -- running -------------------------------------------------------------------------------
def _fail(section: str, name: str, spec: Path, exc: BaseException) -> HystctlError:
    """The error of experiment ``name``, naming it and its spec, keeping the exit code."""
    where = f"report: section {section!r}, experiment {name!r} ({spec}) failed"
    if isinstance(exc, HystctlError):
        cls = type(exc)
        msg = f"{where}: {exc.message}"
        try:
            return cls(msg, exit_code=exc.exit_code)
        except TypeError:  # a subclass with its own signature
            return RunError(msg, exit_code=exc.exit_code)
    return RunError(f"{where}: {type(exc).__name__}: {exc}")


def _failed_runs(summary: pd.DataFrame, folder: Path) -> list[str]:
    """``"run (STATUS: why)"`` of every run of ``summary`` that did not complete."""
    if "status" not in summary.columns:
        return []
    bad = summary[summary["status"].astype(str).str.upper() != _DONE_STATUS]
    out = []
    for _, row in bad.iterrows():
        why = ""
        meta = folder / str(row["run"]) / "meta.json"
        if meta.is_file():
            try:
                why = str(json.loads(meta.read_text(encoding="utf-8")).get("error") or "")
            except ValueError:
                pass
        if not why and "error" in row and isinstance(row["error"], str):
            why = row["error"]
        out.append(f"{row['run']} ({row['status']}{': ' + why if why else ''})")
    return out


def _specs(section: Section, experiments_dir: Path, only: Sequence[str] | None
           ) -> list[tuple[ExperimentDef, Path]]:
    """Every spec of ``section`` (or of ``only``), validated: nothing has run yet."""
    from hystctl.spec.load import load_spec

    out = []
    for e in section.experiments:
        if only is not None and e.name not in only:
            continue
        path = experiments_dir / e.spec
        if not path.is_file():
            raise InputError(f"report: section {section.name!r}, experiment {e.name!r}: "
                             f"spec {path} not found")
        try:
            load_spec(path)
        except Exception as exc:  # noqa: BLE001 - reported with the experiment's name
            raise _fail(section.name, e.name, path, exc) from exc
        out.append((e, path))
    return out


def _run_one(section: Section, e: ExperimentDef, path: Path, out: Path, jobs: int | None
             ) -> None:
    from hystctl.engine.track import identify_spec, run_spec

    try:
        if e.how == "identify":
            out.mkdir(parents=True, exist_ok=True)
            _store_identification(identify_spec(path, out), out)
        else:
            summary = run_spec(path, out, jobs=jobs)
            bad = _failed_runs(summary, out)
            if bad:
                raise RunError(f"{len(bad)} run(s) failed: " + "; ".join(bad))
    except Exception as exc:  # noqa: BLE001
        raise _fail(section.name, e.name, path, exc) from exc


def _store_identification(result, out: Path) -> None:
    """The model file and fit summary of ``identify_spec``'s result, where it wrote none."""
    if not (out / "model.yaml").is_file():
        from hystctl.files.modelfile import save_model

        save_model(result.model_, out / "model.yaml")
    if not (out / "fit.json").is_file():
        (out / "fit.json").write_text(json.dumps(result.to_dict(), indent=2, sort_keys=True),
                                      encoding="utf-8")


def run_experiments(
    section: Section,
    runs_dir: str | Path,
    *,
    experiments_dir: str | Path | None = None,
    jobs: int | None = 1,
    progress: Progress = None,
    only: Sequence[str] | None = None,
) -> dict[str, float]:
    """Validate, then run the experiments of ``section`` into ``runs_dir/<name>/``.

    Parameters
    ----------
    section : Section
    runs_dir : path
        Where the run folders go.
    experiments_dir : path, optional
        Spec folder (default :meth:`Section.experiments_dir`).
    jobs : int or None
        Worker processes per experiment (passed to ``run_spec``; ``None``: all cores).
    progress : callable, optional
        Called with a short line per experiment.
    only : sequence of str, optional
        Run only these experiments (e.g. :meth:`Section.table_experiments`).

    Returns
    -------
    dict
        Seconds per experiment.

    Raises
    ------
    SpecError, RunError, InputError, ...
        The first failure, its message naming the section, the experiment and its spec.
    """
    exp_dir = Path(experiments_dir) if experiments_dir is not None else section.experiments_dir()
    specs = _specs(section, exp_dir, only)
    return _run_all(section, specs, Path(runs_dir), jobs, progress)


def _run_all(section, specs, runs_dir: Path, jobs, progress) -> dict[str, float]:
    seconds = {}
    for e, path in specs:
        t0 = time.perf_counter()
        _run_one(section, e, path, runs_dir / e.name, jobs)
        seconds[e.name] = time.perf_counter() - t0
        if progress:
            progress(f"{section.name}: {e.name}: {seconds[e.name]:.1f} s")
    return seconds


# -- building ------------------------------------------------------------------------------
def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-", delete=True)
        probe.close()
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write there ({exc.strerror or exc})") from exc


def _keep_incomplete(staging: Path, out: Path, name: str, exc: BaseException) -> Path:
    """Move a failed build to ``out/<name>.incomplete`` with a note saying why."""
    target = out / f"{name}.incomplete"
    why = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc)
    try:
        shutil.rmtree(target, ignore_errors=True)
        os.replace(staging, target)
        (target / "INCOMPLETE.md").write_text(
            "# INCOMPLETE: this report build failed\n\n"
            f"{why}\n\nNothing here is a finished report; the last complete one (if any) is "
            f"in `../{name}/`.\n",
            encoding="utf-8",
        )
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _move_into_place(staging: Path, out: Path, name: str) -> Path:
    final = out / name
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{name}-old-", dir=out))
        os.replace(final, old / name)
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(out / f"{name}.incomplete", ignore_errors=True)
    return final


def _staging(prefix: str, out: Path) -> Path:
    """A new folder in ``out`` to build a section in, renamed into place when done; with the
    mode of a folder made under the umask (``tempfile.mkdtemp`` makes 0700: the published
    ``reports/dea/`` would be readable by its owner alone)."""
    staging = Path(tempfile.mkdtemp(prefix=prefix, dir=out))
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)
    return staging


def _build_section(section: Section, specs, out: Path, *, jobs, figures: bool,
                   progress: Progress) -> Path:
    staging = _staging(f".{section.name}-building-", out)
    t_start = time.perf_counter()
    try:
        _run_all(section, specs, staging / "runs", jobs, progress)
        result = render(section, staging / "runs", staging, figures=figures, jobs=jobs)
        if progress:
            progress(f"{section.name}: tables: {result.seconds['tables']:.1f} s"
                     + (f", figures: {result.seconds['figures']:.1f} s" if figures else ""))
        # links in the part point at the final folder, where the files will be
        result.folder = out / section.name
        part = section.index_part(result, base=out)
        (staging / PART_FILE).write_text(part, encoding="utf-8")
    except KeyboardInterrupt as exc:
        raise BuildInterrupted(_keep_incomplete(staging, out, section.name, exc)) from None
    except BaseException as exc:
        _keep_incomplete(staging, out, section.name, exc)
        raise
    final = _move_into_place(staging, out, section.name)
    if progress:
        progress(f"{section.name}: written to {final} ({time.perf_counter() - t_start:.1f} s)")
    return final


def build(
    out_dir: str | Path = "reports",
    *,
    sections: Sequence[str] | None = None,
    experiments_dirs: Mapping[str, str | Path] | None = None,
    jobs: int | None = 1,
    figures: bool = True,
    progress: Progress = None,
) -> dict[str, Path]:
    """Build the chosen report sections into ``out_dir/<section>/`` and ``out_dir/README.md``.

    Parameters
    ----------
    out_dir : path
        Report folder (created if needed).
    sections : sequence of str, optional
        Section names (default: every registered section, in registry order).
    experiments_dirs : mapping, optional
        ``{section: spec folder}`` overriding :meth:`Section.experiments_dir`.
    jobs : int or None
        Worker processes for the runs and the figures. Default 1: the DEA runs take about
        2 s of CPU once compiled, less than starting worker processes costs (measured: warm
        15 s serial against 23-33 s with two workers on a busy 2-core machine); ``None`` uses
        every core.
    figures : bool
        Draw the figures.
    progress : callable, optional
        Receives one line per step.

    Returns
    -------
    dict
        ``{section name: finished folder}``.

    Raises
    ------
    InputError
        Unknown section, or ``out_dir`` cannot be written (exit code 2).
    SpecError, RunError, DataError
        An experiment failed; the message names it. That section's folder is left as it was
        and its partial build is in ``out_dir/<section>.incomplete/``.
    BuildInterrupted
        Ctrl-C (a :class:`KeyboardInterrupt`); ``.incomplete`` says where the partial build is.
    """
    chosen = resolve_sections(sections)
    out = Path(out_dir)
    _writable(out)
    dirs = dict(experiments_dirs or {})
    specs = {}
    for s in chosen:
        try:
            specs[s.name] = _specs(s, Path(dirs.get(s.name) or s.experiments_dir()), None)
        except BaseException as exc:
            # nothing has run; the note still says why this section was not built
            staging = _staging(f".{s.name}-building-", out)
            _keep_incomplete(staging, out, s.name, exc)
            raise
    done = {}
    for s in chosen:
        done[s.name] = _build_section(s, specs[s.name], out, jobs=jobs, figures=figures,
                                      progress=progress)
        # after each section, so a later failure keeps the finished ones in the index
        write_index(out, registered_sections())
    return done
