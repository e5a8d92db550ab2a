"""Draw and save the figures of what a command produced: run folders, experiments, models.

The one entry point behind ``track``'s and ``identify``'s default figures and ``hystctl plot``:
each function reads the files a command wrote (never the command's memory), draws with the
figure modules of :mod:`hystctl.report` and saves PNG + PDF beside the data
(:func:`hystctl.report.figure.save`). A figure that cannot be drawn from a folder (a run that
failed before its first row) is skipped and named in the returned list, never an error that
would lose the command's result.

=================================  ============================================================
what                               files
=================================  ============================================================
a run folder                       ``run.png/.pdf`` (:func:`run_figure`); with
                                   ``learning.csv`` also ``learning.png/.pdf``
an experiment folder               ``summary.png/.pdf`` (e_rms, e_m against frequency) and
                                   every run folder's figures
a model file and its data          ``<model>.png/.pdf`` beside the model file
                                   (:func:`~hystctl.report.fit_figures.fit_figure`)
=================================  ============================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hystctl.errors import HystctlError

__all__ = ["Drew", "draw_run", "draw_experiment", "draw_model", "draw_path"]


@dataclass
class Drew:
    """What was drawn: the files written and what was skipped, with why."""

    files: list[Path] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)

    def extend(self, other: Drew) -> None:
        self.files.extend(other.files)
        self.skipped.extend(other.skipped)


def _save(drawn, dest: Path, stem: str) -> list[Path]:
    from hystctl.report.figure import save

    paths = save(drawn, dest, stem)
    return [paths["png"], paths["pdf"]]


def draw_run(folder: str | Path) -> Drew:
    """``run.png/.pdf`` (and ``learning.png/.pdf``) in one run folder."""
    from hystctl.report.run_figures import run_figure

    folder = Path(folder)
    out = Drew()
    try:
        out.files += _save(run_figure(folder), folder, "run")
    except HystctlError as exc:
        out.skipped.append((folder, exc.message))
    if (folder / "learning.csv").is_file() and (folder / "ilc_table.csv").is_file():
        from hystctl.report.learning import learning_figure

        out.files += _save(learning_figure(folder), folder, "learning")
    return out


def draw_experiment(folder: str | Path, *, runs: bool = True) -> Drew:
    """``summary.png/.pdf`` of an experiment folder and (with ``runs``) every run's figures."""
    import json

    from hystctl.report.run_figures import experiment_figure

    folder = Path(folder)
    out = Drew()
    source = ""
    for meta in sorted(folder.glob("*/meta.json")):
        try:
            source = str(json.loads(meta.read_text()).get("source", ""))
        except (OSError, ValueError):
            continue
        break
    out.files += _save(experiment_figure(folder, source=source), folder, "summary")
    if runs:
        for sub in sorted(p for p in folder.iterdir() if (p / "meta.json").is_file()
                          and (p / "data.csv").is_file() and not (p / "model.yaml").is_file()):
            out.extend(draw_run(sub))
    return out


def draw_model(model_file: str | Path, records, *, dest: str | Path | None = None) -> Drew:
    """``<model>.png/.pdf``: the model against its recordings (:func:`fit_figure`).

    Parameters
    ----------
    model_file : path
        The model file (its stem names the figure; it is drawn beside it unless ``dest``).
    records : sequence of FitRecord
        The identification and held-out recordings, in the model's input and output units.
    """
    from hystctl.files.modelfile import load_model
    from hystctl.report.fit_figures import fit_figure

    model_file = Path(model_file)
    model = load_model(model_file)
    dest = Path(dest) if dest is not None else model_file.parent
    return Drew(files=_save(fit_figure(model, records, source=str(model_file)), dest,
                            model_file.stem))


def draw_path(path: str | Path) -> Drew:
    """Redraw what ``path`` holds: an experiment folder, a folder of experiments, a run folder.

    A model file needs its data (:func:`draw_model`).
    """
    from hystctl.errors import InputError

    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    if p.is_dir() and (p / "summary.csv").is_file():
        return draw_experiment(p)
    if p.is_dir() and (p / "data.csv").is_file():
        return draw_run(p)
    if p.is_dir():
        subs = sorted(q for q in p.iterdir() if (q / "summary.csv").is_file())
        if subs:
            out = Drew()
            for q in subs:
                out.extend(draw_experiment(q))
            return out
        if (p / "compare.csv").is_file():
            raise InputError(f"{p}: a comparison folder: its loops.png is drawn by hystctl "
                             "compare from the recording; redraw a model of it with hystctl plot "
                             f"{p}/models/KIND.yaml --data FILE --input COL --output COL")
    raise InputError(f"{p}: not a run folder (data.csv + meta.json), an experiment folder "
                     "(summary.csv) or a model file; a model file needs --data")
