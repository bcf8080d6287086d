"""The checks an output passes before any work (the rules of :mod:`impact.atomic`, docs/outputs.md).

:func:`check_output` refuses what may not be written (an existing file without ``force``, a
read-only file, a folder that is not impact's own rosbag2 log, an output that is an input, a
folder that cannot be written into) and returns the :class:`OutputTarget` that staging writes.
"""
from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ruamel.yaml import YAML

from impact.errors import OutputError, OutputExistsError

STAGE_PREFIX = ".impact-stage-"
_STORAGE_SUFFIXES = (".mcap", ".db3", ".zstd")  # rosbag2 storage files (a .zstd file holds a compressed one)
_SQLITE_COMPANIONS = ("-shm", "-wal", "-journal")


@dataclass(frozen=True)
class OutputTarget:
    """One output of a command, as checked before any work."""

    given: Path  # as the user wrote it
    target: Path  # where the bytes go: ``given`` with every symlink resolved
    exists: bool  # something (a file, a folder we may replace, a dangling link) is at ``given`` now
    mode: int | None  # permission bits of the file replaced, kept by the new one
    folder: bool  # the writer produces a folder (rosbag2)


def _mode_text(mode: int) -> str:
    return f"{stat.S_IMODE(mode):04o}"


def folder_problem(folder: Path, probe: bool = True) -> str | None:
    """Why nothing can be written into ``folder`` (None when it can); ``probe``: also make and remove a folder."""
    if not folder.exists():
        return f"folder {folder} does not exist; create it first"
    if not folder.is_dir():
        return f"{folder} is not a folder, so nothing can be written inside it; give a path inside a folder"
    mode = folder.stat().st_mode
    if not mode & stat.S_IWUSR or not os.access(folder, os.W_OK | os.X_OK):
        return (f"folder {folder} is read-only (mode {_mode_text(mode)}); make it writable "
                f"(chmod u+w {folder}) or write the output elsewhere")
    if not probe:
        return None
    try:  # the mode bits do not tell everything (read-only mounts, quotas, ACLs)
        probe_dir = tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=folder)
    except OSError as exc:
        return f"cannot write into folder {folder}: {exc.strerror}; write the output elsewhere"
    os.rmdir(probe_dir)
    return None


def check_folder_writable(folder: Path | str) -> None:
    """Raise :class:`OutputError` unless files can be written into ``folder``."""
    problem = folder_problem(Path(folder))
    if problem:
        raise OutputError(problem)


def _resolve(path: Path) -> Path:
    """``path`` with every symlink resolved (the file a write through the link reaches)."""
    target = Path(os.path.realpath(path))
    if target.is_symlink():  # realpath stops inside a loop
        raise OutputError(f"{path} is a symlink loop; remove the link or choose another output path")
    return target


def _rosbag2_folder_of_ours(folder: Path) -> str | None:
    """None when ``folder`` is a rosbag2 log written by impact; else what it holds that is not."""
    meta = folder / "metadata.yaml"
    if not meta.is_file() or meta.is_symlink():
        return "no metadata.yaml of a rosbag2 log"
    try:
        info = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        listed = {str(p) for p in info.get("relative_file_paths") or []}
        custom = info.get("custom_data") or {}
    except Exception:  # noqa: BLE001 - any unreadable metadata means: not ours
        return "a metadata.yaml that is not a rosbag2 one"
    if not any(str(k).startswith("impact.") for k in custom):
        return "a rosbag2 log that impact did not write (no impact custom data)"
    allowed = set(listed) | {p + c for p in listed for c in _SQLITE_COMPANIONS} | {"metadata.yaml"}
    for entry in folder.iterdir():
        if entry.is_symlink() or not entry.is_file():
            return f"{entry.name}, which is not a plain file"
        if entry.name not in allowed or not entry.name.endswith(_STORAGE_SUFFIXES + _SQLITE_COMPANIONS + (".yaml",)):
            return f"{entry.name}, which is not one of its storage files"
    return None


def check_output(path: Path | str, force: bool, *, inputs: Iterable[Path | str | None] = (),
                 folder: bool = False, flag: str = "--force", probe: bool = True) -> OutputTarget:
    """Check that ``path`` may be written (see the module's rules); raise :class:`OutputError` if not.

    ``inputs``: the command's input files and folders (None entries are
    skipped). ``folder``: the writer produces a folder (a rosbag2 log). ``flag``:
    the command's option that allows overwriting, named in the message.
    ``probe``: make and remove a folder in the target's folder to prove it is
    writable (a command's check before its work; a library write skips it and
    reports the write's own failure).
    """
    given = Path(path)
    link = given.is_symlink()
    target = _resolve(given) if link else given
    exists = os.path.lexists(given)
    if exists and not force:
        if link and not target.exists():
            raise OutputExistsError(f"{given} is a symlink to {target}, which does not exist; pass {flag} to "
                                    "write the output there through the link")
        raise OutputExistsError(f"{given} exists already; pass {flag} to overwrite it")
    mode = None
    via = f"{given} (a symlink to {target})" if link else str(given)
    if target.exists():
        st = target.stat()
        if stat.S_ISDIR(st.st_mode):
            if not folder:
                raise OutputError(f"{via} is a folder; give a file path (impact never replaces a folder with a file)")
            why = _rosbag2_folder_of_ours(target)
            if why:
                raise OutputError(f"{via} is a folder that is not a log written by impact (it holds {why}); impact "
                                  "replaces only its own rosbag2 folders: choose another output path")
        elif not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{via} is not a regular file (a device, pipe or socket); give a file path")
        else:
            if not st.st_mode & stat.S_IWUSR:
                raise OutputError(f"{via} is read-only (mode {_mode_text(st.st_mode)}); impact does not replace "
                                  f"read-only files: make it writable (chmod u+w {target}) or choose another output")
            mode = stat.S_IMODE(st.st_mode)
    problem = folder_problem(target.parent, probe)
    if problem:
        raise OutputError(f"cannot write {via}: {problem}")
    real = Path(os.path.realpath(target))
    for inp in inputs:
        if inp is None or not os.path.exists(inp):
            continue
        if real.exists() and os.path.samefile(inp, real):
            raise OutputError(f"output {via} is also an input of this command ({inp}); writing it would destroy "
                              "the input: choose another output path")
        if real.is_dir() and Path(os.path.realpath(inp)).is_relative_to(real):
            raise OutputError(f"output folder {via} holds the input {inp}; choose another output path")
        if real.exists() and os.path.isdir(inp) and real.is_relative_to(os.path.realpath(inp)):
            raise OutputError(f"output {via} is a file of the input folder {inp}; writing it would change the "
                              "input: choose another output path")
    return OutputTarget(given, target, exists, mode, folder)


def check_writable(path: Path | str, force: bool) -> None:
    """Refuse an output that may not be written (see :func:`check_output`)."""
    check_output(path, force)


def same_place(a: Path, b: Path) -> bool:
    """Whether two paths reach the same file (after symlinks and hard links)."""
    ra, rb = Path(os.path.realpath(a)), Path(os.path.realpath(b))
    if ra == rb:
        return True
    return ra.exists() and rb.exists() and os.path.samefile(ra, rb)
