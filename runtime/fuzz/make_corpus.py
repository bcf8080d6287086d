"""Write the fuzzer's seed corpus: a few small valid tables and broken ones (runtime/fuzz/corpus/).

Usage: ``python runtime/fuzz/make_corpus.py [OUTDIR]`` (default: the corpus folder beside this file).
Also one metadata text with a grid spec's robot fields (the harness reads every input as metadata too).
Deterministic: the same files every run, so the committed corpus can be regenerated and compared.
"""
from __future__ import annotations

import struct
import sys
import zlib
from pathlib import Path

import numpy as np

from impact.tables import Axis, Status, encode_table


def _crc(body: bytes) -> bytes:
    return body[:-4] + struct.pack("<I", zlib.crc32(body[:-4]))


def valid_tables() -> dict[str, bytes]:
    rng = np.random.default_rng(1)
    out = {}
    one = [Axis.regular("x", "m", 0.0, 1.0, 3)]
    out["one_axis"] = encode_table(one, {"v_safe": np.array([0.5, 0.25, 0.75], np.float32),
                                         "status": np.zeros(3, np.uint8)}, {"k": 1})
    axes = [Axis.regular("x", "m", 0.3, 0.5, 3), Axis.regular("y", "m", 0.0, 0.0, 1),
            Axis.regular("z", "m", 0.1, 0.3, 2), Axis.regular("stiffness", "N/m", 500.0, 5000.0, 3),
            Axis.regular("damping", "N s/m", 5.0, 40.0, 2)]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.1, 1.0, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    status[1, 0, 1, 2, 0] = Status.INFEASIBLE
    mass = rng.uniform(1.0, 3.0, shape).astype(np.float32)
    mass[status != 0] = np.nan
    out["position_kd"] = encode_table(axes, {"v_safe": v_max * np.float32(0.9), "v_max": v_max,
                                             "effective_mass": mass, "status": status,
                                             "binding": rng.integers(0, 5, shape).astype(np.uint8)},
                                      {"spec": {"mode": "position", "dt": 0.025}, "note": "Zürich"}, margin=0.01)
    mixed = [Axis.regular("x", "m", -0.2, 0.6, 3), Axis.discrete("material", ["dice", "foam", "cup"])]
    out["discrete_material"] = encode_table(mixed, {"v_safe": rng.uniform(0, 1, (3, 3)).astype(np.float32),
                                                    "status": np.zeros((3, 3), np.uint8)})
    joints = [Axis.regular("panda_joint2", "rad", -0.5, 0.5, 3), Axis.regular("stiffness", "N/m", 1e3, 4e3, 2)]
    shape = (3, 2)
    chans = {"v_safe": rng.uniform(0.1, 0.8, shape).astype(np.float32), "status": np.zeros(shape, np.uint8),
             "posture_tolerance": np.full(shape, 0.02, np.float32)}
    for i in range(7):
        chans[f"q_node_{i}"] = np.full(shape, 0.1 * i, np.float32)
    chans["q_node_1"] = np.repeat(np.linspace(-0.5, 0.5, 3, dtype=np.float32)[:, None], 2, axis=1)
    tool = [0.8, -0.6, 0.0, 0.0, 0.6, 0.8, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, -0.02, 0.11, 1.0]
    out["built_for"] = encode_table(one, {"v_safe": np.array([0.5, 0.25, 0.75], np.float32),
                                          "status": np.zeros(3, np.uint8)},
                                    {"spec": {"robot": "fr3", "payload_mass": 0.73, "tool_frame": "fr3_ee",
                                              "f_t_ee": tool, "mode": "position"}, "provenance": {"robot": "x"}})
    out["joint_posture"] = encode_table(joints, chans, {"spec": {"mode": "joint"}},
                                        units={f"q_node_{i}": "rad" for i in range(7)} | {"posture_tolerance": "rad"})
    return out


def broken_tables(valid: dict[str, bytes]) -> dict[str, bytes]:
    good = valid["position_kd"]
    out = {"truncated": good[: len(good) // 2], "flipped_crc": good[:-1] + bytes([good[-1] ^ 1])}
    wide = bytearray(valid["one_axis"])
    struct.pack_into("<dd", wide, 48 + 3 + 3 + 8, -1e308, 1e308)  # x: width overflows
    out["width_overflow"] = _crc(bytes(wide))
    many = bytearray(valid["discrete_material"])
    struct.pack_into("<I", many, 28, 2 ** 25)  # n_channels
    out["huge_channel_count"] = _crc(bytes(many))
    deep = bytearray(valid["one_axis"])
    at = deep.index(b'{"k":1}')
    deep[at:at + 7] = b'{"k":[]'  # metadata that is not JSON
    out["bad_metadata"] = _crc(bytes(deep))
    return out


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    valid = valid_tables()
    files = {f"valid_{k}.imptab": v for k, v in valid.items()}
    files |= {f"broken_{k}.imptab": v for k, v in broken_tables(valid).items()}
    # the robot fields as metadata text alone (impact/built_for.hpp reads every input as such too)
    files["text_spec_hand.json"] = (b'{"spec":{"f_t_ee":null,"payload_mass":0.0,"robot":"fr3",'
                                    b'"tool_frame":"fr3_\\u0065e"},"z":[[1e-400]]}')
    for name, data in sorted(files.items()):
        (out / name).write_bytes(data)
    print(f"wrote {len(files)} seed files to {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "corpus")
