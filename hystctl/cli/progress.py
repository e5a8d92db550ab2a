"""A rich progress bar for long commands (the runner reports, the CLI draws)."""

from __future__ import annotations

__all__ = ["SampleBar"]


class SampleBar:
    """A bar over samples on stderr; call it as ``bar(samples, total, label)``.

    Usable as a context manager; it starts on the first call, so a command that fails before
    any sample runs draws nothing.
    """

    def __init__(self, name: str) -> None:
        self._name = name
        self._progress = None
        self._task = None

    def __call__(self, samples: int, total: int, label: str) -> None:
        if self._progress is None:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), TaskProgressColumn(),
                TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[last]}"),
                console=Console(stderr=True), transient=False,
            )
            self._progress.start()
            self._task = self._progress.add_task(self._name, total=total, last="")
        self._progress.update(self._task, advance=samples, last=label)

    def close(self) -> None:
        """Stop drawing (idempotent)."""
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def __enter__(self) -> SampleBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
