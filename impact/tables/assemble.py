"""Assembling a table from its chunks: the node channels (eq. of docs/tables.md "Node rule"), the posture
channels and the metadata."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from impact import __version__
from impact.errors import TableError, UnreachableError
from impact.plan import Binding
from impact.robot.presets import robot_limits
from impact.tables.conservative import nodes_of, round_down_float32
from impact.tables.evaluate import ChunkResult, Evaluator
from impact.tables.format import POSTURE_CHANNEL_PREFIX, Status
from impact.tables.grid_spec import GridSpec
from impact.tables.lattice import Lattice
from impact.tables.node_fit import PROGRAMME_RULES, node_values
from impact.tables.posture import CERTIFICATION_RULE, free_joints, interpolation_error, recorded_tolerance

CONSERVATIVE_RULE = (
    "v_safe(node) = min over the cells touching the node of the cell minimum; cell minimum = min of the exact "
    "optimum over the cell's corners and interior sub-samples (build.interior); failed samples count as 0; "
    "float32 values rounded down"
)


def assemble(lat: Lattice, results: dict[int, ChunkResult]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Node channels and metadata from all chunk results."""
    shape = lat.refined
    size = math.prod(shape)
    v = np.full(size, np.inf)
    v_cert = np.full(size, np.inf)
    mass = np.full(size, np.nan)
    binding = np.zeros(size, dtype=np.uint8)
    status = np.full(size, int(Status.NOT_COMPUTED), dtype=np.uint8)
    config_shape = shape[:lat.n_config]
    nq = len(lat.spec.q_ref)
    config_q = np.full((math.prod(config_shape), nq), np.nan)
    config_solved = np.zeros(math.prod(config_shape), dtype=bool)
    for i in range(lat.chunk_count):
        r = results[i]
        v[r.flat] = r.v_max
        v_cert[r.flat] = r.v_cert
        mass[r.flat] = r.effective_mass
        binding[r.flat] = r.binding
        status[r.flat] = r.status
        config_q[r.config_flat] = r.config_q
        config_solved[r.config_flat] = True
    v_refined = v.reshape(shape)
    solved = np.isfinite(v_refined)
    node_v = nodes_of(v_refined, lat.continuous)
    if not np.all(np.isfinite(node_v)):
        raise TableError("internal: a node was not solved")  # pragma: no cover - the lattice includes every node
    safe = node_values(lat.spec.node_rule, v_cert.reshape(shape), lat.continuous)  # posture-certified samples
    node_status = nodes_of(status.reshape(shape), lat.continuous)
    channels = {
        "v_safe": round_down_float32(safe),
        "v_max": round_down_float32(node_v),
        "effective_mass": nodes_of(mass.reshape(shape), lat.continuous).astype(np.float32),
        "binding": nodes_of(binding.reshape(shape), lat.continuous),
        "status": node_status,
    }
    postures, posture_info = posture_channels(lat, config_q.reshape(config_shape + (nq,)),
                                          config_solved.reshape(config_shape), node_status.shape)
    channels.update(postures)
    # A node that is not ok may hold NaN mass; an ok node always has a finite one.
    counts = {Status(s).name.lower(): int(np.sum(status.reshape(shape)[solved] == s))
              for s in np.unique(status.reshape(shape)[solved])}
    return channels, {"sample_status_counts": counts, "samples": int(solved.sum()), "posture": posture_info}


def posture_channels(lat: Lattice, config_q: np.ndarray, solved: np.ndarray,
                      node_shape: tuple[int, ...]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``q_node_<i>`` (the node postures of the free joints) and ``posture_tolerance`` channels, and metadata.

    The interpolation error of the node postures is measured at the solved configuration sub-samples;
    a build without any (``interior = "none"``) solves the IK at the cell centres for it here.
    """
    spec = lat.spec
    limits = robot_limits(spec.robot, spec.limits, spec.urdf)
    joints = free_joints(spec.mode, limits.joint_names, [a.name for a in spec.config_axes])
    nc = lat.n_config
    odd_any = (np.indices(solved.shape) % 2).any(axis=0)
    if spec.mode == "position" and spec.posture_tolerance > 0 and not (solved & odd_any).any():
        ev = Evaluator(spec)
        for c in np.argwhere((np.indices(solved.shape) % 2).all(axis=0)):
            try:
                config_q[tuple(c)] = ev.configuration(lat.config_value(c))
            except UnreachableError:
                continue
            solved[tuple(c)] = True
    error = interpolation_error(config_q, solved, joints)
    tolerance = recorded_tolerance(spec.posture_tolerance, error)
    node_q = config_q[tuple(slice(None, None, 2) for _ in range(nc))]  # (config node shape) + (nq,)
    expand = (slice(None),) * nc + (None,) * (len(node_shape) - nc)
    channels: dict[str, np.ndarray] = {}
    for j in joints:
        channels[f"{POSTURE_CHANNEL_PREFIX}{j}"] = np.ascontiguousarray(np.broadcast_to(
            node_q[..., j][expand], node_shape), dtype=np.float32)
    channels["posture_tolerance"] = np.full(node_shape, round_down_float32(np.array([tolerance]))[0],
                                            dtype=np.float32)
    info = {
        "tolerance_rad": tolerance, "certified_radius_rad": spec.posture_tolerance,
        "interpolation_error_rad": error, "interpolation_points": int((solved & odd_any).sum()),
        "free_joints": list(joints), "free_joint_names": [limits.joint_names[j] for j in joints],
        "channels": [f"{POSTURE_CHANNEL_PREFIX}{j}" for j in joints] + ["posture_tolerance"],
        "rule": CERTIFICATION_RULE,
    }
    return channels, info


def table_metadata(spec: GridSpec, extra: dict[str, Any]) -> dict[str, Any]:
    """The table's metadata: the spec, the rules that made it and the code tables, with ``extra``."""
    limits = robot_limits(spec.robot, spec.limits, spec.urdf)
    return {
        "kind": "impact safe-velocity table",
        "impact_version": __version__,
        "spec": spec.canonical(),
        "spec_sha256": spec.digest(),
        "robust": spec.robust,
        "normal": list(spec.normal),
        "joint_names": list(limits.joint_names),
        "mode": spec.mode,
        "planner": {"horizon": spec.horizon, "dt": spec.dt, "f_des": spec.force, "force_max": spec.force_max,
                    "solver": spec.solver, "between_samples": spec.between_samples, "secondary": "none"},
        "conservative": {"rule": PROGRAMME_RULES.get(spec.node_rule, CONSERVATIVE_RULE),
                         "node_rule": spec.node_rule, "interior": spec.interior},
        "margin_source": "none (0 m/s until `impact tables verify --certify`)",
        "binding_codes": {str(int(b)): b.name.lower() for b in Binding},
        "status_codes": {str(int(s)): s.name.lower() for s in Status},
        **extra,
    }
