"""A run's folder as the sink of the run engine (:class:`hystctl.engine.run.Sink`).

``DIR/<run>/meta.json`` goes RUNNING -> COMPLETED, FAILED or INTERRUPTED with the reason and
the rows on disk (:func:`hystctl.rundir.folder.finish_meta`); ``data.csv`` is written in whole
chunks (:class:`hystctl.rundir.folder.DataWriter`), so a failure or a stop keeps every row
computed before it; a side table (``ilc_table.csv``, ``learning.csv``, ``prediction.csv``) is
a file of its own beside it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hystctl.rundir.folder import DataWriter, finish_meta, write_meta
from hystctl.safeio import io_errors

__all__ = ["RunFolder"]


class RunFolder:
    """The sink that writes one run into ``folder`` (module docstring).

    Parameters
    ----------
    folder : Path
        The run's folder (created when the run opens).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._writer: DataWriter | None = None

    @property
    def rows(self) -> int:
        """Whole rows of ``data.csv`` written."""
        return self._writer.rows if self._writer is not None else 0

    def open(self, meta: dict[str, Any]) -> None:
        with io_errors(self.folder, "create the run folder"):
            self.folder.mkdir(parents=True, exist_ok=True)
        write_meta(self.folder, meta)

    def start(self, meta: dict[str, Any], columns: tuple[str, ...]) -> None:
        write_meta(self.folder, meta)  # the parts recorded, and room for the end on a full disk
        self._writer = DataWriter(self.folder / "data.csv", columns)

    def append(self, block: dict[str, np.ndarray]) -> None:
        self._writer.append(block)

    def table(self, name: str, columns: dict[str, np.ndarray], step: int | None = None
              ) -> bool:
        n = len(next(iter(columns.values()))) if columns else 0
        step = max(1, int(step)) if step else max(n, 1)
        with DataWriter(self.folder / name, tuple(columns)) as w:
            for a in range(0, n, step):  # by chunks: the formatting buffer stays small
                w.append({k: v[a:a + step] for k, v in columns.items()})
        return True

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()

    def finish(self, meta: dict[str, Any], status: str, reason: str | None,
               duration_s: float) -> None:
        finish_meta(self.folder, meta, status, reason=reason, samples=self.rows,
                    duration_s=duration_s)
