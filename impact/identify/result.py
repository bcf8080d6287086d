"""The result of one identification: the material, its statistics, and how it was found."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from impact.identify.contact import Bias
from impact.identify.fit import DepthTrend, FitStatistics, PhaseFit, SegmentFit, UpperBound
from impact.identify.frames import Reading
from impact.identify.kinds import Clock, Method
from impact.identify.latency import LatencyEstimate, ScanData
from impact.identify.messages import Diagnostics
from impact.identify.timebase import StreamTiming


@dataclass
class Dataset:
    """The contact samples the fit uses (for statistics and the plot)."""

    t: np.ndarray  # s since the first kinematic sample
    z: np.ndarray  # m (onset-corrected)
    zd: np.ndarray  # m/s
    f: np.ndarray  # N
    group: np.ndarray  # segment index of each sample
    depth: np.ndarray | None = None  # m, penetration from the force onset (before the fitted onset correction)
    shift: np.ndarray | None = None  # m, each segment's fitted onset correction: depth = z - shift[group] when
    # depth is None

    def depths(self) -> np.ndarray:
        """The penetrations from the force onset: ``depth``, or ``z - shift[group]`` made now (the difference
        written into the gathered shifts: the same values as material_fit's), or ``z`` without either."""
        if self.depth is not None:
            return self.depth
        if self.shift is None:
            return self.z
        out: np.ndarray = self.shift[self.group]
        return np.asarray(np.subtract(self.z, out, out=out))


@dataclass
class IdentifyResult:
    stiffness: float
    damping: float
    max_penetration: float
    max_penetration_given: bool
    observed_max_penetration: float
    stats: FitStatistics
    rls_final: np.ndarray
    rls_batch_max_difference: float
    segments: list[SegmentFit]
    method: Method
    normal: np.ndarray
    normal_source: str
    force_sign: int
    sign_source: str
    bias: Bias
    clock: Clock
    clock_reason: str
    clock_offset_s: float
    timings: list[StreamTiming]
    topics: dict[str, str]
    report: Diagnostics
    data: Dataset
    largest_force: float
    reading: Reading
    frame_choice: str = ""
    scan: ScanData | None = None  # what a delay scan needs (None for a final fit: none follows it)
    noise_n: float = 0.0  # N, free-motion noise of the force along n (per-axis RMS)
    normal_angle_deg: float = float("nan")
    latency: LatencyEstimate | None = None
    depth: DepthTrend | None = None
    upper_bound: UpperBound | None = None
    phases: list[PhaseFit] = field(default_factory=list)

    @property
    def notes(self) -> list[str]:
        return self.report.notes

    @property
    def warnings(self) -> list[str]:
        return self.report.warnings
