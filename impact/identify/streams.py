"""Time series extracted from a log: the records that cross from readers to the fit.

Times are integer nanoseconds (``int64``): ``stamp_ns`` from the message
header (the instant of measurement, by the sender's clock) and ``log_ns`` when
the recorder stored the message. A stream without header stamps holds
``stamp_ns`` equal to ``log_ns``. Values are SI: rad, rad/s, N m, m, N.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Stream:
    """Common part of every stream: one topic (or one file's columns) and its times."""

    topic: str
    msgtype: str
    stamp_ns: np.ndarray  # (N,) int64, header stamps
    log_ns: np.ndarray  # (N,) int64, recording times
    frame_id: str = ""
    has_header: bool = True

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def take(self, index: np.ndarray) -> "Stream":
        """A copy holding the samples ``index`` (a boolean mask or integer indices)."""
        kwargs = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == len(self):
                value = value[index]
            kwargs[name] = value
        return type(self)(**kwargs)

    def value_arrays(self) -> dict[str, np.ndarray]:
        """The per-sample float arrays (everything but the times)."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if (
                name not in ("stamp_ns", "log_ns")
                and isinstance(value, np.ndarray)
                and value.ndim >= 1
                and value.shape[0] == len(self)
            ):
                out[name] = value
        return out


@dataclass
class JointStream(Stream):
    """Joint states: angles, velocities and torques in the order of ``names``."""

    names: tuple[str, ...] = ()
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (N, n) rad
    velocity: np.ndarray | None = None  # (N, n) rad/s, None when the log has none
    effort: np.ndarray | None = None  # (N, n) N m, measured joint torques
    external_torque: np.ndarray | None = None  # (N, n) N m, estimated external torques


@dataclass
class WrenchStream(Stream):
    """Force (and torque) measured by a sensor, in the frame ``frame_id``."""

    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) N
    torque: np.ndarray | None = None  # (N, 3) N m
    in_base_frame: bool | None = None  # True/False when the source says so, None when unknown


@dataclass
class PoseStream(Stream):
    """Tool pose in the base frame ``frame_id``: position and quaternion (x, y, z, w)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) m
    orientation: np.ndarray | None = None  # (N, 4) unit quaternion x, y, z, w
    child_frame_id: str = ""


@dataclass
class SourceFile:
    """One input file (or folder) and its SHA-256 digest."""

    path: Path
    sha256: str
    format: str


@dataclass
class LogData:
    """Everything read from one data set (one or several files of one experiment)."""

    sources: list[SourceFile]
    format: str
    available: dict[str, str]  # every topic of the log -> message type
    counts: dict[str, int]  # every topic -> message count
    joints: JointStream | None = None
    wrench: WrenchStream | None = None
    pose: PoseStream | None = None
    topics: dict[str, str] = field(default_factory=dict)  # role -> topic used
    notes: list[str] = field(default_factory=list)  # how topics were chosen, fixes applied
    messages_read: int = 0
    warnings: list[str] = field(default_factory=list)  # what the user must know about the log (a cut recording)

    def describe_available(self) -> str:
        """The topics there, for error messages."""
        if not self.available:
            return "(none)"
        return ", ".join(f"{t} ({m}, {self.counts.get(t, 0)} msgs)" for t, m in sorted(self.available.items()))
