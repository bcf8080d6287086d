"""Atomic output folders (rosbag2 writes a folder, not a file).

The writer works inside a hidden temporary folder beside the output; the
finished result is renamed onto the output, so a failure or Ctrl-C leaves no
partial log. The result keeps its final name inside the temporary folder, so
files that are named after it (``<name>.mcap`` in a rosbag2 folder) are right.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from impact.atomic import check_writable


@contextlib.contextmanager
def atomic_output(path: Path | str, force: bool = False) -> Iterator[Path]:
    """Yield ``<tmpdir>/<name>`` to write a file or folder; move it onto ``path`` on success."""
    path = Path(path)
    check_writable(path, force)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".impact-tmp-{path.name}.", dir=path.parent))
    try:
        target = tmpdir / path.name
        yield target
        if not target.exists():
            raise FileNotFoundError(f"the writer produced no {target}")
        if path.exists():  # only reachable with force (check_writable)
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        os.replace(target, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
