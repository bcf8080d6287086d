"""Pieces shared by the CLI commands: output streams and files, `-` as a path, parsing, JSON."""
from __future__ import annotations

import contextlib
import json
import math
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from rich.console import Console

from impact.errors import InputError

if TYPE_CHECKING:  # NumPy is imported where a value is made or converted, not for every command's --help
    import numpy as np

# Results go to stdout (out_console, print_json, streams.result_line); diagnostics, progress bars and "wrote FILE"
# to stderr (err_console, streams.say). Messages are printed as they are: no Rich markup or highlighting, so text in
# brackets ("missing section [planner]") survives, and no wrapping, so one message is one line.
err_console = Console(stderr=True, markup=False, highlight=False, soft_wrap=True)
out_console = Console(markup=False, highlight=False, soft_wrap=True)


# -- `-` as a path: standard output for an output, standard input for an input ----------------
STD = "-"
T = TypeVar("T")


def is_std(path: Path | str | None) -> bool:
    """True when ``path`` is ``-`` (standard output for an output option, standard input for an input)."""
    return path is not None and str(path) == STD


def file_outputs(outputs: Mapping[str, Path | None], json_out: bool = False) -> dict[str, Path | None]:
    """The outputs that are files (``-`` left out, to be checked by :func:`impact.atomic.check_outputs`).

    At most one output may be ``-``, and not with ``--json``: standard output carries one thing.
    """
    std = [option for option, path in outputs.items() if is_std(path)]
    if len(std) > 1:
        raise InputError(f"{' and '.join(std)} are both '-': standard output can carry one output only; "
                         "write the others to files")
    if std and json_out:
        raise InputError(f"{std[0]} - and --json both write to standard output; write {std[0]} to a file or "
                         "leave --json out")
    return {option: (None if is_std(path) else path) for option, path in outputs.items()}


def files_only(outputs: Mapping[str, Path | str | None]) -> Mapping[str, Path | str | None]:
    """``outputs`` unchanged, after refusing ``-`` for outputs that are files or folders only (logs, tables)."""
    for option, path in outputs.items():
        if is_std(path):
            raise InputError(f"{option} -: this output cannot go to standard output (docs/cli.md lists those that "
                             "can); give a file path (./- for a file named '-')")
    return outputs


def write_stdout(write: Callable[[Path], T], suffix: str) -> T:
    """Run ``write(path)`` on a temporary file named ``*suffix`` and copy its bytes to standard output."""
    with tempfile.TemporaryDirectory(prefix="impact-stdout-") as folder:
        path = Path(folder) / f"stdout{suffix}"
        value = write(path)
        data = path.read_bytes()
    sys.stdout.flush()
    binary = getattr(sys.stdout, "buffer", None)
    if binary is not None:
        binary.write(data)
        binary.flush()
    else:  # a text-only stream (an in-process capture): text outputs still arrive whole
        sys.stdout.write(data.decode("utf-8", errors="replace"))
        sys.stdout.flush()
    return value


@contextlib.contextmanager
def reports_to_stderr(active: bool) -> Iterator[None]:
    """While ``active`` (an output goes to stdout), what a command would report on stdout goes to stderr."""
    if not active:
        yield
        return
    with contextlib.redirect_stdout(sys.stderr):
        yield


def read_stdin_to(suffix: str, folder: Path, what: str = "the input") -> Path:
    """Standard input saved as ``folder/stdin<suffix>`` (for an input given as ``-``). From a terminal it
    would wait for typing, unannounced: InputError instead, saying to pipe the input in."""
    if sys.stdin is None or sys.stdin.isatty():
        raise InputError(f"{what} is to be read from standard input (-), but that is a terminal: pipe it in, e.g. "
                         "`impact identify LOG -o - | impact plan ... --material -`, or give a file")
    path = folder / f"stdin{suffix}"
    path.write_bytes(sys.stdin.buffer.read())
    return path


def parse_vector(text: str, size: int | None, what: str) -> np.ndarray:
    """A comma-separated list of numbers, e.g. ``0.5,0,0.3``."""
    import numpy as np  # here, not at the top: the commands' --help imports no NumPy

    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a comma-separated list of numbers") from None
    if size is not None and len(values) != size:
        raise InputError(f"{what}: expected {size} comma-separated numbers, got {len(values)} in {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{what}: {text!r} holds a value that is not finite")
    return np.array(values)


def jsonable(value: Any) -> Any:
    """``value`` with NumPy arrays and scalars, tuples and paths as JSON types (NaN and infinity: None)."""
    import numpy as np  # here, not at the top: the commands' --help imports no NumPy

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON text with a final newline (NaN and infinity become null)."""
    return json.dumps(jsonable(obj), indent=2) + "\n"


def print_json(obj: Any) -> None:
    """One JSON object on standard output (NaN and infinity become null)."""
    sys.stdout.write(json_text(obj))
    sys.stdout.flush()
