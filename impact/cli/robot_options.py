"""The six robot options of identify, plan and simulate (--urdf ... --f-t-ee), declared once.

A command decorated with :func:`with_robot_options` lists them last in its --help, in one order, and
receives them as one :class:`RobotOptions` argument named ``robot``.
"""
from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from impact.bounds import MAX_PAYLOAD_MASS

if TYPE_CHECKING:  # the robot layer (NumPy, Pinocchio) is imported by the methods that build: --help needs none
    from impact.robot.model import RobotModel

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
PayloadOption = Annotated[
    float, typer.Option("--payload-mass", help=f"Extra mass fixed at the tool frame, kg (at most {MAX_PAYLOAD_MASS:g}).", min=0.0,
                 max=MAX_PAYLOAD_MASS)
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


@dataclass(frozen=True)
class RobotOptions:
    """The values of the shared robot options (see docs/robot.md and docs/limits.md)."""

    urdf: Path | None = None
    tool_frame: str | None = None
    limits: str | None = None
    payload_mass: float = 0.0
    robot_name: str = "panda"
    f_t_ee: str | None = None

    def inputs(self) -> list[Path]:
        """The files these options read (inputs that no output may overwrite)."""
        from impact.robot.presets import is_limits_file  # Pinocchio: on a run, not for --help

        files = [] if self.urdf is None else [Path(self.urdf)]
        if self.limits is not None and is_limits_file(self.limits):
            files.append(Path(self.limits))
        return files

    def build(self) -> RobotModel:
        """The robot model (see :func:`impact.robot.presets.resolve_robot`)."""
        from impact.robot.presets import parse_f_t_ee, resolve_robot  # Pinocchio: on a run, not for --help

        model: RobotModel = resolve_robot(self.robot_name, self.limits, urdf=self.urdf, tool_frame=self.tool_frame,
                                          f_t_ee=parse_f_t_ee(self.f_t_ee), payload_mass=self.payload_mass)
        return model

    def model_kwargs(self) -> dict[str, Any]:
        """RobotModel keyword arguments (picklable, for worker processes)."""
        from impact.robot.presets import choose_robot, parse_f_t_ee  # Pinocchio: on a run, not for --help

        kwargs: dict[str, Any] = choose_robot(self.robot_name, self.limits, urdf=self.urdf,
                                              tool_frame=self.tool_frame, f_t_ee=parse_f_t_ee(self.f_t_ee),
                                              payload_mass=self.payload_mass).kwargs()
        return kwargs


# the options as typer reads them from a signature: (parameter name, annotation, default), in --help order
_ROBOT_PARAMETERS = tuple(
    inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)
    for name, annotation, default in (
        ("urdf", UrdfOption, None), ("tool_frame", ToolFrameOption, None), ("limits", LimitsOption, None),
        ("payload_mass", PayloadOption, 0.0), ("robot_name", RobotOption, "panda"), ("f_t_ee", FTEEOption, None),
    )
)


def with_robot_options(command: Callable[..., None]) -> Callable[..., None]:
    """``command`` with the robot options appended to the signature typer reads.

    ``command`` takes a keyword argument ``robot: RobotOptions`` in their place.
    """
    signature = inspect.signature(command, eval_str=True)
    own = [p for name, p in signature.parameters.items() if name != "robot"]

    @functools.wraps(command)
    def run(**values: Any) -> None:
        robot = RobotOptions(**{p.name: values.pop(p.name) for p in _ROBOT_PARAMETERS})
        command(**values, robot=robot)

    setattr(run, "__signature__", signature.replace(parameters=[*own, *_ROBOT_PARAMETERS]))  # what typer reads
    return run
