"""Table file format: round trip, determinism, byte layout, refusal of damaged files."""
from __future__ import annotations

import json
import struct
import zlib

import numpy as np
import pytest

from impact.errors import OutputExistsError, TableError
from impact.tables import FORMAT_VERSION, Axis, AxisKind, DType, Status, Table, encode_table, write_table


def make_inputs(seed: int = 0):
    rng = np.random.default_rng(seed)
    axes = [
        Axis.regular("x", "m", 0.3, 0.7, 5),
        Axis.regular("y", "m", -0.25, 0.25, 4),
        Axis.regular("z", "m", 0.2, 0.2, 1),
        Axis.discrete("material", ["dice", "sponge", "suction cup 30 mm"]),
    ]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.2, 1.2, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    status[1, 2, 0, 1] = Status.UNREACHABLE
    status[4, 0, 0, 2] = Status.INFEASIBLE
    mass = rng.uniform(1.0, 4.0, shape).astype(np.float32)
    mass[1, 2, 0, 1] = np.nan  # allowed where the node is not ok
    channels = {
        "v_safe": (v_max * 0.8).astype(np.float32),
        "v_max": v_max,
        "effective_mass": mass,
        "binding": rng.integers(0, 7, shape).astype(np.uint8),
        "status": status,
    }
    metadata = {"spec": {"horizon_steps": 20, "dt_s": 0.025}, "note": "Zürich ü", "seed": seed}
    return axes, channels, metadata


def test_round_trip_of_every_field(tmp_path):
    axes, channels, metadata = make_inputs()
    path = tmp_path / "t.imptab"
    write_table(path, axes, channels, metadata, margin=0.0125)
    table = Table.open(path)
    assert table.axes == tuple(axes)
    assert table.axes[3].labels == ("dice", "sponge", "suction cup 30 mm")
    assert table.axes[3].kind == AxisKind.DISCRETE
    assert [(c.name, c.unit, c.dtype) for c in table.channels] == [
        ("v_safe", "m/s", DType.FLOAT32), ("v_max", "m/s", DType.FLOAT32), ("effective_mass", "kg", DType.FLOAT32),
        ("binding", "", DType.UINT8), ("status", "", DType.UINT8)]
    for name, values in channels.items():
        got = table.channel(name)
        assert got.shape == values.shape
        np.testing.assert_array_equal(got, values)  # NaN == NaN here
        assert got.dtype == (np.uint8 if name in ("binding", "status") else np.float32)
    assert table.metadata == metadata
    assert table.margin == 0.0125
    assert table.version == FORMAT_VERSION
    assert table.size_bytes == path.stat().st_size
    assert table.checksum == zlib.crc32(path.read_bytes()[:-4])


def test_same_inputs_give_the_same_bytes(tmp_path):
    axes, channels, metadata = make_inputs()
    reordered = dict(reversed(list(metadata.items())))
    a = encode_table(axes, channels, metadata, margin=0.01)
    b = encode_table(axes, {k: v.copy() for k, v in channels.items()}, reordered, margin=0.01)
    assert a == b
    write_table(tmp_path / "1.imptab", axes, channels, metadata, margin=0.01)
    write_table(tmp_path / "2.imptab", axes, channels, reordered, margin=0.01)
    assert (tmp_path / "1.imptab").read_bytes() == (tmp_path / "2.imptab").read_bytes() == a
    # different content gives different bytes
    channels["v_safe"][0, 0, 0, 0] *= 0.5
    assert encode_table(axes, channels, metadata, margin=0.01) != a


def test_byte_layout_matches_the_documented_offsets():
    axes, channels, metadata = make_inputs()
    data = encode_table(axes, channels, metadata, margin=0.5)
    magic, version, header_len, file_len, n_axes, n_channels, margin, meta_len, reserved = \
        struct.unpack_from("<8sIIQIIdII", data, 0)
    assert (magic, version, n_axes, n_channels, margin, reserved) == (b"IMPTABLE", 1, 4, 5, 0.5, 0)
    assert file_len == len(data) and header_len % 16 == 0
    assert struct.unpack_from("<I", data, len(data) - 4)[0] == zlib.crc32(data[:-4])
    # walk the axis and channel records by hand
    pos = 48

    def string():
        nonlocal pos
        (n,) = struct.unpack_from("<H", data, pos)
        text = data[pos + 2:pos + 2 + n].decode("utf-8")
        pos += 2 + n
        return text

    for axis in axes:
        assert string() == axis.name and string() == axis.unit
        kind, count, lo, hi = struct.unpack_from("<B3xIdd", data, pos)
        pos += 24
        assert (kind, count, lo, hi) == (int(axis.kind), axis.count, axis.min, axis.max)
        assert [string() for _ in range(count if kind == 1 else 0)] == list(axis.labels)
    offsets = {}
    for name in channels:
        assert string() == name
        string()
        dtype, offset, nbytes = struct.unpack_from("<B3xQQ", data, pos)
        pos += 20
        assert offset % 16 == 0 and offset >= header_len
        offsets[name] = (dtype, offset, nbytes)
    assert json.loads(data[pos:pos + meta_len].decode("utf-8")) == metadata
    assert not any(data[pos + meta_len:header_len])
    dtype, offset, nbytes = offsets["v_safe"]
    assert dtype == 1
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", channels["v_safe"].size, offset),
                                  channels["v_safe"].ravel())
    dtype, offset, nbytes = offsets["status"]
    assert dtype == 2 and nbytes == channels["status"].size
    np.testing.assert_array_equal(np.frombuffer(data, "u1", nbytes, offset), channels["status"].ravel())


@pytest.fixture
def good_bytes():
    axes, channels, metadata = make_inputs()
    return encode_table(axes, channels, metadata)


@pytest.mark.parametrize("where", ["payload", "header", "metadata", "checksum"])
def test_flipped_byte_is_refused(good_bytes, where):
    data = bytearray(good_bytes)
    header_len = struct.unpack_from("<I", data, 12)[0]
    index = {"payload": header_len + 37, "header": 60, "metadata": header_len - 20, "checksum": len(data) - 2}[where]
    data[index] ^= 0x10
    with pytest.raises(TableError, match="checksum|malformed"):
        Table.from_bytes(bytes(data))


@pytest.mark.parametrize("keep", [0, 3, 8, 11, 30, 47, 200, -100, -1])
def test_truncated_file_is_refused(good_bytes, keep, tmp_path):
    data = good_bytes[:keep] if keep >= 0 else good_bytes[:len(good_bytes) + keep]
    path = tmp_path / "cut.imptab"
    path.write_bytes(data)
    with pytest.raises(TableError, match="truncated"):
        Table.open(path)


def test_trailing_bytes_are_refused(good_bytes):
    with pytest.raises(TableError, match="unexpected bytes"):
        Table.from_bytes(good_bytes + b"\0")


def test_wrong_version_is_refused(good_bytes):
    data = bytearray(good_bytes)
    struct.pack_into("<I", data, 8, 2)
    data[-4:] = struct.pack("<I", zlib.crc32(bytes(data[:-4])))  # valid checksum: the version alone is wrong
    with pytest.raises(TableError, match="version 2 is not supported"):
        Table.from_bytes(bytes(data))


def test_wrong_magic_is_refused(good_bytes, tmp_path):
    with pytest.raises(TableError, match="not an impact table"):
        Table.from_bytes(b"NOTATABL" + good_bytes[8:])
    path = tmp_path / "a.csv"
    path.write_text("x,y\n1,2\n")
    with pytest.raises(TableError, match="not an impact table"):
        Table.open(path)


def test_missing_file_is_a_table_error(tmp_path):
    with pytest.raises(TableError, match="does not exist"):
        Table.open(tmp_path / "nope.imptab")


def test_write_refuses_existing_file_and_leaves_nothing_on_error(tmp_path):
    axes, channels, metadata = make_inputs()
    path = tmp_path / "t.imptab"
    write_table(path, axes, channels, metadata)
    with pytest.raises(OutputExistsError):
        write_table(path, axes, channels, metadata)
    write_table(path, axes, channels, {"new": True}, force=True)
    assert Table.open(path).metadata == {"new": True}
    bad = dict(channels, v_safe=channels["v_safe"][:-1])
    with pytest.raises(TableError, match="shape"):
        write_table(tmp_path / "bad.imptab", axes, bad, metadata)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.imptab"]


def _broken(axes, channels, **change):
    channels = {k: v.copy() for k, v in channels.items()}
    channels.update(change)
    return channels


def test_invalid_contents_are_rejected_naming_the_problem():
    axes, channels, metadata = make_inputs()
    cases = [
        (_broken(axes, {k: v for k, v in channels.items() if k != "status"}), "no 'status' channel"),
        (_broken(axes, channels, status=np.full(channels["status"].shape, 3, np.uint8)), "not a node status"),
        (_broken(axes, channels, v_safe=-channels["v_safe"]), "negative"),
        (_broken(axes, channels, v_safe=channels["v_max"] * 1.01), "exceeds 'v_max'"),
        (_broken(axes, channels, v_safe=np.full(channels["v_safe"].shape, np.nan, np.float32)), "not finite"),
        (_broken(axes, channels, binding=channels["binding"] + 0.5), "not integers"),
        (_broken(axes, channels, v_max=np.full(channels["v_max"].shape, np.inf, np.float32)), "not finite"),
    ]
    for bad, message in cases:
        with pytest.raises(TableError, match=message):
            encode_table(axes, bad, metadata)
    with pytest.raises(TableError, match="margin"):
        encode_table(axes, channels, metadata, margin=-0.1)
    with pytest.raises(TableError, match="min < max"):
        encode_table([Axis.regular("x", "m", 1.0, 0.0, 5)] + axes[1:], channels, metadata)
    with pytest.raises(TableError, match="1 to 8 axes"):
        encode_table([Axis.regular(f"a{i}", "", 0, 1 if i == 0 else 0, 2 if i == 0 else 1) for i in range(9)],
                     {"v_safe": np.zeros((2,) + (1,) * 8, np.float32), "status": np.zeros((2,) + (1,) * 8, np.uint8)})
    with pytest.raises(TableError, match="cannot be written"):
        encode_table(axes, channels, {"bad": float("nan")})


def test_the_documented_example_is_what_the_writer_writes():
    """docs/table-format.md shows a 216-byte file byte by byte: it must stay true."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "table-format.md").read_text()
    block = doc.split("## Minimal example", 1)[1].split("```", 2)[1]
    hexdump = "".join("".join(line[10:50].split()) for line in block.strip().splitlines())
    documented = bytes.fromhex(hexdump)
    axes = [Axis.regular("x", "m", 0.0, 1.0, 2), Axis.discrete("material", ["a", "b"])]
    channels = {"v_safe": np.array([[0.5, 0.25], [0.75, 0.0]], np.float32),
                "status": np.array([[0, 0], [0, 4]], np.uint8)}
    assert documented == encode_table(axes, channels, {"k": 1}, margin=0.0)
    table = Table.from_bytes(documented)
    assert table.lookup_one([0.5, 0]).value == pytest.approx(0.625)  # halfway between 0.5 and 0.75
    assert table.lookup_one([0.5, 1]).status == Status.UNREACHABLE  # the cell touches the status-4 node


def test_overlapping_blocks_are_refused_even_with_a_valid_checksum(good_bytes):
    """A consistent-looking header whose second block aliases the first is a layout error."""
    data = bytearray(good_bytes)
    table = Table.from_bytes(good_bytes)
    # locate the v_max channel record's offset field: it follows its name, unit and the dtype/pad bytes
    name = b"\x05\x00v_max\x03\x00m/s"
    pos = data.index(name) + len(name) + 4
    first = b"\x06\x00v_safe\x03\x00m/s"
    v_safe_offset = struct.unpack_from("<Q", data, data.index(first) + len(first) + 4)[0]
    struct.pack_into("<Q", data, pos, v_safe_offset + 16)
    data[-4:] = struct.pack("<I", zlib.crc32(bytes(data[:-4])))
    assert table.channel("v_max").size * 4 > 16
    with pytest.raises(TableError, match="overlap"):
        Table.from_bytes(bytes(data))
