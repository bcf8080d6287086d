"""The sidecar folder ``OUT.parts/`` beside a build's output: its finished chunks, so that a build resumes.

The folder is removed once the table is written. Nothing in it but what a build wrote is ever read,
replaced or deleted.
"""
from __future__ import annotations

import contextlib
import json
import math
import shutil
from pathlib import Path

from impact.atomic import STAGE_PREFIX, check_folder_writable, write_bytes_atomic
from impact.errors import TableError
from impact.tables.evaluate import ChunkResult
from impact.tables.grid_spec import GridSpec
from impact.tables.inputs import InputDigest, changes, combined, from_mapping, input_digests, to_json
from impact.tables.lattice import lattice


class Sidecar:
    """``OUT.parts/``: the input digests and one ``chunk-NNNNNN.npz`` per finished chunk.

    ``inputs.json`` holds one digest per input that changes a node's value (the
    grid spec, each material, the contents of the limits file and of the URDF,
    the versions of the numerical packages: :mod:`impact.tables.inputs`), and
    ``spec.sha256`` one digest over them all. Chunks of other inputs are never
    resumed: the build refuses, naming the inputs that changed, or with
    ``discard_other`` starts afresh and records why in :attr:`discarded`.
    """

    def __init__(self, out: Path, spec: GridSpec) -> None:
        self.folder = Path(str(out) + ".parts")
        self.spec = spec
        self.inputs = input_digests(spec)
        self.digest = combined(self.inputs)
        self.lattice = lattice(spec)
        self.discarded: tuple[str, ...] = ()  # why the chunks found were discarded (empty: none were)

    def _stored_inputs(self) -> tuple[InputDigest, ...] | None:
        try:
            return from_mapping(json.loads((self.folder / "inputs.json").read_text()))
        except (OSError, ValueError):
            return None

    def check_unchanged(self) -> None:
        """TableError if an input changed since the sidecar was opened (e.g. the limits file edited mid-build)."""
        now = input_digests(self.spec)
        if combined(now) != self.digest:
            raise TableError(
                f"inputs changed while the build ran: {'; '.join(changes(self.inputs, now))}; the chunks in "
                f"{self.folder} may mix old and new inputs, so no table was written: run the build again with "
                "--force to start over"
            )

    def open(self, discard_other: bool) -> dict[int, ChunkResult]:
        """Finished chunks of these inputs; a sidecar of other inputs is refused (or discarded)."""
        stamp = self.folder / "spec.sha256"
        self._refuse_foreign()
        if self.folder.exists():
            found = stamp.read_text().strip() if stamp.is_file() else ""
            if found != self.digest:
                why = changes(self._stored_inputs(), self.inputs) or ["the input digests differ"]
                if not discard_other:
                    raise TableError(
                        f"{self.folder} holds chunks computed from other inputs: {'; '.join(why)}; resuming would "
                        "mix two problems: pass --force to discard them and start over (or delete the folder)"
                    )
                self.discarded = tuple(why)
                self._clear()
        if not self.folder.exists():
            self.folder.mkdir()
            write_bytes_atomic(self.folder / "inputs.json", (to_json(self.inputs) + "\n").encode(), force=True)
            write_bytes_atomic(stamp, (self.digest + "\n").encode(), force=True)
            return {}
        done: dict[int, ChunkResult] = {}
        for path in sorted(self.folder.glob("chunk-*.npz")):
            try:
                result = ChunkResult.from_bytes(path.read_bytes())
                self._check(result)
            except Exception:  # noqa: BLE001 - a damaged or foreign chunk is recomputed
                path.unlink(missing_ok=True)
                continue
            done[result.index] = result
        return done

    def _check(self, r: ChunkResult) -> None:
        lat = self.lattice
        n = len(r.flat)
        if not 0 <= r.index < lat.chunk_count or not (len(r.v_max) == len(r.effective_mass) == len(r.binding)
                                                      == len(r.status) == len(r.v_cert) == n):
            raise ValueError("chunk does not fit the lattice")
        if r.config_q.ndim != 2 or len(r.config_q) != len(r.config_flat):
            raise ValueError("chunk postures do not fit its points")
        if n and (int(r.flat.min()) < 0 or int(r.flat.max()) >= math.prod(lat.refined)):
            raise ValueError("chunk indices outside the lattice")

    def save(self, result: ChunkResult) -> None:
        write_bytes_atomic(self.folder / f"chunk-{result.index:06d}.npz", result.to_bytes(), force=True)

    def remove(self) -> None:
        with contextlib.suppress(OSError):
            self._clear()

    # what a sidecar may hold: nothing else is ever read, replaced or deleted
    _OURS = ("inputs.json", "spec.sha256")

    def _is_ours(self, entry: Path) -> bool:
        if entry.is_symlink():
            return False
        if entry.is_dir():
            return entry.name.startswith(STAGE_PREFIX)  # an interrupted atomic write
        return entry.name in self._OURS or (entry.name.startswith("chunk-") and entry.name.endswith(".npz"))

    def _refuse_foreign(self) -> None:
        """TableError when OUT.parts is a symlink, a file, or a folder holding anything a build did not write."""
        folder = self.folder
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise TableError(f"{folder} (where a build keeps its finished chunks) is a symlink or a file, not a "
                             "folder the build made; move it away or choose another output path")
        if folder.is_dir():
            foreign = sorted(e.name for e in folder.iterdir() if not self._is_ours(e))
            if foreign:
                raise TableError(f"{folder} holds {', '.join(foreign[:3])}, which a table build did not write; "
                                 "impact does not touch it: move it away or choose another output path")
            check_folder_writable(folder)
        else:
            check_folder_writable(folder.parent)

    def _clear(self) -> None:
        """Delete the sidecar's own files, then the folder (never anything else it may hold)."""
        if self.folder.is_symlink() or not self.folder.is_dir():
            return
        for entry in self.folder.iterdir():
            if self._is_ours(entry):
                if entry.is_dir():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        self.folder.rmdir()
