"""Several inputs of one data set must be the parts of one recording.

`impact identify A B` merges its inputs in time order, as the parts of a recording split by size or
duration (`rosbag record --split`, rosbag2's `--max-bag-size`): each part starts where the one before
ended. Two experiments given together (two materials, or one log given twice under two names) would be
interleaved sample by sample into one stream and fitted as one material. So no input may be given twice,
and no two may overlap in their log times.
"""
from __future__ import annotations

from pathlib import Path

from impact.errors import LogError


def check_parts(files: list[Path], fmt: str) -> None:
    """LogError unless ``files`` (of format ``fmt``) can be the consecutive parts of one recording."""
    if len(files) < 2:
        return
    seen: dict[Path, Path] = {}
    for p in files:
        key = p.resolve()
        if key in seen:
            also = "" if str(seen[key]) == str(p) else f" (as {seen[key]} too)"
            raise LogError(f"{p} is given twice{also}: give each part of a recording once")
        seen[key] = p
    check_spans([(span, p) for p in files if (span := time_range(p, fmt)) is not None])


def check_spans(spans: list[tuple[tuple[int, int], Path]]) -> None:
    """LogError if two inputs' log-time spans ((first, last) ns, input) overlap."""
    spans = sorted(spans, key=lambda s: s[0])
    for (a, pa), (b, pb) in zip(spans, spans[1:]):
        if b[0] < a[1]:
            raise LogError(
                f"{pa} and {pb} overlap in time ({(a[1] - b[0]) * 1e-9:.3f} s of log time in both): they are not "
                "the parts of one split recording, each starting where the one before ended. Identify each "
                "experiment on its own")


def time_range(path: Path, fmt: str) -> tuple[int, int] | None:
    """First and last log time (ns) of the messages in one input, from its index or summary; None when it
    cannot be known without reading it all (a table, a file without summary: the reader reports the rest)."""
    try:
        if fmt in ("ros1", "rosbag2"):
            from rosbags.highlevel import AnyReader  # its index or metadata: no message is read

            with AnyReader([path]) as reader:
                return (int(reader.start_time), int(reader.end_time)) if reader.message_count else None
        if fmt == "mcap":
            from mcap.reader import make_reader

            with path.open("rb") as f:
                summary = make_reader(f).get_summary()
            stats = None if summary is None else summary.statistics
            if stats is None or stats.message_count == 0:
                return None
            return int(stats.message_start_time), int(stats.message_end_time)
    except Exception:  # noqa: BLE001  # damaged or cut: reading it says what is wrong, with the file's name
        return None
    return None
