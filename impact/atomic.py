"""Atomic output files: write to a temporary file, then rename.

A failure or Ctrl-C while writing leaves no partial output behind.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from impact.errors import OutputExistsError


def check_writable(path: Path, force: bool) -> None:
    """Refuse an existing ``path`` unless ``force``; make sure its folder exists."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists already; pass --force to overwrite it")
    if not path.parent.exists():
        raise OutputExistsError(f"folder {path.parent} does not exist; create it first")


@contextlib.contextmanager
def atomic_path(path: Path | str, force: bool = False, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file (or folder, if the writer makes one) is removed when the
    block raises, so no partial output survives.
    """
    path = Path(path)
    check_writable(path, force)
    fd, tmp_name = tempfile.mkstemp(prefix=f".impact-tmp-{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()  # the writer creates it (some writers refuse an existing file)
    try:
        yield tmp
        if path.is_dir() and force:
            import shutil

            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        if tmp.is_dir():
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def write_bytes_atomic(path: Path | str, data: bytes, force: bool = False) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, force) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: Path | str, text: str, force: bool = False) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"), force)
