"""`impact tables inspect` and `impact tables lookup` runs: a table's header, one query.

The options and help are declared in :mod:`impact.cli.tables_query`, whose command imports this module when it runs
(and not for --help: see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from impact.cli.common import parse_vector, print_json
from impact.cli.streams import result_line
from impact.errors import InputError
from impact.tables.format import AxisKind, Status
from impact.tables.material_query import material_query
from impact.tables.reader import Table

MATERIAL_AXES = ("stiffness", "damping", "max_penetration")


def run_inspect(
    *, table_file: Path, json_out: bool,
) -> None:
    """`impact tables inspect` with the values of its options (declared in :mod:`impact.cli.tables_query`)."""
    table = Table.open(table_file)
    info = table.describe()
    info["summary"] = _summary(table)
    if json_out:
        print_json(info)
        return
    result_line("\n".join(_header_lines(table_file, table, info["summary"])))


def run_lookup(
    *, table_file: Path, position: str | None, q: str | None, material: str | None, stiffness: float | None,
    damping: float | None, max_penetration: float | None, json_out: bool,
) -> None:
    """`impact tables lookup` with the values of its options (declared in :mod:`impact.cli.tables_query`)."""
    table = Table.open(table_file)
    measured = None if q is None else _joint_angles(table, q)
    coords = _configuration(table_file, table, position, measured)
    given = {"stiffness": stiffness, "damping": damping, "max_penetration": max_penetration}
    chosen = material_query(table, str(table_file), material, given)
    coords.update(chosen.coords)
    out_of_range = list(chosen.outside)
    answer = _answer(table, coords, measured, out_of_range)
    if json_out:
        print_json(answer)
    elif answer["ok"]:
        checked = "posture checked" if measured is not None else \
            "posture not checked: valid only at the table's node posture; give --q"
        result_line(f"v_safe = {answer['v_safe']:.4f} m/s (status ok; margin {table.margin:.3g} m/s; {checked})")
    else:
        result_line(f"v_safe = 0 m/s: status {answer['status']}" +
                    (f" ({answer['reason']})" if "reason" in answer else ""))


def _summary(table: Table) -> dict[str, Any]:
    status = np.asarray(table.channel("status"))
    v = np.asarray(table.channel("v_safe"), dtype=float)
    ok = status == Status.OK
    out: dict[str, Any] = {"nodes": int(status.size), "status_counts": {
        Status(int(s)).name.lower(): int(np.sum(status == s)) for s in np.unique(status)}}
    if np.any(ok):
        out["v_safe_m_per_s"] = {"min": float(v[ok].min()), "median": float(np.median(v[ok])),
                                 "max": float(v[ok].max())}
        if any(c.name == "v_max" for c in table.channels):
            vm = np.asarray(table.channel("v_max"), dtype=float)
            pos = ok & (vm > 0)
            if np.any(pos):
                out["v_safe_over_v_max_median"] = float(np.median(v[pos] / vm[pos]))
    return out


def _header_lines(table_file: Path, table: Table, s: Mapping[str, Any]) -> list[str]:
    lines = [f"{table_file}: impact table format v{table.version}, {table.size_bytes} bytes, "
             f"CRC-32 {table.checksum:08x}, margin {table.margin:.6g} m/s"]
    for a in table.axes:
        if a.labels:
            lines.append(f"  axis {a.name}: discrete, {a.count} labels: {', '.join(a.labels)}")
        else:
            lines.append(f"  axis {a.name}: {a.count} nodes from {a.min:.6g} to {a.max:.6g} {a.unit}")
    lines.append("  channels: " + ", ".join(f"{c.name} ({c.dtype.name.lower()}{', ' + c.unit if c.unit else ''})"
                                            for c in table.channels))
    lines.append(f"  nodes: {s['nodes']}; status: {s['status_counts']}")
    if "v_safe_m_per_s" in s:
        v = s["v_safe_m_per_s"]
        lines.append(f"  v_safe: min {v['min']:.4f}, median {v['median']:.4f}, max {v['max']:.4f} m/s"
                     + (f"; median v_safe/v_max {s['v_safe_over_v_max_median']:.3f}"
                        if "v_safe_over_v_max_median" in s else ""))
    return lines + _metadata_lines(table.metadata)


def _metadata_lines(meta: Mapping[str, Any]) -> list[str]:
    lines = []
    planner = meta.get("planner")
    if isinstance(planner, dict):
        lines.append(f"  planner: horizon {planner.get('horizon')}, dt {planner.get('dt')} s, solver "
                     f"{planner.get('solver')}, robust {meta.get('robust')}")
    cons = meta.get("conservative")
    if isinstance(cons, dict):
        lines.append(f"  conservative rule (interior sub-samples: {cons.get('interior')}): {cons.get('rule')}")
    posture = meta.get("posture")
    if isinstance(posture, dict):
        lines.append(f"  posture: checked joints {posture.get('free_joint_names')}, tolerance "
                     f"{posture.get('tolerance_rad')} rad (certified radius {posture.get('certified_radius_rad')} "
                     f"rad less interpolation error {posture.get('interpolation_error_rad')} rad); look it up with "
                     "the measured q (--q) on a robot")
    else:
        lines.append("  posture: no posture data (built before posture certification): posture-checked lookups "
                     "refuse; lookups hold only at the table's node postures")
    if "certification" in meta:
        c = meta["certification"]
        lines.append(f"  certified with {c.get('samples')} samples (seed {c.get('seed')}): raw worst overshoot "
                     f"{c.get('raw_worst_overshoot')} m/s, safety factor {c.get('safety_factor')}")
    return lines


def _joint_angles(table: Table, q: str) -> list[float]:
    """--q as one angle per joint of the table's robot."""
    measured = list(parse_vector(q, None, "--q"))
    robot_names = table.metadata.get("joint_names") or [f"panda_joint{i}" for i in range(1, len(measured) + 1)]
    if len(measured) != len(robot_names):
        raise InputError(f"--q: give {len(robot_names)} joint angles ({', '.join(robot_names)}), got {len(measured)}")
    return measured


def _configuration(table_file: Path, table: Table, position: str | None,
                   measured: list[float] | None) -> dict[str, float]:
    """The query's configuration coordinates: x, y, z from --position, or the joint axes from --q."""
    names = [a.name for a in table.axes]
    if position is not None:
        if "x" not in names:
            raise InputError(f"{table_file} is a table over joint axes {names}; give --q instead of --position")
        return dict(zip(("x", "y", "z"), parse_vector(position, 3, "--position"), strict=True))
    if measured is None:
        raise InputError("give the query: --position X,Y,Z (m) or --q Q1,...,Q7 (rad)")
    joint_axes = [n for n in names if n not in ("x", "y", "z", "material", *MATERIAL_AXES)]
    if not joint_axes:
        raise InputError(f"{table_file} is a table over tool positions; give --position X,Y,Z")
    robot_names = table.metadata.get("joint_names") or [f"panda_joint{i}" for i in range(1, len(measured) + 1)]
    by_name = dict(zip(robot_names, measured, strict=True))
    missing = [n for n in joint_axes if n not in by_name]
    if missing:
        raise InputError(f"--q gives {len(measured)} angles; the table needs {', '.join(missing)}")
    return {n: by_name[n] for n in joint_axes}


def _answer(table: Table, coords: Mapping[str, float], measured: list[float] | None,
            out_of_range: list[str]) -> dict[str, Any]:
    """The lookup's result as the JSON object `lookup --json` prints."""
    names = [a.name for a in table.axes]
    point = np.array([coords[n] for n in names], dtype=float)
    result = table.lookup_one(point) if measured is None else table.lookup_checked_one(point, measured)
    status = Status.OUT_OF_RANGE if out_of_range else result.status
    extras = {}
    if status == Status.OK:
        for ch in ("v_max", "effective_mass"):
            if any(c.name == ch for c in table.channels):
                extras[ch] = table.lookup_one(point, ch).value
    answer: dict[str, Any] = {
        "v_safe": 0.0 if out_of_range else result.value, "status": status.name.lower(), "status_code": int(status),
        "ok": status == Status.OK,
        "point": {n: (table.axes[i].labels[int(point[i])] if table.axes[i].kind == AxisKind.DISCRETE
                      and status != Status.BAD_INDEX else float(point[i])) for i, n in enumerate(names)},
        "margin": table.margin, "interpolated": extras, "posture_checked": measured is not None,
    }
    reason = _reason(table, status)
    if out_of_range:
        reason = "material outside the table: " + "; ".join(out_of_range)
    if reason is not None:
        answer["reason"] = reason
    return answer


def _reason(table: Table, status: Status) -> str | None:
    """Why a posture-checked lookup refused, in words (None for the other statuses)."""
    if status == Status.POSTURE_MISMATCH:
        posture = table.metadata.get("posture")
        tol = posture.get("tolerance_rad") if isinstance(posture, dict) else None
        tol_text = f"{tol:.6g} rad" if isinstance(tol, (int, float)) else "not recorded"
        return (f"the measured joint angles differ from the table's node posture by more than its "
                f"certified posture tolerance ({tol_text}); the table promises nothing for this posture")
    if status == Status.POSTURE_UNAVAILABLE:
        return ("the table holds no posture data (built before posture certification); rebuild it "
                "to look it up with measured joint angles")
    return None
