"""The options of one identification (``impact identify``'s flags, SI units)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from impact.bounds import MAX_PENETRATION
from impact.errors import InputError
from impact.identify.contact import DEFAULT_THRESHOLD
from impact.identify.fit import DEFAULT_REGULARIZATION
from impact.identify.kinds import ForceSign, Method, NormalFrom, PoseFrames, TimeChoice
from impact.identify.latency import DEFAULT_MAX_LATENCY_S

MAX_CLOCK_OFFSET_S = 4e9  # s: an epoch clock against a boot clock, with room; the stamps stay inside int64 ns


def _check(name: str, value: float | None, unit: str, low: float = -math.inf, high: float = math.inf) -> None:
    """InputError unless ``value`` (when given) is a finite number inside [low, high]."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not low <= value <= high:
        shown = f" {unit}" if unit else ""
        raise InputError(f"{name} = {value!r}{shown} must be a finite number in [{low:g}, {high:g}]")


def _member(name: str, value: Any, kind: type[Enum]) -> Any:
    """``value`` as a member of ``kind`` (given as one or as its value), or InputError listing the choices."""
    if isinstance(value, kind):
        return value
    try:
        return kind(value)
    except ValueError:
        choices = ", ".join(str(m.value) for m in kind)
        raise InputError(f"{name} = {value!r}: choose one of {choices}") from None


@dataclass(frozen=True)
class IdentifyOptions:
    threshold: float = DEFAULT_THRESHOLD  # N
    normal: tuple[float, float, float] | None = None  # into the material; None: estimate
    normal_from: NormalFrom = NormalFrom.FORCE  # what estimates the normal when none is given
    force_sign: ForceSign = ForceSign.AUTO
    time: TimeChoice = TimeChoice.AUTO
    method: Method | None = None  # None: chosen from the log's streams
    regularization: float = DEFAULT_REGULARIZATION
    max_penetration: float | None = None  # m
    joint_map: dict[str, str] = field(default_factory=dict)
    max_bad_fraction: float = 0.1
    min_samples: int = 50
    force_bias: tuple[float, float, float] | None = None  # N, sensor frame
    clock_offset: float | None = None  # s, force stamps minus kinematic stamps; None: from the log times and the data
    max_latency: float = DEFAULT_MAX_LATENCY_S  # s, latency search range +-; 0: no search
    wrench_frame: str = "auto"  # auto | base | tool | a frame name
    pose_frames: PoseFrames = PoseFrames.AUTO
    depth_range: tuple[float, float] | None = None  # m, fit only penetrations in this range
    upper_bound: bool = False  # the material is the upper-bounding one, not the least-squares fit

    def __post_init__(self) -> None:
        """Every number finite and in its range (InputError naming the option): a NaN compares false with every
        bound, so a NaN clock offset or threshold would otherwise reach the fit (the CLI checks its flags; this
        is the same rule for a script). A mode may be given as its enum or as the flag's spelling ("on-robot");
        it is held as the enum."""
        for name, kind in (("normal_from", NormalFrom), ("force_sign", ForceSign), ("time", TimeChoice),
                           ("pose_frames", PoseFrames)):
            object.__setattr__(self, name, _member(name, getattr(self, name), kind))
        if self.method is not None:
            method = None if self.method == "auto" else _member("method", self.method, Method)
            object.__setattr__(self, "method", method)
        _check("threshold", self.threshold, "N", low=0.0)
        _check("regularization", self.regularization, "", low=0.0)
        _check("max_penetration", self.max_penetration, "m", low=0.0, high=MAX_PENETRATION)
        _check("max_bad_fraction", self.max_bad_fraction, "", low=0.0, high=1.0)
        _check("clock_offset", self.clock_offset, "s", low=-MAX_CLOCK_OFFSET_S, high=MAX_CLOCK_OFFSET_S)
        _check("max_latency", self.max_latency, "s", low=0.0, high=1.0)
        if isinstance(self.min_samples, bool) or not isinstance(self.min_samples, int) or self.min_samples < 3:
            raise InputError(f"min_samples = {self.min_samples!r} must be an integer of at least 3")
        for name, vector in (("normal", self.normal), ("force_bias", self.force_bias),
                             ("depth_range", self.depth_range)):
            if vector is not None and not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vector):
                raise InputError(f"{name} = {list(vector)} must hold finite numbers")
        if self.normal is not None and not any(self.normal):
            raise InputError("normal = [0, 0, 0] has no direction; give a non-zero 3-vector")
        if self.depth_range is not None and not 0.0 <= self.depth_range[0] < self.depth_range[1]:
            raise InputError(f"depth_range = {list(self.depth_range)} m must satisfy 0 <= low < high")

    @property
    def searches_delay(self) -> bool:
        """Nothing given about the force's delay: estimate it from the data (for separate streams)."""
        return self.clock_offset is None and self.time is TimeChoice.AUTO and self.max_latency > 0
