"""Everything a table's values depend on, as digests: the grid spec, file contents, package versions.

A grid spec names its limits file and its URDF by path; their *contents* (and
the versions of the packages that compute a node) change the values too. An
interrupted build keeps its finished chunks beside the output together with
these digests, so that a resume after an edit of any input is refused (or,
with ``--force``, started afresh) with a message naming the input that
changed, instead of mixing chunks of two different problems.

Each input is one :class:`InputDigest`: a key (``spec``, ``limits``,
``urdf``, ``material:<label>``, ``versions``), a description for messages
and a value (a SHA-256, or for ``versions`` the readable version list).
"""
from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from impact.errors import ImpactError, TableError
from impact.robot import preset_limits
from impact.robot.model import panda_urdf_path
from impact.robot.presets import fr3_urdf_path, is_limits_file
from impact.tables.grid_spec import GridSpec

# Distributions whose version can change a node's value: the package itself, the numerics, the robot
# model (Pinocchio is distributed as "pin"), the MPC's structure (casadi) and its LP/QP back ends.
RESULT_PACKAGES = ("impact", "numpy", "scipy", "pin", "casadi", "daqp", "piqp", "highspy")


@dataclass(frozen=True)
class InputDigest:
    """One input of a build: what it is (for messages) and its digest."""

    key: str
    what: str
    value: str


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_digest(path: Path, what: str) -> str:
    try:
        return _sha256(path.read_bytes())
    except OSError as exc:
        raise TableError(f"{what} cannot be read: {exc}") from None


@functools.lru_cache(maxsize=1)
def package_versions() -> str:
    """``name version`` of every distribution in :data:`RESULT_PACKAGES` (``absent`` when not installed).

    Read once per process (about 8 ms: each look-up scans the installed distributions); the modules a process
    has imported do not change when a package is upgraded on disk under it."""
    parts = []
    for name in RESULT_PACKAGES:
        try:
            parts.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{name} absent")
    return ", ".join(parts)


def _limits_digest(spec: GridSpec) -> InputDigest:
    if is_limits_file(spec.limits):
        what = f"limits file {spec.limits}"
        return InputDigest("limits", what, _file_digest(Path(spec.limits), what))
    try:
        lim = preset_limits(spec.limits)
    except ImpactError as exc:
        raise TableError(f"grid spec: robot.limits: {exc}") from None
    values = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in asdict(lim).items()}
    return InputDigest("limits", f"limits preset {spec.limits}",
                       _sha256(json.dumps(values, sort_keys=True, default=str).encode()))


def _urdf_digest(spec: GridSpec) -> InputDigest:
    robot = getattr(spec, "robot", "panda")
    if spec.urdf:
        path, what = Path(spec.urdf), f"URDF {spec.urdf}"
    elif robot == "fr3":
        path = fr3_urdf_path()
        what = f"URDF {path} (the FR3 model of impact)"
    else:
        try:
            path = panda_urdf_path()
        except ImpactError as exc:
            raise TableError(str(exc)) from None
        what = f"URDF {path} (the default Panda of example-robot-data)"
    return InputDigest("urdf", what, _file_digest(path, what))


def _spec_digest(spec: GridSpec) -> InputDigest:
    """The spec without the materials' values (they are inputs of their own, named by file)."""
    d = spec.canonical()
    d["materials"] = [m["label"] for m in d["materials"]]
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), default=str)
    return InputDigest("spec", "the grid spec (axes, contact, planner, robot or build settings, or --robust)",
                       _sha256(text.encode()))


def _material_digests(spec: GridSpec) -> list[InputDigest]:
    out = []
    for m in spec.materials:
        values = asdict(m)
        source = values.pop("source")
        out.append(InputDigest(f"material:{m.label}", f"material file {source or m.label} ({m.label!r})",
                               _sha256(json.dumps(values, sort_keys=True).encode())))
    return out


def input_digests(spec: GridSpec) -> tuple[InputDigest, ...]:
    """The digests of every input that changes a node's value (reads the limits file and the URDF)."""
    return (_spec_digest(spec), *_material_digests(spec), _limits_digest(spec), _urdf_digest(spec),
            InputDigest("versions", "package versions", package_versions()))


def combined(digests: tuple[InputDigest, ...]) -> str:
    """One SHA-256 over all the digests (order-independent)."""
    return _sha256(to_json(digests).encode())


def to_json(digests: tuple[InputDigest, ...]) -> str:
    return json.dumps({d.key: {"what": d.what, "value": d.value} for d in digests}, sort_keys=True, indent=1)


def as_metadata(digests: tuple[InputDigest, ...]) -> dict[str, Any]:
    """The digests as a plain dict for a table's metadata."""
    return {d.key: {"what": d.what, "value": d.value} for d in digests}


def from_mapping(data: Any) -> tuple[InputDigest, ...] | None:
    """Digests read back from :func:`to_json` / :func:`as_metadata`; None when malformed."""
    if not isinstance(data, dict):
        return None
    out = []
    for key, entry in data.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("what"), str) and isinstance(entry.get("value"), str)):
            return None
        out.append(InputDigest(str(key), entry["what"], entry["value"]))
    return tuple(out)


def _version_changes(old: str, new: str) -> str:
    before = dict(p.rsplit(" ", 1) for p in old.split(", ") if " " in p)
    after = dict(p.rsplit(" ", 1) for p in new.split(", ") if " " in p)
    diffs = [f"{n} {before.get(n, 'absent')} -> {after.get(n, 'absent')}" for n in sorted(set(before) | set(after))
             if before.get(n) != after.get(n)]
    return ", ".join(diffs) if diffs else f"{old} -> {new}"


def changes(old: tuple[InputDigest, ...] | None, new: tuple[InputDigest, ...]) -> list[str]:
    """What differs between two sets of digests, one phrase per input (empty: the same inputs)."""
    if old is None:
        return ["the stored chunks carry no input digests (written by an older impact), so their inputs are unknown"]
    before = {d.key: d for d in old}
    after = {d.key: d for d in new}
    out = []
    for key, d in after.items():
        if key not in before:
            out.append(f"{d.what} is a new input")
        elif before[key].value != d.value:
            if key == "versions":
                out.append(f"package versions changed ({_version_changes(before[key].value, d.value)})")
            elif key == "spec":
                out.append("another grid spec (axes, contact, planner, robot or build settings, or --robust)")
            else:
                out.append(f"{d.what} changed (contents differ)")
    out.extend(f"{d.what} is no longer an input" for key, d in before.items() if key not in after)
    return out
