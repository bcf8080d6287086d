"""Table readers under hostile files: overflowing axes, corrupt counts, text rules, and the Python and C++
readers refusing the same files (issue 9, items 9-11).

Crafted files are valid tables with a few bytes changed and the CRC-32 recomputed, so that the checksum
does not hide the rule under test. The agreement test mutates valid tables a few thousand ways and runs the
C++ reader on each file through ``runtime/tests/check_file`` (built by scripts/test_cpp.sh; ctest runs this
test with ``IMPACT_CHECK_FILE`` set, see runtime/CMakeLists.txt).
"""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from impact.errors import TableError
from impact.tables import Axis, Status, Table, encode_table
from impact.tables.strict_json import MAX_DEPTH

PAD_KEY = "pad"


def _with_crc(body: bytes | bytearray) -> bytes:
    body = bytes(body[:-4])
    return body + struct.pack("<I", zlib.crc32(body))


def _table(meta_room: int = 0) -> bytes:
    """A small table: three regular axes (one of 1 node) and a discrete material axis, realistic metadata."""
    rng = np.random.default_rng(7)
    axes = [Axis.regular("x", "m", -1.0, 1.0, 4), Axis.regular("y", "m", 0.05, 0.05, 1),
            Axis.regular("stiffness", "N/m", 500.0, 5000.0, 3), Axis.discrete("material", ["foam", "cup é"])]
    shape = tuple(a.count for a in axes)
    v_max = rng.uniform(0.1, 1.0, shape).astype(np.float32)
    status = np.zeros(shape, np.uint8)
    status[3, 0, 2, 1] = Status.INFEASIBLE
    meta = {"spec": {"horizon": 20, "dt": 0.025, "axes": ["x", "y"], "robust": False, "none": None},
            "note": "Zürich", "margin_history": [0.0, 1.5e-3]}
    if meta_room:
        meta[PAD_KEY] = "a" * meta_room
    return encode_table(axes, {"v_safe": (v_max * np.float32(0.9)).astype(np.float32), "v_max": v_max,
                               "status": status}, meta, margin=0.001)


def _posture_table() -> bytes:
    """A joint table with node postures and a posture tolerance (standard channel, float32)."""
    axes = [Axis.regular("panda_joint2", "rad", -0.5, 0.5, 3), Axis.regular("stiffness", "N/m", 1e3, 4e3, 2)]
    chans = {"v_safe": np.array([[0.4, 0.3], [0.5, 0.2], [0.6, 0.1]], np.float32), "status": np.zeros((3, 2), np.uint8),
             "posture_tolerance": np.full((3, 2), 0.02, np.float32)}
    for i in range(7):
        chans[f"q_node_{i}"] = np.full((3, 2), 0.1 * i, np.float32)
    return encode_table(axes, chans, {"spec": {"mode": "joint"}}, units={f"q_node_{i}": "rad" for i in range(7)})


def _meta_span(data: bytes) -> tuple[int, int]:
    """(offset, length) of the metadata JSON."""
    meta_len = struct.unpack_from("<I", data, 40)[0]
    header_len = struct.unpack_from("<I", data, 12)[0]
    end = header_len
    while data[end - 1] == 0:
        end -= 1
    return end - meta_len, meta_len


def _with_metadata(text: bytes) -> bytes:
    """A valid table whose metadata bytes are `text` (padded with JSON whitespace to the room made for it)."""
    good = _table(meta_room=len(text) + 16)
    start, length = _meta_span(good)
    assert len(text) <= length
    out = bytearray(good)
    out[start:start + length] = text + b" " * (length - len(text))
    return _with_crc(out)


def _replace_same_length(data: bytes, old: bytes, new: bytes) -> bytes:
    assert len(old) == len(new) and data.count(old) >= 1
    out = bytearray(data)
    i = data.index(old)
    out[i:i + len(old)] = new
    return _with_crc(out)


def _axis_record_offset(data: bytes, name: bytes) -> int:
    """Offset of the kind byte of the axis called `name` (after its name and unit strings)."""
    i = data.index(struct.pack("<H", len(name)) + name) + 2 + len(name)
    (unit_len,) = struct.unpack_from("<H", data, i)
    return i + 2 + unit_len


# ----------------------------------------------------------------------------- item 9: axis widths

def test_axis_whose_width_overflows_is_refused_by_the_python_reader():
    good = _table()
    at = _axis_record_offset(good, b"x")
    bad = bytearray(good)
    struct.pack_into("<dd", bad, at + 8, -1e308, 1e308)
    bad = _with_crc(bad)
    # The arithmetic the old reader did at x = max: width inf, u = inf / inf = NaN (then an IndexError or NaN ok).
    width = 1e308 - -1e308
    assert math.isinf(width) and math.isnan((1e308 - -1e308) / width)
    with pytest.raises(TableError, match="width overflows"):
        Table.from_bytes(bad)
    with pytest.raises(TableError, match="width overflows"):  # the writer keeps the same rule
        encode_table([Axis.regular("x", "m", -1e308, 1e308, 3)],
                     {"v_safe": np.zeros(3, np.float32), "status": np.zeros(3, np.uint8)})


def test_axis_with_nodes_closer_than_double_resolution_is_refused():
    lo, hi = 1.0, float(np.nextafter(1.0, 2.0))  # width 2.2e-16: the middle node of 3 rounds onto a bound
    nodes = lo + (hi - lo) * np.arange(3) / 2
    assert nodes[1] in (lo, hi)  # independent check that the spacing is degenerate
    with pytest.raises(TableError, match="degenerate spacing"):
        encode_table([Axis.regular("x", "m", lo, hi, 3)],
                     {"v_safe": np.zeros(3, np.float32), "status": np.zeros(3, np.uint8)})
    good = _table()
    at = _axis_record_offset(good, b"x")
    bad = bytearray(good)
    struct.pack_into("<dd", bad, at + 8, lo, float(np.nextafter(np.nextafter(1.0, 2.0), 2.0)))  # 4 nodes, 2 ulp
    with pytest.raises(TableError, match="degenerate spacing"):
        Table.from_bytes(_with_crc(bad))
    # A narrow but resolvable axis stays valid and looks up exactly at its nodes.
    t = Table.from_bytes(encode_table([Axis.regular("x", "m", 1.0, 1.0 + 1e-9, 3)],
                                      {"v_safe": np.array([1, 2, 3], np.float32), "status": np.zeros(3, np.uint8)}))
    assert t.lookup_one([1.0 + 1e-9]).value == 3.0


# ----------------------------------------------------------------------------- item 10: counts bounded by the size

def test_a_3_kb_file_claiming_2_to_the_25_channels_is_refused_at_once():
    good = _table(meta_room=2400)
    assert 2900 < len(good) < 3300  # a 3 KB file
    bad = bytearray(good)
    struct.pack_into("<I", bad, 28, 2 ** 25)
    bad = _with_crc(bad)
    t0 = time.perf_counter()
    with pytest.raises(TableError, match="channel count field is corrupt"):
        Table.from_bytes(bad)
    assert time.perf_counter() - t0 < 0.5


def test_a_label_count_larger_than_the_header_is_refused_as_corrupt():
    good = _table()
    at = _axis_record_offset(good, b"material")
    bad = bytearray(good)
    struct.pack_into("<I", bad, at + 4, 0xFFFFFFF0)
    with pytest.raises(TableError, match="count field is corrupt"):
        Table.from_bytes(_with_crc(bad))


def test_a_flipped_byte_in_the_length_field_is_reported_as_a_corrupt_field_not_a_truncation():
    good = _table()
    bad = bytearray(good)
    bad[20] ^= 0x01  # file_len + 2**32: the old message said "truncated (3348 of 4294970644 bytes)"
    with pytest.raises(TableError, match="length field of the header is corrupt") as err:
        Table.from_bytes(bytes(bad))
    assert f"the file has {len(good)} bytes, the header says {len(good) + 2 ** 32}" in str(err.value)
    with pytest.raises(TableError, match="truncated or its length field is corrupt"):
        Table.from_bytes(good[:-10])


# ----------------------------------------------------------------------------- item 11: text rules

REFUSED_METADATA = {
    "nan": b'{"a":NaN}',
    "infinity": b'{"a":-Infinity}',
    "overflowing float": b'{"a":1e400}',
    "overflowing integer": b'{"a":' + b"9" * 400 + b"}",
    "nested 65 deep": b'{"a":' + b"[" * MAX_DEPTH + b"]" * MAX_DEPTH + b"}",
    "nested 5000 deep": b'{"a":' + b"[" * 5000 + b"]" * 5000 + b"}",
    "invalid utf-8": b'{"a":"\xff"}',
    "overlong utf-8": b'{"a":"\xc0\xaf"}',
    "utf-8 surrogate": b'{"a":"\xed\xa0\x80"}',
    "bom": b'\xef\xbb\xbf{"a":1}',
    "raw control character": b'{"a":"x\x01y"}',
    "trailing comma": b'{"a":1,}',
    "single quotes": b"{'a':1}",
    "top-level array": b"[1,2]",
    "comment": b'{"a":1}//x',
    "leading zero": b'{"a":01}',
    "bad escape": b'{"a":"\\x41"}',
    "short unicode escape": b'{"a":"\\u12"}',
    "only whitespace": b"   ",
}
ACCEPTED_METADATA = {
    "nested 64 deep": b'{"a":' + b"[" * (MAX_DEPTH - 1) + b"1" + b"]" * (MAX_DEPTH - 1) + b"}",
    "underflowing float": b'{"a":1e-400}',
    "largest double": b'{"a":1.7976931348623157e308,"b":-0e5}',
    "escaped lone surrogate": b'{"a":"\\ud800"}',
    "unicode text": '{"a":"Zürich 東京 \U0001f600"}'.encode(),
    "duplicate keys": b'{"a":1,"a":2}',
    "whitespace": b' \t\r\n{ "a" : [ 1 , 2.5e-3 , true , false , null ] } \n',
}


@pytest.mark.parametrize("case", sorted(REFUSED_METADATA))
def test_metadata_that_is_not_a_strict_json_object_is_refused_cleanly(case):
    with pytest.raises(TableError, match="metadata is not"):  # never RecursionError, ValueError, UnicodeError
        Table.from_bytes(_with_metadata(REFUSED_METADATA[case]))


@pytest.mark.parametrize("case", sorted(ACCEPTED_METADATA))
def test_strict_json_metadata_is_accepted(case):
    text = ACCEPTED_METADATA[case]
    t = Table.from_bytes(_with_metadata(text))
    assert t.metadata == json.loads(text.decode())


@pytest.mark.parametrize("old,new", [(b"\x01\x00x", b"\x01\x00\xff"), (b"\x06\x00cup \xc3\xa9", b"\x06\x00cup \xed\xa0"),
                                     (b"\x03\x00m/s", b"\x03\x00m\xc0s")])
def test_names_units_and_labels_that_are_not_utf8_are_refused(old, new):
    with pytest.raises(TableError, match="not UTF-8"):
        Table.from_bytes(_replace_same_length(_table(), old, new))


# ----------------------------------------------------------------------------- agreement with the C++ reader

def _check_file_binary() -> Path:
    path = os.environ.get("IMPACT_CHECK_FILE")
    if not path:
        pytest.skip("the C++ reader agreement runs in ctest (scripts/test_cpp.sh sets IMPACT_CHECK_FILE)")
    binary = Path(path)
    if not binary.is_file():
        pytest.fail(f"IMPACT_CHECK_FILE={path} is not a built check_file program")
    return binary


def _length_fields(data: bytes) -> list[tuple[int, str]]:
    """(offset, struct code) of every length, count and offset field, walked from the documented layout."""
    fields = [(12, "<I"), (16, "<Q"), (24, "<I"), (28, "<I"), (40, "<I")]
    n_axes, n_channels = struct.unpack_from("<II", data, 24)
    pos = 48

    def string() -> None:
        nonlocal pos
        fields.append((pos, "<H"))
        pos += 2 + struct.unpack_from("<H", data, pos)[0]

    for _ in range(n_axes):
        string()
        string()
        kind, count = struct.unpack_from("<B3xI", data, pos)
        fields.append((pos + 4, "<I"))
        pos += 24
        for _ in range(count if kind == 1 else 0):
            string()
    for _ in range(n_channels):
        string()
        string()
        fields += [(pos + 4, "<Q"), (pos + 12, "<Q")]
        pos += 20
    return fields


def _mutants(good: bytes, rng: np.random.Generator, n: int) -> list[bytes]:
    header_len = struct.unpack_from("<I", good, 12)[0]
    fields = _length_fields(good)
    deltas = [1, -1, 2, -2, 4, 8, -8, 16, -16, 256, -256, 65536, 2 ** 25, 2 ** 32]
    out = []
    for i in range(n):
        data = bytearray(good)
        kind = i % 10
        fix_crc = rng.random() < 0.9
        if kind <= 4:  # one byte set to a random value, mostly in the header
            at = int(rng.integers(0, header_len)) if rng.random() < 0.8 else int(rng.integers(0, len(good) - 4))
            data[at] = int(rng.integers(0, 256))
        elif kind <= 6:  # a bit flipped in a length / count / offset field
            at, code = fields[int(rng.integers(0, len(fields)))]
            width = struct.calcsize(code)
            data[at + int(rng.integers(0, width))] ^= 1 << int(rng.integers(0, 8))
        elif kind <= 8:  # a length / count / offset field changed by a delta
            at, code = fields[int(rng.integers(0, len(fields)))]
            width = struct.calcsize(code)
            value = struct.unpack_from(code, data, at)[0] + int(rng.choice(deltas)) * int(rng.choice([1, -1]))
            struct.pack_into(code, data, at, value % (1 << (8 * width)))
        else:  # truncated, extended, or a few bytes of the payload
            r = rng.random()
            if r < 0.3:
                data = data[:int(rng.integers(0, len(good)))]
                fix_crc = False
            elif r < 0.5:
                data += bytes(int(rng.integers(1, 64)))
                fix_crc = False
            else:
                for _ in range(int(rng.integers(1, 4))):
                    data[int(rng.integers(header_len, len(good) - 4))] = int(rng.integers(0, 256))
        if fix_crc and len(data) >= 52:
            data = bytearray(_with_crc(data))
        out.append(bytes(data))
    return out


def _python_answer(data: bytes) -> str:
    try:
        t = Table.from_bytes(data)
    except TableError as exc:
        return f"error {exc}"
    lo = [a.min for a in t.axes]
    hi = [a.max for a in t.axes]
    mid = [float((a.count - 1) // 2) if a.kind.name == "DISCRETE" else a.min + (a.max - a.min) * 0.5 for a in t.axes]
    r = t.lookup(np.array([lo, mid, hi]))
    return "ok " + " ".join(f"{int(b):08x} {int(s)}" for b, s in zip(r.value.view(np.uint32), r.status))


def test_python_and_cpp_readers_accept_and_refuse_the_same_files(tmp_path):
    binary = _check_file_binary()
    rng = np.random.default_rng(20260911)
    files: list[bytes] = []
    for good in (_table(), _table(meta_room=40), _with_metadata(b'{"a":[{"b":[1,2,{"c":"\\u00e9"}]}],"d":-1.5e-7}'),
                 _posture_table()):
        files.append(good)
        files += _mutants(good, rng, 800)
    # posture_tolerance is a standard float32 channel in both readers: as uint8 (block size fitted) it is refused
    as_codes = bytearray(_posture_table())
    at = as_codes.index(b"\x11\x00posture_tolerance\x03\x00rad") + 24
    as_codes[at] = 2
    struct.pack_into("<Q", as_codes, at + 12, 6)
    files.append(_with_crc(as_codes))
    files += [_with_metadata(t) for t in (*REFUSED_METADATA.values(), *ACCEPTED_METADATA.values())]
    for old, new in ((b"\x01\x00x", b"\x01\x00\xff"), (b"\x06\x00cup \xc3\xa9", b"\x06\x00cup \xed\xa0"),
                     (b"\x06\x00status", b"\x06\x00st\xc3\xa9us"), (b"\x06\x00status", b"\x06\x00st\xe2\x82us")):
        files.append(_replace_same_length(_table(), old, new))
    for bit in range(64):  # every bit of the length field, checksum not recomputed: both say the field is corrupt
        flipped = bytearray(_table())
        flipped[16 + bit // 8] ^= 1 << (bit % 8)
        files.append(bytes(flipped))
    names = []
    for i, data in enumerate(files):
        path = tmp_path / f"m{i:05d}.imptab"
        path.write_bytes(data)
        names.append(str(path))
    (tmp_path / "list.txt").write_text("\n".join(names) + "\n")
    proc = subprocess.run([str(binary), "--list", str(tmp_path / "list.txt")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cpp = proc.stdout.splitlines()
    assert len(cpp) == len(files), proc.stderr[-2000:]
    disagree, accepted, corrupt_length = [], 0, 0
    for i, (data, c) in enumerate(zip(files, cpp)):
        p = _python_answer(data)  # any exception other than TableError fails the test here
        if p.startswith("ok"):
            accepted += 1
            if c != p:
                disagree.append((i, p, c))
        else:
            if not c.startswith("error"):
                disagree.append((i, p, c))
            if "length field of the header is corrupt" in p:
                corrupt_length += 1
                if "length field of the header is corrupt" not in c:
                    disagree.append((i, p, c))
    assert not disagree, f"{len(disagree)} of {len(files)} files answered differently; first: {disagree[:3]}"
    # The mutations exercise both sides of every rule: many accepted (payload, padding, values), most refused.
    assert 0.05 * len(files) < accepted < 0.6 * len(files)
    assert corrupt_length >= 64
