"""Log readers: detect the format of the inputs and extract the streams identify uses.

Formats: ROS 1 bags, rosbag2 folders or bare storage files (sqlite3, MCAP, with
zstd file or message compression), plain MCAP, CSV and Parquet. Several
inputs of one format form one data set (a split recording).
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from impact.errors import LogError
from impact.identify.readers.messages import TopicRequest
from impact.identify.readers.parts import check_parts
from impact.identify.readers.rosbags_common import Extracted, NoRobotTopics, Progress
from impact.identify.streams import JointStream, LogData, PoseStream, SourceFile, WrenchStream

__all__ = ["NoRobotTopics", "TopicRequest", "detect_format", "read_log"]

ROS1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP"
SQLITE_MAGIC = b"SQLite format 3\x00"
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
PARQUET_MAGIC = b"PAR1"


def detect_format(path: Path) -> str:
    """'ros1', 'rosbag2' (folder or storage file), 'mcap', 'csv' or 'parquet'; LogError otherwise."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path} not found")
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "rosbag2"
        if any(p.suffix in (".db3", ".mcap") or p.name.endswith(".zstd") for p in path.iterdir()):
            return "rosbag2"
        raise LogError(f"{path} is a folder without metadata.yaml or rosbag2 storage files")
    if path.name == "metadata.yaml":
        return "rosbag2"
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not head:
        raise LogError(f"{path} is empty (0 bytes)")
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(MCAP_MAGIC):
        # a .mcap inside a rosbag2 folder is read as rosbag2 storage; a lone one as plain MCAP
        return "rosbag2" if (path.parent / "metadata.yaml").is_file() else "mcap"
    if head.startswith(SQLITE_MAGIC) or head.startswith(ZSTD_MAGIC):
        return "rosbag2"
    if head.startswith(PARQUET_MAGIC):
        return "parquet"
    if path.suffix.lower() in (".csv", ".txt", ".tsv"):
        return "csv"
    if path.suffix.lower() in (".bag", ".mcap", ".db3", ".parquet"):
        raise LogError(f"{path} is not a valid {path.suffix} file: its header is damaged or it is truncated")
    raise LogError(
        f"{path}: unknown log format; expected a ROS 1 bag, a rosbag2 folder or storage file (.db3, .mcap), "
        "an MCAP file, or a CSV/Parquet table (docs/identify.md)"
    )


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for p in files:
        if path.is_dir():
            h.update(str(p.relative_to(path)).encode() + b"\0")
        with p.open("rb") as f:
            while chunk := f.read(1 << 22):
                h.update(chunk)
    return h.hexdigest()


def _normalise(paths: Sequence[Path | str]) -> list[Path]:
    out = []
    for p in paths:
        p = Path(p)
        if p.name == "metadata.yaml" and p.is_file():
            p = p.parent
        out.append(p)
    return out


def read_log(paths: Sequence[Path | str], request: TopicRequest = TopicRequest(),
             progress: Progress | None = None) -> LogData:
    """Read one data set; the files are hashed (SHA-256) while they are read."""
    if not paths:
        raise LogError("no log given")
    files = _normalise(paths)
    formats = [detect_format(p) for p in files]
    if len(set(formats)) > 1:
        kinds = ", ".join(f"{p.name}: {f}" for p, f in zip(files, formats))
        raise LogError(f"the logs of one data set must share a format; got {kinds}")
    fmt = formats[0]
    check_parts(files, fmt)
    with ThreadPoolExecutor(max_workers=1) as pool:
        digests = pool.map(_sha256, files)  # hashing releases the GIL: it overlaps the reading
        extracted = _read(fmt, files, request, progress)
        sources = [SourceFile(p, d, fmt) for p, d in zip(files, digests)]
    joints, wrench, pose = (extracted.streams.get(role) for role in ("joints", "wrench", "pose"))
    return LogData(
        sources=sources, format=fmt, available=extracted.available, counts=extracted.counts,
        joints=joints if isinstance(joints, JointStream) else None,
        wrench=wrench if isinstance(wrench, WrenchStream) else None,
        pose=pose if isinstance(pose, PoseStream) else None,
        topics=extracted.chosen, notes=extracted.notes, messages_read=extracted.messages_read,
        warnings=extracted.warnings,
    )


def _read(fmt: str, files: list[Path], request: TopicRequest, progress: Progress | None) -> Extracted:
    if fmt == "ros1":
        from impact.identify.readers.ros1 import read_ros1  # per format: a bag read loads no pandas (~0.5 s)

        return read_ros1(files, request, progress)
    if fmt == "rosbag2":
        from impact.identify.readers.rosbag2 import read_rosbag2  # per format, as above

        return read_rosbag2(files, request, progress)
    if fmt == "mcap":
        from impact.identify.readers.mcap import read_mcap  # per format, as above

        return read_mcap(files, request, progress)
    from impact.identify.readers.tabular import read_table  # per format: pandas only for tables

    return read_table(files, fmt, request)
