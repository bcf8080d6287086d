"""Progress of a build, reported through an object the caller passes in (the CLI owns the console).

:class:`BuildProgress` is what :func:`impact.tables.build.build_table` calls; :class:`RichProgress` is a
rich progress bar (samples, rate, time left) on a console the caller gives.
"""
from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any, Protocol

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


class BuildProgress(Protocol):
    """Receives a build's progress in MPC solves (samples)."""

    def start(self, description: str, total: int, done: int) -> None:
        """The build starts: ``total`` samples, ``done`` of them resumed from earlier chunks."""

    def advance(self, samples: int) -> None:
        """``samples`` more samples were solved."""

    def stop(self) -> None:
        """The build ended (finished, stopped or failed)."""


@contextlib.contextmanager
def reporting(progress: BuildProgress | None, description: str, total: int,
              done: int) -> Iterator[Callable[[int], None]]:
    """``advance(samples)`` for the block: ``progress``'s, or one that does nothing without it."""
    if progress is None:
        yield lambda n: None
        return
    progress.start(description, total, done)
    try:
        yield progress.advance
    finally:
        progress.stop()


class RichProgress:
    """A rich progress bar on ``console`` (the CLI passes its stderr console)."""

    def __init__(self, console: Any) -> None:
        self.console = console
        self._bar: Any = None
        self._task: Any = None
        self._done = self._first = 0
        self._t0 = 0.0

    def start(self, description: str, total: int, done: int) -> None:
        self._bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} solves/s"), TimeElapsedColumn(), TextColumn("left"),
            TimeRemainingColumn(), console=self.console, transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(description, total=total, completed=done, rate="-")
        self._t0, self._done, self._first = time.perf_counter(), done, done

    def advance(self, samples: int) -> None:
        self._done += samples
        elapsed = time.perf_counter() - self._t0
        rate = f"{(self._done - self._first) / elapsed:.0f}" if elapsed > 0 else "-"
        self._bar.update(self._task, completed=self._done, rate=rate)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
