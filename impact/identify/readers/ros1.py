"""ROS 1 bags (uncompressed, bz2 or lz4 chunks), one file or a split recording."""
from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

from impact.identify.readers.messages import TopicRequest
from impact.identify.readers.rosbags_common import Extracted, Progress, extract_from_reader, open_anyreader


def read_ros1(paths: Sequence[Path], request: TopicRequest, progress: Progress | None = None) -> Extracted:
    """Streams of the chosen topics; several bags are merged in time order (split recordings)."""
    with tempfile.TemporaryDirectory(prefix="impact-ros1-") as tmp:
        # rosbags recognises ROS 1 bags by their suffix: give other names a .bag alias.
        named = []
        for i, p in enumerate(paths):
            if p.suffix == ".bag":
                named.append(p)
            else:
                alias = Path(tmp) / f"{i}_{p.name}.bag"
                alias.symlink_to(p.resolve())
                named.append(alias)
        reader = open_anyreader(named)
        try:
            what = paths[0].name if len(paths) == 1 else f"{len(paths)} bags"
            return extract_from_reader(reader, request, progress, what)
        finally:
            reader.close()
