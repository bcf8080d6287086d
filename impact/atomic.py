"""Output files and folders: checked before any work, staged, committed together.

The rules every command follows (docs/outputs.md):

* An existing output is refused unless ``force``; a symlink counts as existing
  even when it dangles.
* A symlink is written through: the file it names is replaced and the link
  stays. A replaced file keeps its permission bits.
* A read-only output file (no owner write bit) is refused, even with ``force``.
* A folder is never replaced by a file, and a folder is replaced by a folder
  only when it is a rosbag2 log written by impact (metadata.yaml with impact's
  custom data and the storage files it lists, nothing else).
* The folder that receives an output must exist and be writable (its mode bits
  are honoured even for root).
* An output that is one of the command's inputs (the same file after resolving
  symlinks and hard links), an existing file inside an input folder, or a
  folder that holds an input, is refused; so are two outputs of one command
  that name the same file.
* Outputs are written into a hidden staging folder beside their target,
  fsynced, then renamed onto their targets together at the end; a failure (or
  Ctrl-C) before that leaves no output behind, and a failure during the renames
  puts back what was there.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from impact.errors import OutputError
from impact.output_checks import STAGE_PREFIX as STAGE_PREFIX  # the checks: importable from here, as before
from impact.output_checks import OutputTarget as OutputTarget
from impact.output_checks import check_folder_writable as check_folder_writable
from impact.output_checks import check_output as check_output
from impact.output_checks import check_writable as check_writable
from impact.output_checks import folder_problem as folder_problem
from impact.output_checks import same_place
from impact.pools import held_signals, stop_on_signals


def check_outputs(outputs: Mapping[str, Path | str | None], force: bool, *,
                  inputs: Iterable[Path | str | None] = (), folders: Iterable[str] = (),
                  flag: str = "--force") -> "Outputs":
    """Check every output of a command before any work; the :class:`Outputs` to stage them.

    ``outputs``: option name -> path (None: not asked for). ``folders``: the
    option names whose writer makes a folder.
    """
    inputs = [p for p in inputs if p is not None]
    folders = set(folders)
    targets: dict[str, OutputTarget] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        t = check_output(path, force, inputs=inputs, folder=option in folders, flag=flag)
        for other_option, other in targets.items():
            if same_place(t.target, other.target):
                raise OutputError(f"{option} {t.given} and {other_option} {other.given} name the same file; "
                                  "give each output its own path")
        targets[option] = t
    return Outputs(targets, force, flag)


# ---------------------------------------------------------------------------
# staging and committing
def _fsync_path(path: Path) -> None:
    """Flush a file, or every file of a folder and the folders themselves, to disk."""
    if path.is_dir():
        for child in path.iterdir():
            _fsync_path(child)
        flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
    else:
        flags = os.O_RDONLY
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    except OSError as exc:  # pragma: no cover - some file systems refuse fsync on folders
        if exc.errno not in (errno.EINVAL, errno.EBADF):
            raise
    finally:
        os.close(fd)


def _new_file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


class Outputs:
    """The checked outputs of one command; ``with outputs.staged() as stage`` writes them all or none."""

    def __init__(self, targets: Mapping[str, OutputTarget], force: bool, flag: str = "--force") -> None:
        self.targets = dict(targets)
        self.force = force
        self.flag = flag

    def __contains__(self, option: str) -> bool:
        return option in self.targets

    @contextlib.contextmanager
    def staged(self) -> Iterator["Stage"]:
        stage = Stage(list(self.targets.values()), self.force, self.flag)
        try:
            with stop_on_signals():  # SIGTERM/SIGHUP while writing: the staged files go, like on Ctrl-C
                yield stage
        except BaseException as exc:
            stage.discard()
            _raise_as_output_error(exc, stage)
            raise
        with held_signals():  # a signal during the renames acts once they are all done (or all undone)
            try:
                stage.commit()
            except OSError as exc:  # already rolled back: nothing of this command's outputs is in place
                _raise_as_output_error(exc, stage)
                raise


def _raise_as_output_error(exc: BaseException, stage: "Stage") -> None:
    """A write failure of the file system (full disk, read-only mount) becomes one clean message."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES,
                                                  errno.EPERM, errno.EFBIG, errno.EIO):
        names = ", ".join(str(t.given) for t in stage.targets)
        raise OutputError(f"cannot write {names}: {exc.strerror}; nothing was written: free space or write "
                          "elsewhere") from None


class Stage:
    """Where a command's writers put its outputs before the commit.

    A file output is staged as ``<target folder>/.impact-stage-<random>-<name>``
    (same suffix, so writers that pick a format by it do the right thing); a
    folder output (rosbag2) as ``<target folder>/.impact-stage-<random>/<name>``,
    keeping its final name, which its storage files are named after.
    """

    def __init__(self, targets: list[OutputTarget], force: bool, flag: str = "--force") -> None:
        self.targets = targets
        self.force = force
        self.flag = flag
        self._paths: dict[Path, Path] = {}  # given -> staged path
        self._dirs: list[Path] = []  # staging folders made here

    def __getitem__(self, given: Path | str) -> Path:
        t = self._target(Path(given))
        if t.given not in self._paths:
            if t.folder:
                d = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=t.target.parent))
                self._dirs.append(d)
                self._paths[t.given] = d / t.target.name
            else:
                self._paths[t.given] = self._free_name(t.target, "-")
        return self._paths[t.given]

    @staticmethod
    def _free_name(target: Path, tag: str) -> Path:
        """A hidden unused name beside ``target`` (reserved, then released: some writers refuse an existing file)."""
        fd, name = tempfile.mkstemp(prefix=STAGE_PREFIX, suffix=f"{tag}{target.name}", dir=target.parent)
        os.close(fd)
        os.unlink(name)
        return Path(name)

    def _target(self, given: Path) -> OutputTarget:
        for t in self.targets:
            if t.given == given:
                return t
        raise KeyError(f"{given} was not checked as an output of this command")  # a programming error

    def discard(self) -> None:
        for p in self._paths.values():
            _remove(p)
        for d in self._dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._paths.clear()
        self._dirs.clear()

    def _backup(self, t: OutputTarget) -> Path:
        """Move what is at the target aside (beside it, same file system) until every output is in place."""
        if t.folder:
            d = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=t.target.parent))
            self._dirs.append(d)
            old = d / t.target.name
        else:
            old = self._free_name(t.target, "-replaced-")
        os.rename(t.target, old)
        return old

    def commit(self) -> None:
        """Rename every staged output onto its target; on a failure put back what was there."""
        staged = [(t, self._paths[t.given]) for t in self.targets if t.given in self._paths]
        try:
            for t, new in staged:
                if not os.path.lexists(new):
                    raise OutputError(f"internal: the writer of {t.given} produced nothing")
                # the world may have changed since the check (another process): check again
                check_output(t.given, self.force, folder=t.folder, flag=self.flag, probe=False)
                if not new.is_dir():
                    os.chmod(new, t.mode if t.mode is not None else _new_file_mode())
                _fsync_path(new)
        except BaseException:
            self.discard()
            raise
        done: list[tuple[OutputTarget, Path | None]] = []  # outputs in place, and what each replaced (moved aside)
        try:
            for t, new in staged:
                old = self._backup(t) if os.path.lexists(t.target) else None
                try:
                    os.replace(new, t.target)
                except BaseException:
                    if old is not None:
                        os.rename(old, t.target)  # put this one back at once
                    raise
                done.append((t, old))
        except BaseException:
            self._roll_back(done)
            raise
        for folder in {t.target.parent for t, _new in staged}:
            with contextlib.suppress(OSError):
                _fsync_dir(folder)
        for _t, old in done:
            if old is not None:
                _remove(old)  # a replaced file, or a replaced folder that was checked to be impact's own log
        self.discard()

    def _roll_back(self, done: list[tuple[OutputTarget, Path | None]]) -> None:
        """Take the new outputs away and put back what they replaced; a backup that cannot be put back is left
        where it is (a hidden name beside its target), never deleted."""
        keep: list[Path] = []
        for t, old in reversed(done):
            try:
                _remove(t.target)
                if old is not None:
                    os.rename(old, t.target)
            except OSError:
                if old is not None:
                    keep.append(old)
        for p in self._paths.values():
            _remove(p)
        for d in self._dirs:
            if not any(k.is_relative_to(d) for k in keep):
                shutil.rmtree(d, ignore_errors=True)
        self._paths.clear()
        self._dirs.clear()


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------
# single outputs (library writers)
@contextlib.contextmanager
def atomic_path(path: Path | str, force: bool = False, suffix: str = "") -> Iterator[Path]:
    """Yield a staging path for ``path`` (a hidden name beside it, same suffix); commit it on success.

    ``suffix`` is accepted for compatibility: the staging path ends with the
    output's own name, hence its suffix.
    """
    del suffix
    outputs = Outputs({"output": check_output(path, force, probe=False)}, force)
    with outputs.staged() as stage:
        yield stage[Path(path)]


def write_bytes_atomic(path: Path | str, data: bytes, force: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (fsynced before the rename)."""
    with atomic_path(path, force) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: Path | str, text: str, force: bool = False) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"), force)
