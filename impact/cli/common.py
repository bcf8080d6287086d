"""Pieces shared by the CLI commands: robot options, output, parsing."""
from __future__ import annotations

import contextlib
import json
import math
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import numpy as np
import typer
from rich.console import Console

from impact.errors import InputError

if TYPE_CHECKING:
    from impact.robot.model import RobotModel

# Results go to stdout (out_console, print_json); diagnostics, progress bars and "wrote FILE" to stderr
# (err_console, say). Messages are printed as they are: no Rich markup or highlighting, so text in
# brackets ("missing section [planner]") survives, and no wrapping, so one message is one line.
err_console = Console(stderr=True, markup=False, highlight=False, soft_wrap=True)
out_console = Console(markup=False, highlight=False, soft_wrap=True)


def say(text: str) -> None:
    """One plain message line on stderr (a diagnostic, an error, a note of what was written)."""
    sys.stderr.write(text.rstrip("\n") + "\n")
    sys.stderr.flush()


def result_line(text: str) -> None:
    """One plain result line on stdout (what a command reports, so that `impact ... > file` keeps it)."""
    sys.stdout.write(text.rstrip("\n") + "\n")
    sys.stdout.flush()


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


def read_stdin_to(suffix: str, folder: Path) -> Path:
    """Standard input saved as ``folder/stdin<suffix>`` (for an input given as ``-``)."""
    path = folder / f"stdin{suffix}"
    path.write_bytes(sys.stdin.buffer.read())
    return path


def parse_vector(text: str, size: int | None, what: str) -> np.ndarray:
    """A comma-separated list of numbers, e.g. ``0.5,0,0.3``."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a comma-separated list of numbers") from None
    if size is not None and len(values) != size:
        raise InputError(f"{what}: expected {size} comma-separated numbers, got {len(values)} in {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{what}: {text!r} holds a value that is not finite")
    return np.array(values)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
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


def print_json(obj: Any) -> None:
    """One JSON object on standard output (NaN and infinity become null)."""
    sys.stdout.write(json.dumps(_jsonable(obj), indent=2) + "\n")
    sys.stdout.flush()


# -- robot options shared by plan, tables, identify, simulate ---------------
UrdfOption = Annotated[
    Path | None,
    typer.Option("--urdf", help="URDF of another arm (default: the Panda of example-robot-data).", show_default=False),
]
ToolFrameOption = Annotated[
    str | None, typer.Option("--tool-frame", help="Frame of the model that touches the material; its z axis is the "
                             "approach axis (default: the robot's tool, panda_hand_tcp or fr3_ee).", show_default=False)
]
LimitsOption = Annotated[
    str | None,
    typer.Option("--limits", help="Hardware limits: 'panda', 'fr3', or a TOML limits file (see docs/limits.md); "
                 "default: the robot's own.", show_default=False),
]
RobotOption = Annotated[
    str, typer.Option("--robot", help="Robot: 'panda' (Franka Emika Panda, example-robot-data) or 'fr3' (Franka "
                      "Research 3: the package's model, FR3 limits, tool fr3_ee = flange * F_T_EE). See docs/robot.md.")
]
FTEEOption = Annotated[
    str | None, typer.Option("--f-t-ee", help="With --robot fr3: the tool's transform from the flange, F_T_EE: "
                             "'x,y,z' (m), 'x,y,z,roll,pitch,yaw' (m, rad) or 16 numbers column-major (libfranka's "
                             "layout). Default: the Franka Hand's TCP (0.1034 m, -45 deg about z).", show_default=False)
]
PayloadOption = Annotated[
    float, typer.Option("--payload-mass", help="Extra mass fixed at the tool frame, kg.", min=0.0)
]


def robot_inputs(urdf: Path | None, limits: str | None) -> list[Path]:
    """The files the shared robot options read (inputs that no output may overwrite)."""
    files = [] if urdf is None else [Path(urdf)]
    from impact.robot.presets import is_limits_file

    if limits is not None and is_limits_file(limits):
        files.append(Path(limits))
    return files


def build_robot(urdf: Path | None, tool_frame: str | None, limits: str | None, payload_mass: float = 0.0,
                robot: str = "panda", f_t_ee: str | None = None) -> RobotModel:
    """A RobotModel from the shared CLI options (see :func:`impact.robot.presets.resolve_robot`)."""
    from impact.robot.presets import parse_f_t_ee, resolve_robot

    model: RobotModel = resolve_robot(robot, limits, urdf=urdf, tool_frame=tool_frame, f_t_ee=parse_f_t_ee(f_t_ee),
                                      payload_mass=payload_mass)
    return model
