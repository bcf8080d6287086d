"""Evaluating one chunk of a build: the robot model, the planner and the materials of a spec, per worker.

A chunk's result depends only on the spec and its index: inverse kinematics once per configuration point
(towards the fixed ``q_ref``), then the planner's primary LP (paper eq. 15) for every material point needed
there, at the posture and at its perturbations by the posture tolerance (impact.tables.posture).
"""
from __future__ import annotations

import io
import json
import math
import socket
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from impact.errors import ModelError, PlanError, TableError, UnreachableError
from impact.material import Material
from impact.plan import PlanOptions, Planner, PlanStatus, fast, plan_robust
from impact.plan.planner import DEFAULT_NORMAL
from impact.robot.presets import resolve_robot
from impact.tables.blas_threads import single_threaded_blas
from impact.tables.format import Status
from impact.tables.grid_spec import GridSpec
from impact.tables.inputs import changes, combined, from_mapping, input_digests
from impact.tables.lattice import lattice
from impact.tables.posture import first_order_box_minimum, free_joints, perturbed_postures


@dataclass(frozen=True)
class ChunkResult:
    """Solved samples of one chunk: flat indices into the refined lattice and their values."""

    index: int
    flat: np.ndarray  # int64
    v_max: np.ndarray  # float64, m/s
    effective_mass: np.ndarray  # float64, kg (NaN where not solved)
    binding: np.ndarray  # uint8, impact.plan.Binding code
    status: np.ndarray  # uint8, impact.tables.format.Status node code
    v_cert: np.ndarray  # float64, m/s: v_max certified over the posture tolerance (impact.tables.posture)
    config_flat: np.ndarray  # int64: flat indices of the chunk's points in the refined configuration lattice
    config_q: np.ndarray  # float64 (len(config_flat), nq): their joint angles, rad (NaN where unreachable)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, index=np.int64(self.index), flat=self.flat, v_max=self.v_max,
                 effective_mass=self.effective_mass, binding=self.binding, status=self.status, v_cert=self.v_cert,
                 config_flat=self.config_flat, config_q=self.config_q)
        return buf.getvalue()

    @staticmethod
    def from_bytes(data: bytes) -> "ChunkResult":
        with np.load(io.BytesIO(data)) as z:
            return ChunkResult(int(z["index"]), z["flat"], z["v_max"], z["effective_mass"], z["binding"], z["status"],
                               z["v_cert"], z["config_flat"], z["config_q"])



def planner_options(spec: GridSpec, core: str = "reference") -> PlanOptions:
    """The planner's options for a spec (only the primary LP's optimum matters: no secondary QP).

    The one place a grid spec becomes PlanOptions: the spec's validation and the build both call it.
    ``core``: the planner path (:data:`impact.plan.planner.CORES`); it never changes a table's bytes
    (tests/test_tables_build_paths.py), so it is not part of the spec."""
    try:
        return PlanOptions(horizon=spec.horizon, dt=spec.dt, f_des=spec.force, secondary="none",
                           force_max=spec.force_max, solver=spec.solver, between_samples=spec.between_samples,
                           core=core)
    except PlanError as exc:
        raise TableError(f"grid spec [planner]: {exc}") from None


# The planner path of builds: the compiled fast path where it is built (its value-only entry, certified, with
# the reference path for what it cannot certify), else the reference path. Both give the same table bytes
# (tests/test_tables_build_paths.py); bench/tables_paths.py measures 3.3x the solves per second per core.
BUILD_CORE = "fast" if fast.available() else "reference"


class SharedLimitsPlanner(Planner):
    """A Planner that remembers its last contact-space limits: they do not depend on the material, so the
    materials (and robust corners) of one configuration share one computation."""

    def __init__(self, robot: Any, options: PlanOptions) -> None:
        super().__init__(robot, options)
        self._last_key: bytes | None = None
        self._last_limits: Any = None

    def limits(self, q: np.ndarray, normal: np.ndarray = DEFAULT_NORMAL, qd: np.ndarray | None = None,
               qd0: np.ndarray | None = None, qdd0: np.ndarray | None = None) -> Any:
        if qd is not None or qd0 is not None or qdd0 is not None:  # a velocity or self-motion reference: not kept
            return super().limits(q, normal, qd, qd0, qdd0)
        key = np.asarray(q, dtype=float).tobytes() + np.asarray(normal, dtype=float).tobytes()
        if self._last_key != key:
            self._last_limits = super().limits(q, normal)
            self._last_key = key
        return self._last_limits


def spec_robot(spec: GridSpec) -> Any:
    """The RobotModel of a grid spec's [robot] table."""
    f_t_ee = None if not spec.f_t_ee else np.array(spec.f_t_ee, dtype=float).reshape(4, 4).T  # column-major
    return resolve_robot(spec.robot, spec.limits, urdf=Path(spec.urdf) if spec.urdf else None,
                         tool_frame=spec.tool_frame, f_t_ee=f_t_ee, payload_mass=spec.payload_mass)


class Evaluator:
    """The robot model, the planner and the materials of one spec, built once per worker thread."""

    def __init__(self, spec: GridSpec, core: str = BUILD_CORE) -> None:
        single_threaded_blas()
        self.spec = spec
        self.lattice = lattice(spec)
        self.robot = spec_robot(spec)
        options = planner_options(spec, core)
        # the fast path's value-only entry (plan.fast.FastPath.sample) where it handles the options and the spec
        # is not robust (robust minima go through plan_robust); the planner then answers only what the fast path
        # could not certify, on the reference path (no second attempt of the same core call)
        use_sampler = core == "fast" and fast.handles(options) and not spec.robust
        self.sampler = fast.FastPath(self.robot, options) if use_sampler else None
        self.planner = SharedLimitsPlanner(self.robot, planner_options(spec) if use_sampler else options)
        self.normal = np.array(spec.normal)
        self.q_ref = np.array(spec.q_ref)
        self.free_joints = free_joints(spec.mode, self.robot.joint_names, [a.name for a in spec.config_axes])
        self.q_min = np.asarray(self.robot.limits.q_min, dtype=float)
        self.q_max = np.asarray(self.robot.limits.q_max, dtype=float)

    def configuration(self, values: np.ndarray) -> np.ndarray:
        """Joint angles of a configuration point; UnreachableError when IK fails."""
        spec = self.spec
        if spec.mode == "position":
            placed: np.ndarray = self.robot.inverse_kinematics(values, self.normal, q_ref=self.q_ref,
                                                               tol=spec.ik_tolerance, posture_gain=spec.ik_posture_gain)
            return placed
        q: np.ndarray = self.q_ref.copy()
        for axis, v in zip(spec.config_axes, values, strict=True):
            q[self.robot.joint_names.index(axis.name)] = v
        return q

    def material(self, index: np.ndarray) -> Material:
        """The material at a refined material index (a label index when discrete)."""
        spec = self.spec
        if spec.discrete_materials:
            return self.material_at({"material": float(index[0])})
        return self.material_at({a.name: float(a.refined()[i]) for a, i in zip(spec.material_axes, index, strict=True)})

    def material_at(self, coords: dict[str, float]) -> Material:
        """The material at table coordinates: ``{"material": label index}`` or parameter values."""
        spec = self.spec
        if spec.discrete_materials:
            return spec.materials[int(coords["material"])].material
        params = dict(spec.material_fixed)
        params.update({k: float(v) for k, v in coords.items()})
        return Material("grid", params["stiffness"], params["damping"], params["max_penetration"])

    def solve(self, q: np.ndarray, material: Any) -> tuple[float, float, int, int]:
        """``(v_max, effective_mass, binding, status)`` of one sample."""
        if self.sampler is not None:
            quick = self.sampler.sample(q, material, self.normal)
            if quick is not None and math.isfinite(quick.v_max):  # certified; else the planner answers below
                return max(0.0, quick.v_max), quick.effective_mass, int(quick.binding), int(Status.OK)
        try:
            if self.spec.robust:
                res, _corner = plan_robust(self.planner, q, material, normal=self.normal)
            else:
                res = self.planner.solve(q, material, normal=self.normal)
        except ModelError:  # the tool cannot move along the normal here (singular Jacobian)
            return 0.0, math.nan, 0, int(Status.INFEASIBLE)
        v = float(res.v_max)
        if res.status is PlanStatus.OPTIMAL and math.isfinite(v):
            return max(0.0, v), float(res.effective_mass), int(res.binding), int(Status.OK)
        if res.status is PlanStatus.INFEASIBLE:
            return 0.0, float(res.effective_mass), int(res.binding), int(Status.INFEASIBLE)
        return 0.0, math.nan, int(res.binding), int(Status.SOLVER_FAILED)

    def run(self, index: int) -> ChunkResult:
        lat = self.lattice
        flats: list[int] = []
        out_v: list[float] = []
        out_m: list[float] = []
        out_b: list[int] = []
        out_s: list[int] = []
        out_c: list[float] = []
        config_flat: list[int] = []
        config_q: list[np.ndarray] = []
        points: dict[int, tuple[np.ndarray, list[Any]]] = {}  # by midpoint count: material indices, materials
        unreachable = (0.0, math.nan, 0, int(Status.UNREACHABLE))
        for cidx in lat.chunk(index):
            odd = int((cidx % 2).sum())
            if odd not in points:
                mats = lat.material_points(odd)
                points[odd] = (mats, [self.material(midx) for midx in mats])
            mats, materials = points[odd]
            try:
                q = self.configuration(lat.config_value(cidx))
            except UnreachableError:
                q = None
            full = np.concatenate([np.broadcast_to(cidx, (len(mats), len(cidx))), mats], axis=1)
            flats.extend(np.ravel_multi_index(tuple(full.T), lat.refined).tolist())
            config_flat.append(int(np.ravel_multi_index(tuple(cidx), lat.refined[:lat.n_config])))
            config_q.append(np.full(len(self.q_ref), math.nan) if q is None else np.asarray(q, dtype=float))
            if q is None:
                answers = [[unreachable] * len(materials)]
            else:  # the posture and its perturbations outside, materials inside: one limits computation each
                answers = [[self.solve(p, material) for material in materials]
                           for p in perturbed_postures(q, self.free_joints, spec_radius(self.spec), self.q_min,
                                                       self.q_max)]
            for j in range(len(materials)):
                v, m, b, s = answers[0][j]
                out_v.append(v)
                out_m.append(m)
                out_b.append(b)
                out_s.append(s)
                out_c.append(first_order_box_minimum(v, [a[j][0] for a in answers[1:]]))  # posture.py
        return ChunkResult(index, np.array(flats, dtype=np.int64), np.array(out_v, dtype=np.float64),
                           np.array(out_m, dtype=np.float64), np.array(out_b, dtype=np.uint8),
                           np.array(out_s, dtype=np.uint8), np.array(out_c, dtype=np.float64),
                           np.array(config_flat, dtype=np.int64),
                           np.array(config_q, dtype=np.float64).reshape(len(config_flat), len(self.q_ref)))


def spec_radius(spec: GridSpec) -> float:
    """The posture tolerance the build certifies (rad)."""
    return float(spec.posture_tolerance)


_WORKER = threading.local()  # per worker thread: the evaluators already built, by spec digest


def evaluate_chunk(spec_json: str, index: int, expected_inputs: str | None = None, core: str = BUILD_CORE) -> bytes:
    """Solve chunk ``index`` of the spec given as canonical JSON; the result as bytes (picklable anywhere).

    ``expected_inputs``: the client's input digests (:func:`impact.tables.inputs.to_json`); a worker whose
    limits file, URDF or package versions differ refuses with a TableError naming them (Dask workers on
    other machines read their own copies of the files). ``core``: the planner path (results do not depend on it).
    """
    cache = getattr(_WORKER, "evaluators", None)
    if cache is None:
        cache = _WORKER.evaluators = {}
    spec = GridSpec.from_json(spec_json)
    local = input_digests(spec)
    if expected_inputs is not None:
        differ = changes(from_mapping(json.loads(expected_inputs)), local)
        if differ:
            raise TableError(f"worker on {socket.gethostname()} has other inputs than the client: "
                             f"{'; '.join(differ)}; give every worker the same files and package versions")
    # keyed by the inputs' contents too: a long-lived worker (a Dask worker, or this process in a serial build)
    # must not reuse a robot model built from a limits file or URDF edited since
    key = spec_json + combined(local) + core
    evaluator = cache.get(key)
    if evaluator is None:
        cache.clear()
        evaluator = cache[key] = Evaluator(spec, core)
    return evaluator.run(index).to_bytes()
