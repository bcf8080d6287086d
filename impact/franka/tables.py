"""A table as the robot uses it: built for this robot and tool, queried at the tool position with the
measured posture (the posture-checked lookup), and checked along the approach before anything moves."""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from impact.errors import InputError
from impact.robot.model import RobotModel
from impact.robot.presets import FRANKA_HAND_F_T_EE
from impact.tables.format import POSTURE_CHANNEL_PREFIX
from impact.tables.grid import GridSpec, table_spec
from impact.tables.material_query import material_query
from impact.tables.query import MATERIAL_PARAMETERS, lookup_point
from impact.tables.reader import Table
from impact.franka.tool_frame import check_configured_tool, model_f_t_ee, same_tool


LOAD_TOLERANCE = 0.005  # kg: the table's payload_mass and the robot's m_ee + m_load may differ by 5 g


class RobotTable:
    """A table opened for the robot: its spec, and the material coordinates every lookup uses."""

    def __init__(self, table: Table, spec: GridSpec, robot: RobotModel, coords: dict[str, float],
                 z_max: float, f_t_ee: np.ndarray) -> None:
        self.f_t_ee = f_t_ee  # (4, 4) the tool the table was built for, flange -> tool
        self.table = table
        self.spec = spec
        self.coords = coords
        self.z_max = z_max
        self.normal = np.asarray(spec.normal, float) / np.linalg.norm(spec.normal)

    @classmethod
    def open(cls, path: Path, robot: RobotModel, label: str | None,
             given: Mapping[str, float | None]) -> RobotTable:
        """The table at ``path`` for ``robot``, with the material of ``label`` or of the parameters ``given``
        (``stiffness``, ``damping``, ``max_penetration``: :func:`impact.tables.material_query.material_query`,
        which refuses a value the table would ignore)."""
        table = Table.open(path)
        spec = table_spec(table)
        if spec is None:
            raise InputError(f"{path} holds no grid spec (not built by `impact tables build`); the robot needs one")
        if spec.robot != "fr3":
            raise InputError(f"{path} was built for robot {spec.robot!r}, not the FR3; build it with "
                             "[robot] robot = 'fr3' and this tool's f_t_ee")
        if spec.mode != "position":
            raise InputError(f"{path} is a table over joint angles; the robot needs one over tool positions")
        F_T_EE = model_f_t_ee(robot)
        T_table = FRANKA_HAND_F_T_EE if spec.f_t_ee is None else np.array(spec.f_t_ee).reshape(4, 4).T
        if spec.tool_frame != robot.tool_frame or not same_tool(T_table, F_T_EE):
            raise InputError(f"{path} was built for another tool (F_T_EE translation "
                             f"{np.round(T_table[:3, 3], 4).tolist()} m, frame {spec.tool_frame}); this robot's tool is "
                             f"{np.round(F_T_EE[:3, 3], 4).tolist()} m: give the table's --f-t-ee or rebuild the table")
        chosen = material_query(table, str(path), label, given, label_flag="--label")
        if chosen.outside:
            raise InputError(f"{path} fixes what was given otherwise: {'; '.join(chosen.outside)}; give the "
                             "table's value, or build a table with that axis")
        coords, z_max = dict(chosen.coords), chosen.max_penetration
        if not math.isfinite(z_max):
            raise InputError(f"{path} records no max_penetration for its material; rebuild it")
        if not table.posture_checked:
            raise InputError(f"{path} holds no posture data (built before posture certification); rebuild it so "
                             "that the posture of the robot can be checked against it")
        return cls(table, spec, robot, coords, z_max, T_table)

    @classmethod
    def for_posture(cls, path: Path, robot: RobotModel) -> RobotTable:
        """The table opened for its postures only (``robot move``): they are the build's inverse kinematics at
        each tool position, the same for every material, so the first material (or the axes' lowest values)
        is asked."""
        axes = Table.open(path).axes
        label = next((a.labels[0] for a in axes if a.name == "material"), None)
        given = {a.name: float(a.min) for a in axes if a.name in MATERIAL_PARAMETERS}
        return cls.open(path, robot, label, given)

    def _point(self, position: np.ndarray) -> list[float]:
        """The query at a tool position (m): the table's one query builder, with this material's coordinates."""
        point: list[float] = lookup_point(self.table.axes, position, self.coords).tolist()
        return point

    def lookup(self, position: np.ndarray, q: np.ndarray) -> tuple[float, bool, str]:
        """Posture-checked safe speed at the tool position, m/s."""
        r = self.table.lookup_checked_one(self._point(position), q)
        return float(r.value), bool(r.ok), r.status.name

    def posture(self, position: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The table's node posture interpolated at the tool position (joints it records; the others as ``q``)."""
        out = np.array(q, dtype=float)
        point = self._point(position)
        for j in self.table.posture_joints:  # none without posture data
            r = self.table.lookup_one(point, channel=f"{POSTURE_CHANNEL_PREFIX}{j}")
            if r.ok:
                out[j] = r.value
        return out

    def start_configuration(self, robot: RobotModel, position: np.ndarray) -> np.ndarray:
        """Joint angles of the table's posture at a tool position: the build's own IK (same reference and options)."""
        spec = self.spec
        return robot.inverse_kinematics(np.asarray(position, float), self.normal, q_ref=np.array(spec.q_ref),
                                        tol=spec.ik_tolerance, posture_gain=spec.ik_posture_gain)

    def path_speed_max(self, start: np.ndarray, contact: np.ndarray) -> float:
        """Every point of the approach (5 mm apart) must be covered; the largest safe speed on it, m/s."""
        d = float(np.linalg.norm(contact - start))
        best = 0.0
        for s in np.linspace(0.0, 1.0, max(2, int(d / 0.005) + 1)):
            p = start + s * (contact - start)
            r = self.table.lookup_one(self._point(p))
            if not r.ok:
                raise InputError(f"the table does not cover the approach at {np.round(p, 4).tolist()} m "
                                 f"({r.status.name}); choose a start pose and contact inside its grid")
            best = max(best, float(r.value))
        return best

    def check_load(self, carried: float) -> None:
        """The robot carries the mass beyond its flange (kg, its m_ee + m_load) that the table was planned for.

        Both ways matter: the mass changes the effective mass along n and the gravity torques, and a heavier
        payload can *raise* v_max (its weight leaves more torque for the contact force to lift the arm: on the
        FR3 at 0.45, 0, 0.3 m with the foam, 0.7413 m/s at 0 kg, 0.7418 at 0.73 kg, 0.7423 at 2 kg), so a table
        planned for more mass than the robot carries is not on the safe side either."""
        built_for = float(self.spec.payload_mass)
        if abs(carried - built_for) > LOAD_TOLERANCE:
            raise InputError(
                f"the robot is configured to carry {carried:.3f} kg beyond its flange (end effector and load, "
                f"RobotState m_ee + m_load), but the table was planned for {built_for:.3f} kg: its speeds hold the "
                f"limits only for that mass; rebuild it with [robot] payload_mass = {carried:.3f} (or fix the "
                "end-effector settings in Desk if they are wrong)")

    def check_tool(self, configured: np.ndarray) -> None:
        """The robot's own end-effector frame (RobotState F_T_EE) is the tool the table was built for (and
        ``--f-t-ee`` gives): :func:`impact.franka.tool_frame.check_configured_tool`."""
        check_configured_tool(configured, self.f_t_ee, "the table and --f-t-ee are for")

    def check_start(self, position: np.ndarray, q: np.ndarray, contact: np.ndarray) -> None:
        """The tool is above the contact along n, and its posture is the table's there."""
        off = position - contact
        along = float(-self.normal @ off)
        lateral = float(np.linalg.norm(off + self.normal * along))
        if along < 0.02 or lateral > 0.005:
            raise InputError(f"start pose: the tool at {np.round(position, 4).tolist()} m is not above the contact "
                             f"{np.round(contact, 4).tolist()} m along n (height {along:.4f} m, lateral offset "
                             f"{lateral:.4f} m; need >= 0.02 m and <= 0.005 m)")
        speed, ok, status = self.lookup(position, q)
        if not ok:
            raise InputError(f"start pose refused by the table at {np.round(position, 4).tolist()} m: {status} "
                             "(a posture that differs from the table's, or a start outside its grid)")
