"""Atomic output folders (rosbag2 writes a folder, not a file).

The writer works inside a hidden staging folder beside the output; the
finished result is renamed onto the output, so a failure or Ctrl-C leaves no
partial log. The result keeps its final name inside the staging folder, so
files that are named after it (``<name>.mcap`` in a rosbag2 folder) are right.
An existing folder is replaced only when it is a rosbag2 log written by impact
(see :mod:`impact.atomic`); anything else in its place is refused.
"""
from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from impact.atomic import Outputs, check_output


@contextlib.contextmanager
def atomic_output(path: Path | str, force: bool = False) -> Iterator[Path]:
    """Yield ``<staging folder>/<name>`` to write a file or folder; move it onto ``path`` on success."""
    path = Path(path)
    outputs = Outputs({"output": check_output(path, force, folder=True)}, force)
    with outputs.staged() as stage:
        yield stage[path]
