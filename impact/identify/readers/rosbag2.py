"""rosbag2 recordings: folders with metadata.yaml, or bare storage files (sqlite3, MCAP).

Handles zstd compression of whole files and of single messages, recordings
split over several files, and metadata whose QoS profiles differ from the
storage file's (rosbags then matches no connection and returns no messages:
we detect that and read the storage files directly).
"""
from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zstandard
from ruamel.yaml import YAML

from impact.errors import LogError
from impact.identify.readers.mcap_scan import is_cut
from impact.identify.readers.messages import TopicRequest
from impact.identify.readers.rosbags_common import Extracted, Progress, extract_from_reader, open_anyreader

STORAGE_SUFFIXES = (".db3", ".mcap")


def _metadata(folder: Path) -> dict[str, Any]:
    try:
        data = YAML(typ="safe").load((folder / "metadata.yaml").read_text())
        return dict(data["rosbag2_bagfile_information"])
    except Exception as exc:
        raise LogError(f"{folder}/metadata.yaml is not valid rosbag2 metadata ({type(exc).__name__}: {exc})") from None


def _storage_files(folder: Path, meta: dict[str, Any] | None) -> list[Path]:
    if meta is not None:
        files = [folder / Path(p).name for p in meta.get("relative_file_paths", [])]
        missing = [str(p) for p in files if not p.exists()]
        if missing:
            raise LogError(f"{folder}: storage files named in metadata.yaml are missing: {', '.join(missing)}")
        return files
    return sorted(p for p in folder.iterdir() if p.suffix in STORAGE_SUFFIXES or p.name.endswith(".zstd"))


def _decompress_file(path: Path, into: Path) -> Path:
    out = into / path.name.removesuffix(".zstd")
    try:
        with path.open("rb") as src, out.open("wb") as dst:
            zstandard.ZstdDecompressor().copy_stream(src, dst)
    except zstandard.ZstdError as exc:
        raise LogError(f"{path}: zstd decompression failed, the file is truncated or corrupted ({exc})") from None
    return out


def _read_storage_files(files: list[Path], request: TopicRequest, progress: Progress | None,
                        message_compressed: bool, what: str) -> Extracted:
    """Read storage files directly (no metadata.yaml), decompressing as needed."""
    with tempfile.TemporaryDirectory(prefix="impact-rosbag2-") as tmp:
        plain = [_decompress_file(f, Path(tmp)) if f.name.endswith(".zstd") else f for f in files]
        bad = [str(p) for p in plain if p.suffix not in STORAGE_SUFFIXES]
        if bad:
            raise LogError(f"not a rosbag2 storage file (.db3 or .mcap): {', '.join(bad)}")
        if not message_compressed and all(p.suffix == ".mcap" for p in plain) and any(is_cut(p) for p in plain):
            # a recording the recorder did not close (rosbags needs the file's end): its whole messages
            from impact.identify.readers.mcap import read_mcap  # the mcap package: only for such a file

            cut = read_mcap(plain, request, progress)
            cut.notes.insert(0, f"{what}: read as MCAP files up to the cut (rosbags needs the file's end)")
            return cut
        unpack = None
        if message_compressed:
            unpack = zstandard.ZstdDecompressor().decompress
        reader = open_anyreader(plain)
        single = plain[0] if len(plain) == 1 and plain[0].suffix == ".mcap" else None
        try:
            return extract_from_reader(reader, request, progress, what, unpack=unpack, mcap_file=single)
        finally:
            reader.close()


def read_rosbag2(paths: Sequence[Path], request: TopicRequest, progress: Progress | None = None) -> Extracted:
    """Streams of the chosen topics from rosbag2 folders or bare storage files."""
    folders = [p for p in paths if p.is_dir()]
    files = [p for p in paths if not p.is_dir()]
    if folders and files:
        raise LogError("give either rosbag2 folders or storage files, not both")
    what = paths[0].name if len(paths) == 1 else f"{len(paths)} rosbag2 parts"
    if files:
        return _read_storage_files(list(files), request, progress, False, what)
    with_meta = [f for f in folders if (f / "metadata.yaml").is_file()]
    if len(with_meta) != len(folders):
        # Folders without metadata: read their storage files directly.
        storage = [s for f in folders for s in _storage_files(f, None)]
        if not storage:
            raise LogError(f"{what}: no metadata.yaml and no .db3/.mcap storage files in the folder")
        return _read_storage_files(storage, request, progress, False, what)
    metas = [_metadata(f) for f in folders]
    for f, m in zip(folders, metas):
        _storage_files(f, m)  # a clear message for missing parts
    storage = [s for f, m in zip(folders, metas) for s in _storage_files(f, m)]
    if any(s.suffix == ".mcap" and is_cut(s) for s in storage):
        compressed = any(str(m.get("compression_mode", "")).lower() == "message" for m in metas)
        return _read_storage_files(storage, request, progress, compressed, what)
    reader = open_anyreader(folders)
    files = [s for f, m in zip(folders, metas) for s in _storage_files(f, m)]
    single = files[0] if len(files) == 1 and files[0].suffix == ".mcap" and not metas[0].get("compression_mode") else None
    try:
        result = extract_from_reader(reader, request, progress, what, mcap_file=single)
    finally:
        reader.close()
    expected = sum(result.counts.get(t, 0) for t in set(result.chosen.values()))
    if result.messages_read == 0 and expected > 0:
        # metadata.yaml and the storage disagree (for example on QoS): rosbags matched nothing.
        storage = [s for f, m in zip(folders, metas) for s in _storage_files(f, m)]
        message_compressed = any(str(m.get("compression_mode", "")).lower() == "message" for m in metas)
        direct = _read_storage_files(storage, request, progress, message_compressed, what)
        direct.notes.insert(
            0,
            f"metadata.yaml promised {expected} messages on the chosen topics but its connections matched none "
            "(QoS or type mismatch with the storage file); read the storage files directly",
        )
        return direct
    return result

