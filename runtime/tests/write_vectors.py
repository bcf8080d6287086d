"""Write the test vectors that the C++ tests must match bit for bit.

Usage: ``python runtime/tests/write_vectors.py OUTDIR``. Writes table files,
query/answer vectors computed by the Python reader (``impact.tables.Table``),
damaged files with the status the C++ reader must refuse them with, and
recursive-least-squares checkpoints computed by batch least squares, tables
built by ``impact tables build`` for three robots (built_for_vectors.py), plus
``manifest.txt`` listing them. Doubles are written as exact hex floats
(``float.hex``), float32 answers as their 8-hex-digit bit patterns.
"""
from __future__ import annotations

import struct
import sys
import zlib
from pathlib import Path

import numpy as np

from impact.tables import Axis, Status, Table, encode_table


def cont4(rng: np.random.Generator) -> tuple[list[Axis], dict[str, np.ndarray], float]:
    axes = [Axis.regular("x", "m", 0.3, 0.7, 9), Axis.regular("y", "m", -0.3, 0.3, 7),
            Axis.regular("z", "m", 0.1, 0.5, 5), Axis.regular("stiffness", "N/m", 500.0, 5000.0, 4)]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.05, 1.6, shape).astype(np.float32)
    v_safe = (v_max * rng.uniform(0.6, 1.0, shape)).astype(np.float32)
    v_safe = np.minimum(v_safe, v_max)
    v_safe.flat[rng.integers(0, v_safe.size, 20)] = 0.0
    status = np.zeros(shape, np.uint8)
    status[3, 2, 1, 0] = Status.UNREACHABLE
    status[8, 6, 4, 3] = Status.INFEASIBLE
    status[0, 3, 2, 2] = Status.SOLVER_FAILED
    mass = rng.uniform(0.8, 5.0, shape).astype(np.float32)
    mass[status != 0] = np.nan
    channels = {"v_safe": v_safe, "v_max": v_max, "effective_mass": mass,
                "binding": rng.integers(0, 6, shape).astype(np.uint8), "status": status}
    return axes, channels, 0.0123


def mixed(rng: np.random.Generator) -> tuple[list[Axis], dict[str, np.ndarray], float]:
    axes = [Axis.regular("x", "m", -0.2, 0.6, 6), Axis.regular("y", "m", 0.05, 0.05, 1),
            Axis.regular("z", "m", 0.15, 0.45, 4), Axis.discrete("material", ["dice", "sponge", "cup 30 mm"])]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.1, 1.2, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    status[2, 0, 1, 1] = Status.NOT_COMPUTED
    return axes, {"v_safe": (v_max * np.float32(0.9)).astype(np.float32), "v_max": v_max, "status": status}, 0.0


def posture(rng: np.random.Generator) -> tuple[list[Axis], dict[str, np.ndarray], float]:
    """A position table with node postures (q_node_0..6) and a per-node posture tolerance, as a build writes."""
    axes = [Axis.regular("x", "m", 0.3, 0.6, 4), Axis.regular("y", "m", -0.2, 0.2, 3),
            Axis.regular("z", "m", 0.1, 0.4, 3), Axis.discrete("material", ["foam", "dice"])]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.2, 1.2, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    status[2, 1, 0, :] = Status.UNREACHABLE
    channels: dict[str, np.ndarray] = {"v_safe": (v_max * np.float32(0.9)).astype(np.float32), "v_max": v_max}
    grid = np.stack(np.meshgrid(*[a.nodes() for a in axes[:3]], indexing="ij"), axis=-1)  # (4, 3, 3, 3)
    for j in range(7):
        q = 0.3 * j - 1.0 + grid @ rng.uniform(-2.0, 2.0, 3) + rng.normal(0.0, 0.05, grid.shape[:3])
        q = np.repeat(q[..., None], shape[3], axis=3).astype(np.float32)
        q[status != 0] = np.nan  # no posture at an unreachable node
        channels[f"q_node_{j}"] = q
    channels["posture_tolerance"] = rng.uniform(0.01, 0.03, shape).astype(np.float32)
    channels["status"] = status
    return axes, channels, 0.004


def measured_postures(table: Table, pts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Joint angles near the interpolated node postures: inside, outside and at the tolerance, and NaN/inf."""
    qhat = np.column_stack([table.lookup(pts, f"q_node_{j}").value.astype(np.float64) for j in range(7)])
    n = len(pts)
    kind = rng.integers(0, 4, n)
    scale = np.where(kind == 0, 0.009, np.where(kind == 1, 0.04, 0.02))[:, None]  # tolerance is 0.01-0.03 rad
    q = qhat + rng.uniform(-1.0, 1.0, (n, 7)) * scale
    q[np.isnan(q)] = 0.0  # where the point is outside or unreachable: any angles
    special = kind == 3
    q[special, rng.integers(0, 7, int(special.sum()))] = rng.choice([np.nan, np.inf, -np.inf, 0.0], int(special.sum()))
    return q


def write_checked_vectors(path: Path, table: Table, pts: np.ndarray, q: np.ndarray) -> None:
    r = table.lookup_checked(pts, q)
    lines = [f"{pts.shape[0]} {pts.shape[1]} {q.shape[1]}"]
    for p, qq, b, s in zip(pts, q, r.value.view(np.uint32), r.status):
        lines.append(" ".join(float(v).hex() for v in p) + " " + " ".join(float(v).hex() for v in qq)
                     + f" {int(b):08x} {int(s)}")
    path.write_text("\n".join(lines) + "\n")


def queries(axes: list[Axis], rng: np.random.Generator, n_random: int) -> np.ndarray:
    """In-range random points, nodes, box corners, boundaries, out-of-range, NaN/inf, bad indices."""
    d = len(axes)
    cols = [rng.integers(0, a.count, n_random).astype(float) if a.kind.name == "DISCRETE"
            else rng.uniform(a.min, a.max, n_random) for a in axes]
    rows = [np.column_stack(cols)]
    grid = np.stack(np.meshgrid(*[a.nodes() for a in axes], indexing="ij"), axis=-1).reshape(-1, d)
    rows.append(grid[rng.permutation(len(grid))[:600]])
    ends = np.stack(np.meshgrid(*[[a.min, a.max] for a in axes], indexing="ij"), axis=-1).reshape(-1, d)
    rows.append(ends)
    centre = np.array([a.nodes()[a.count // 2] for a in axes])
    special = []
    for i, a in enumerate(axes):
        bad = [np.nan, np.inf, -np.inf]
        if a.kind.name == "DISCRETE":
            bad += [-1.0, float(a.count), 0.5, a.count - 1 + 1e-9, 1e300]
        else:
            bad += [np.nextafter(a.min, -np.inf), np.nextafter(a.max, np.inf), a.min - 1.0, a.max + 1.0, -1e300]
            bad += [np.nextafter(a.min, np.inf), np.nextafter(a.max, -np.inf)]  # just inside
        for value in bad:
            p = centre.copy()
            p[i] = value
            special.append(p)
    two = centre.copy()
    two[0], two[-1] = np.nan, 1e9  # two problems at once: the larger code wins
    special.append(two)
    rows.append(np.array(special))
    return np.concatenate(rows)


def write_lookup_vectors(path: Path, table: Table, channel: str, pts: np.ndarray) -> None:
    r = table.lookup(pts, channel)
    bits = r.value.view(np.uint32)
    lines = [f"{pts.shape[0]} {pts.shape[1]}"]
    for p, b, s in zip(pts, bits, r.status):
        lines.append(" ".join(float(v).hex() for v in p) + f" {int(b):08x} {int(s)}")
    path.write_text("\n".join(lines) + "\n")


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def write_pose_vectors(path: Path, table: Table, pts: np.ndarray, rng: np.random.Generator) -> None:
    """O_T_EE (column-major, translation = the x, y, z coordinates) plus the other coordinates."""
    ix = [table.axis_index(n) for n in ("x", "y", "z")]
    others = [i for i in range(len(table.axes)) if i not in ix]
    r = table.lookup(pts)
    lines = [f"{pts.shape[0]} {len(others)}"]
    for p, value, s in zip(pts, r.value.view(np.uint32), r.status):
        T = np.eye(4)
        T[:3, :3] = random_rotation(rng)
        T[:3, 3] = p[ix]
        col_major = T.T.reshape(-1)  # libfranka: element (row, col) at index 4 * col + row
        lines.append(" ".join(float(v).hex() for v in col_major) + " " +
                     " ".join(float(p[i]).hex() for i in others) + f" {int(value):08x} {int(s)}")
    path.write_text("\n".join(lines) + "\n")


def write_rls_vectors(path: Path, rng: np.random.Generator) -> None:
    """Samples of f = k z + d zd + noise and the batch estimates F S^T (S S^T + lambda I)^-1 at checkpoints."""
    k_true, d_true, lam = 2400.0, 18.0, 1e-9
    n = 2000
    t = np.arange(n) * 1e-3
    z = 0.004 * (1.0 - np.cos(2 * np.pi * 1.3 * t)) + rng.normal(0, 2e-5, n)
    zd = 0.004 * 2 * np.pi * 1.3 * np.sin(2 * np.pi * 1.3 * t) + rng.normal(0, 1e-3, n)
    f = k_true * z + d_true * zd + rng.normal(0, 0.5, n)
    checkpoints = [3, 10, 100, 1000, n]
    lines = [f"{n} {float(lam).hex()} {len(checkpoints)}"]
    lines += [f"{float(a).hex()} {float(b).hex()} {float(c).hex()}" for a, b, c in zip(z, zd, f)]
    for m in checkpoints:
        S = np.vstack([z[:m], zd[:m]])  # (2, m): eq. 16
        F = f[:m][None, :]
        E = np.linalg.solve(S @ S.T + lam * np.eye(2), (F @ S.T).T).T  # eq. 18, regularised
        lines.append(f"{m} {float(E[0, 0]).hex()} {float(E[0, 1]).hex()}")
    path.write_text("\n".join(lines) + "\n")


def damaged(good: bytes) -> dict[str, tuple[bytes, str]]:
    header_len = struct.unpack_from("<I", good, 12)[0]
    flip = bytearray(good)
    flip[header_len + 101] ^= 0x04
    version = bytearray(good)
    struct.pack_into("<I", version, 8, 7)
    version[-4:] = struct.pack("<I", zlib.crc32(bytes(version[:-4])))
    overlap = bytearray(good)  # v_max's block moved onto v_safe's, checksum recomputed
    first, second = b"\x06\x00v_safe\x03\x00m/s", b"\x05\x00v_max\x03\x00m/s"
    v_safe_offset = struct.unpack_from("<Q", overlap, overlap.index(first) + len(first) + 4)[0]
    struct.pack_into("<Q", overlap, overlap.index(second) + len(second) + 4, v_safe_offset + 16)
    overlap[-4:] = struct.pack("<I", zlib.crc32(bytes(overlap[:-4])))
    bad_status = bytearray(good)  # a status code that is not a node status, checksum recomputed
    status_rec = b"\x06\x00status\x00\x00"
    status_offset = struct.unpack_from("<Q", bad_status, bad_status.index(status_rec) + len(status_rec) + 4)[0]
    bad_status[status_offset + 5] = 3
    bad_status[-4:] = struct.pack("<I", zlib.crc32(bytes(bad_status[:-4])))
    return {
        "overlapping_blocks.imptab": (bytes(overlap), "bad_layout"),
        "bad_status_code.imptab": (bytes(bad_status), "bad_data"),
        "flipped_payload.imptab": (bytes(flip), "bad_checksum"),
        "truncated_half.imptab": (good[:len(good) // 2], "truncated"),
        "truncated_header.imptab": (good[:30], "truncated"),
        "truncated_last_byte.imptab": (good[:-1], "truncated"),
        "empty.imptab": (b"", "truncated"),
        "wrong_version.imptab": (bytes(version), "bad_version"),
        "wrong_magic.imptab": (b"IMPTABLX" + good[8:], "bad_magic"),
        "trailing_byte.imptab": (good + b"\x00", "size_mismatch"),
    }


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20210530)
    manifest = []
    for name, make, channels in (("cont4", cont4, ("v_safe", "v_max", "effective_mass")),
                                 ("mixed", mixed, ("v_safe", "v_max")),
                                 ("posture", posture, ("v_safe", "q_node_3"))):
        axes, chans, margin = make(rng)
        data = encode_table(axes, chans, {"test_vectors": name}, margin=margin)
        (out / f"{name}.imptab").write_bytes(data)
        table = Table.from_bytes(data, name)
        pts = queries(axes, rng, 4000)
        for ch in channels:
            vec = out / f"{name}.{ch}.vectors"
            write_lookup_vectors(vec, table, ch, pts)
            manifest.append(f"lookup {name}.imptab {ch} {vec.name}")
        checked = out / f"{name}.checked.vectors"  # posture-checked lookups (cont4: no posture data)
        q = measured_postures(table, pts, rng) if name == "posture" else rng.uniform(-2.0, 2.0, (len(pts), 7))
        write_checked_vectors(checked, table, pts, q)
        manifest.append(f"checked {name}.imptab {checked.name}")
        if name == "posture":
            continue
        pose = out / f"{name}.pose.vectors"
        write_pose_vectors(pose, table, pts[:1500], rng)
        manifest.append(f"pose {name}.imptab {pose.name}")
        if name == "cont4":
            for fname, (raw, expected) in damaged(data).items():
                (out / fname).write_bytes(raw)
                manifest.append(f"refuse {fname} {expected}")
    manifest.append("refuse no_such_file.imptab io_error")
    write_rls_vectors(out / "rls.vectors", rng)
    manifest.append("rls rls.vectors")
    from built_for_vectors import write_built_for  # beside this file: here, so tests can import this module

    manifest += write_built_for(out)  # tables of three robots by the real builder (test_built_for.cpp)
    (out / "manifest.txt").write_text("\n".join(manifest) + "\n")
    print(f"wrote {len(manifest)} test vector sets to {out}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: write_vectors.py OUTDIR")
    main(Path(sys.argv[1]))
