"""A report section: one paper's experiments, tables, figures and part of the index.

A section *declares* what it needs and how it is drawn; :mod:`hystctl.report.build` does the
rest (validate the specs, run them, render, stage, move into place) the same way for every
section. A section is registered once in :data:`hystctl.report.SECTIONS` as an instance
(``"hystctl.report.dea:SECTION"``).

=====================  ========================================================================
:class:`ExperimentDef`  one spec file and how it is run (``track`` or ``identify``)
:class:`TableDef`       a table: run folders -> tidy frame (CSV) -> display blocks (MD, LaTeX)
:class:`FigureDef`      a figure: run folders -> :class:`~hystctl.report.figure.Drawn`
:class:`Section`        the base: the declarations above and the hook :meth:`Section.index_part`
:class:`SectionResult`  what was rendered, handed to the index hook
=====================  ========================================================================

Everything a table, a figure or the index states is computed from the run folders
(:class:`~hystctl.report.rundata.RunSet`) or the tables; a section's published numbers are
constants of its own ``paper`` module.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from hystctl.errors import DataError
from hystctl.report.rundata import RunSet
from hystctl.report.tables import Block

__all__ = ["HOW", "ExperimentDef", "TableDef", "FigureDef", "FigureResult", "SectionResult",
           "Section", "repo_root"]

#: how an experiment is run: ``hystctl track`` (run_spec) or ``hystctl identify``
HOW = ("track", "identify")


def repo_root() -> Path:
    """The checkout holding the package (``experiments/``, ``docs/`` sit there)."""
    return Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class ExperimentDef:
    """One experiment of a section.

    Attributes
    ----------
    name : str
        Its run folder, ``runs/<name>/``.
    spec : str
        The spec file, relative to the section's experiments folder.
    how : {"track", "identify"}
        ``run_spec`` (a ``summary.csv`` and one folder per run) or ``identify_spec`` (a model
        file, ``fit.json`` and the identification data).
    tables : bool
        Whether a table needs it (the golden check runs only these).
    """

    name: str
    spec: str
    how: str = "track"
    tables: bool = False

    def __post_init__(self) -> None:
        if self.how not in HOW:
            raise ValueError(f"experiment {self.name!r}: how={self.how!r}, not one of {HOW}")


@dataclass(frozen=True)
class TableDef:
    """One table of a section, written as ``<stem>.csv``, ``<stem>.md`` and ``<stem>.tex``.

    Attributes
    ----------
    stem : str
        File name without suffix (``"table2"``).
    build : callable
        ``build(runs: RunSet) -> DataFrame``: the tidy table (the CSV, golden-checked).
    display : callable
        ``display(table: DataFrame) -> list[Block]``: the readable forms.
    golden_keys : tuple of str
        Columns identifying a row for the golden check.
    golden_tolerances : mapping
        ``{column: (atol, rtol)}`` of the golden check (column units).
    """

    stem: str
    build: Callable[[RunSet], pd.DataFrame]
    display: Callable[[pd.DataFrame], list[Block]]
    golden_keys: tuple[str, ...] = ()
    golden_tolerances: Mapping[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class FigureDef:
    """One figure of a section, saved as ``<stem>.png`` and ``<stem>.pdf``.

    Attributes
    ----------
    stem : str
        File name without suffix (``"fig12_combined"``).
    label : str
        The paper's name for it (``"Fig. 12"``).
    caption : str or callable
        Caption template, filled with :attr:`Drawn.info <hystctl.report.figure.Drawn.info>`
        (``"... at {frequency:g} Hz"``), or ``caption(info) -> str`` where parts depend on
        what was drawn: numbers come from what was drawn, never typed in.
    draw : callable
        ``draw(runs: RunSet) -> Drawn | None`` (``None``: its experiment produced no runs).
    cost : float
        Relative drawing time, to deal figures to worker processes evenly.
    """

    stem: str
    label: str
    caption: str | Callable[[dict], str]
    draw: Callable[[RunSet], object]
    cost: float = 1.0

    def caption_for(self, info: dict) -> str:
        """The caption filled from a drawn figure's ``info``."""
        if callable(self.caption):
            return self.caption(info)
        try:
            return self.caption.format(**info)
        except (KeyError, IndexError) as exc:
            raise ValueError(f"figure {self.stem!r}: caption needs {exc} in Drawn.info") from None


@dataclass(frozen=True)
class FigureResult:
    """A saved figure: files and the caption filled from what was drawn."""

    stem: str
    label: str
    caption: str
    png: Path
    pdf: Path


@dataclass
class SectionResult:
    """What the renderer wrote for one section (handed to :meth:`Section.index_part`).

    Attributes
    ----------
    section : Section
    folder : Path
        Where the section's files are (the staging folder while building).
    runs : RunSet
        Its run folders.
    tables : dict
        ``{stem: tidy DataFrame}``.
    files : dict
        ``{stem: {"csv": path, "md": path, "tex": path}}``.
    figures : dict
        ``{stem: FigureResult}`` of the figures drawn (absent: not drawn).
    seconds : dict
        Time per step.
    """

    section: Section
    folder: Path
    runs: RunSet
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    files: dict[str, dict[str, Path]] = field(default_factory=dict)
    figures: dict[str, FigureResult] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


class Section(abc.ABC):
    """Base of a report section (one per paper).

    A subclass sets the class attributes and implements :meth:`_index`.

    Attributes
    ----------
    name : str
        Folder name under the report (``reports/<name>/``) and ``--section`` value.
    title : str
        One line, the heading of its part of the index.
    experiments : tuple of ExperimentDef
        In the order they run (an identification first when others use its data).
    tables : tuple of TableDef
    figures : tuple of FigureDef
    """

    name: str = ""
    title: str = ""
    experiments: tuple[ExperimentDef, ...] = ()
    tables: tuple[TableDef, ...] = ()
    figures: tuple[FigureDef, ...] = ()

    def experiments_dir(self) -> Path:
        """The folder of its spec files (default ``experiments/<name>/`` of the checkout)."""
        return repo_root() / "experiments" / self.name

    def experiment(self, name: str) -> ExperimentDef:
        """The experiment called ``name`` (``KeyError`` when there is none)."""
        for e in self.experiments:
            if e.name == name:
                return e
        raise KeyError(name)

    def table(self, stem: str) -> TableDef:
        """The table written as ``stem`` (``KeyError`` when there is none)."""
        for t in self.tables:
            if t.stem == stem:
                return t
        raise KeyError(stem)

    def table_experiments(self) -> tuple[str, ...]:
        """Names of the experiments the tables need."""
        return tuple(e.name for e in self.experiments if e.tables)

    def check(self) -> None:
        """Raise ``ValueError`` when the declarations are inconsistent (a programming error)."""
        if not self.name or not self.name.isidentifier():
            raise ValueError(f"section name {self.name!r} must be an identifier")
        for what, items, key in (("experiment", self.experiments, "name"),
                                 ("table", self.tables, "stem"),
                                 ("figure", self.figures, "stem")):
            names = [getattr(i, key) for i in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"section {self.name!r}: {what}(s) declared twice: {dup}")

    def index_part(self, result: SectionResult, *, base: Path) -> str:
        """The section's part of ``reports/README.md`` (Markdown, links relative to ``base``).

        Parameters
        ----------
        result : SectionResult
            What was rendered; ``result.folder`` is the section's final folder.
        base : Path
            Folder of the index document.

        Returns
        -------
        str
            Starts with a level-2 heading, ends with a newline.

        Raises
        ------
        DataError
            A table the text needs is missing.
        """
        text = self._index(result, base=Path(base))
        if not text.startswith("## "):
            raise DataError(f"report section {self.name!r}: its index part must start with a "
                            "level-2 heading ('## ...')")
        return text.rstrip("\n") + "\n"

    @abc.abstractmethod
    def _index(self, result: SectionResult, *, base: Path) -> str:
        """The Markdown of the section's part of the index (the hook of :meth:`index_part`)."""
