"""One time base for streams recorded at different rates and by different clocks.

Each stream's times are cleaned (non-finite samples dropped, stamps that go
backwards sorted, duplicated stamps dropped, gaps counted); the force is then
interpolated onto the kinematic stream's times. Default clock: header stamps
(the instant of measurement). When two streams' header clocks disagree (the
median of ``stamp - log time`` differs between them by more than
``ALIGN_TOLERANCE_S``), the force stream's stamps are shifted onto the
kinematic stream's clock using the log times, and the shift is reported.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from impact.errors import LogError
from impact.identify.kinds import Clock, TimeChoice
from impact.identify.streams import Stream

ALIGN_TOLERANCE_S = 0.5e-3
GAP_FACTOR = 5.0  # a step longer than GAP_FACTOR x the median step is a gap


@dataclass
class StreamTiming:
    """What cleaning one stream's times found and did."""

    topic: str
    clock: Clock
    samples: int  # after cleaning
    nonfinite_dropped: int
    backwards: int  # steps where the time went backwards (the samples were sorted)
    duplicates: int  # samples dropped because their stamp repeated
    gaps: int
    largest_gap_s: float
    rate_hz: float
    offset_removed_s: float = 0.0
    start_ns: int = 0
    end_ns: int = 0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def header_usable(stream: Stream) -> bool:
    """Header stamps exist and are not left at zero."""
    if not stream.has_header or len(stream) == 0:
        return False
    return bool(np.count_nonzero(stream.stamp_ns) > 0.5 * len(stream))


def choose_clock(streams: list[Stream], mode: TimeChoice) -> tuple[Clock, str]:
    """The clock to read (and why) for ``mode``."""
    if mode is TimeChoice.LOG:
        return Clock.LOG, "log (recording) times, as asked"
    usable = all(header_usable(s) for s in streams)
    if mode is TimeChoice.HEADER:
        if not usable:
            bad = [s.topic for s in streams if not header_usable(s)]
            raise LogError(f"--time header: the header stamps of {', '.join(bad)} are missing or zero; use --time log")
        return Clock.HEADER, "header stamps, as asked"
    if usable:
        return Clock.HEADER, "header stamps (default: the instant of measurement)"
    return Clock.LOG, "log times (the header stamps are missing or zero)"


def finite_rows(*arrays: np.ndarray | None) -> np.ndarray:
    """Rows where every given array is finite."""
    ok: np.ndarray | None = None
    for a in arrays:
        if a is None:
            continue
        row = np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        ok = row if ok is None else ok & row
    assert ok is not None
    return ok


def clean(stream: Stream, clock: Clock, fields: list[str], max_bad_fraction: float) -> tuple[Stream, StreamTiming]:
    """Drop non-finite samples of ``fields``, sort by time, drop duplicate stamps, count gaps."""
    n0 = len(stream)
    ok = finite_rows(*(getattr(stream, f) for f in fields))
    dropped = int(n0 - np.count_nonzero(ok))
    if n0 and dropped / n0 > max_bad_fraction:
        raise LogError(
            f"{stream.topic}: {dropped} of {n0} samples ({100 * dropped / n0:.1f} %) hold NaN or infinite values "
            f"in {', '.join(fields)}; more than the {100 * max_bad_fraction:.0f} % allowed (--max-bad-fraction)"
        )
    s = stream.take(ok) if dropped else stream
    t = s.stamp_ns if clock is Clock.HEADER else s.log_ns
    backwards = int(np.count_nonzero(np.diff(t) < 0))
    if backwards:
        order = np.argsort(t, kind="stable")
        s = s.take(order)
        t = t[order]
    dup = np.concatenate([[False], np.diff(t) == 0])
    duplicates = int(np.count_nonzero(dup))
    if duplicates:
        s = s.take(~dup)
        t = t[~dup]
    if len(t) < 2:
        raise LogError(f"{stream.topic}: fewer than two usable samples")
    dt = np.diff(t).astype(float) * 1e-9
    med = float(np.median(dt))
    gap = dt > GAP_FACTOR * med
    timing = StreamTiming(
        topic=stream.topic, clock=clock, samples=len(t), nonfinite_dropped=dropped, backwards=backwards,
        duplicates=duplicates, gaps=int(np.count_nonzero(gap)), largest_gap_s=float(dt.max()),
        rate_hz=1.0 / med if med > 0 else float("inf"), start_ns=int(t[0]), end_ns=int(t[-1]),
    )
    return s, timing


def times_of(stream: Stream, clock: Clock) -> np.ndarray:
    return stream.stamp_ns if clock is Clock.HEADER else stream.log_ns


def clock_offset_ns(reference: Stream, other: Stream) -> int:
    """How far ``other``'s header clock runs ahead of ``reference``'s, judged from the log times."""
    a = np.median((reference.stamp_ns - reference.log_ns).astype(float))
    b = np.median((other.stamp_ns - other.log_ns).astype(float))
    return int(round(b - a))


def resample(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray, max_step: float,
             block: int = 1 << 14) -> np.ndarray:
    """Linear interpolation of ``values`` (rows at ``t_src``) at ``t_dst``; NaN outside or across gaps.
    One block of ``t_dst`` at a time, each against the source samples its points fall between (np.interp
    finds each point's interval on its own and takes the end values outside: the same bits as
    :func:`resample_plain`, without a copy of a whole source column)."""
    out = np.empty((len(t_dst), values.shape[1]))
    last = len(t_src)
    for i in range(0, len(t_dst), block):
        td = t_dst[i:i + block]
        lo = max(int(np.searchsorted(t_src, td.min(), side="right")) - 1, 0)
        hi = min(int(np.searchsorted(t_src, td.max(), side="right")) + 1, last)
        for j in range(values.shape[1]):
            out[i:i + block, j] = np.interp(td, t_src[lo:hi], values[lo:hi, j])
    out[_outside(t_src, t_dst, max_step, block)] = np.nan
    return out


def resample_plain(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray, max_step: float) -> np.ndarray:
    """:func:`resample` by whole columns (the reference, for the tests)."""
    out = np.empty((len(t_dst), values.shape[1]))
    for j in range(values.shape[1]):
        out[:, j] = np.interp(t_dst, t_src, values[:, j])
    out[_outside(t_src, t_dst, max_step)] = np.nan
    return out


def _outside(t_src: np.ndarray, t_dst: np.ndarray, max_step: float, block: int = 1 << 14) -> np.ndarray:
    """Where ``t_dst`` is outside ``t_src`` or inside a gap longer than ``max_step`` (and not on a
    sample of ``t_src``), one block of ``t_dst`` at a time (every element is its own)."""
    bad = np.empty(len(t_dst), dtype=bool)
    last = len(t_src) - 1
    for i in range(0, len(t_dst), block):
        td = t_dst[i:i + block]
        idx = np.searchsorted(t_src, td, side="right")
        lo = np.clip(idx - 1, 0, last)
        hi = np.clip(idx, 0, last)
        span = t_src[hi] - t_src[lo]
        exact = t_src[lo] == td  # a sample taken as it is, even next to a gap
        bad[i:i + block] = (td < t_src[0]) | (td > t_src[-1]) | ((span > max_step) & ~exact)
    return bad


def gap_breaks(t: np.ndarray, block: int = 1 << 16) -> np.ndarray:
    """Indices ``i`` such that the step from ``t[i-1]`` to ``t[i]`` is a gap. The median taken in the steps'
    own array (an order statistic: the same value), the gaps from the steps made again by blocks (each step
    its own): the same indices as :func:`gap_breaks_plain`, with one array of steps instead of two."""
    if len(t) < 2:
        return np.empty(0, dtype=np.intp)
    med = float(np.median(np.diff(t), overwrite_input=True))
    parts = [np.flatnonzero(np.diff(t[i:i + block + 1]) > GAP_FACTOR * med) + (i + 1) for i in range(0, len(t) - 1, block)]
    return np.concatenate(parts)


def gap_breaks_plain(t: np.ndarray) -> np.ndarray:
    """:func:`gap_breaks` by whole-array expressions (the reference, for the tests)."""
    dt = np.diff(t)
    med = float(np.median(dt)) if len(dt) else 0.0
    return np.flatnonzero(dt > GAP_FACTOR * med) + 1
