"""Detect contacts: the force's bias, and the rough contact segments found on ``|F - b|``
(frame-free), grown into the windows the kinematics are computed on (docs/identify.md, "Contacts")."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from impact.errors import FitError
from impact.identify.align import AlignedStreams
from impact.identify.blocked import masked_std, row_norms
from impact.identify.contact import Bias, estimate_bias, offset_column, segments, smoothed_above
from impact.identify.force_rows import ForceRows, WindowForce
from impact.identify.options import IdentifyOptions
from impact.identify.timebase import GAP_FACTOR

MERGE_S = 0.005  # contact runs closer than this are one segment (s)
WINDOW_MARGIN_S = 0.03  # kinematics are computed this far around each contact (s)
SMOOTH_SAMPLES = 5  # moving average used to detect contacts (not in the fit)
CONTACT_GAP_S = 0.04  # a time gap longer than this (and GAP_FACTOR x the median step) splits a contact segment (s)


@dataclass(frozen=True)
class Contacts:
    """The rough contacts of one fit, on the samples with a finite force (``AlignedStreams.t_valid``)."""

    bias: Bias
    window_force: WindowForce  # (len(window_rows), 3) N, the force there with the bias removed (sensor frame),
    # made as its slices are read
    merge: int  # samples: contact runs closer than this are one segment
    rough: list[tuple[int, int]]  # rough contact segments
    windows: list[tuple[int, int]]  # the segments grown by WINDOW_MARGIN_S, merged
    rough_local: list[tuple[int, int]]  # the rough segments as ranges of window_rows()
    noise_n: float  # N, free-motion noise of the force (per-axis RMS)

    def window_rows(self) -> np.ndarray:
        """The samples of the windows, in order (made when asked: not held beside the whole stream's force)."""
        return rows_of_windows(self.windows)


def rows_of_windows(windows: list[tuple[int, int]]) -> np.ndarray:
    """``concatenate([arange(lo, hi) ...])`` in the smallest index type that holds them (int32 below 2**31)."""
    idx = np.int32 if (windows[-1][1] if windows else 0) < 2**31 else np.intp
    return np.concatenate([np.arange(lo, hi, dtype=idx) for lo, hi in windows]) if windows else np.empty(0, idx)


def local_ranges(rough: list[tuple[int, int]], windows: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Each rough segment as a range of :func:`rows_of_windows` (each lies inside one window: its place there
    plus the lengths of the windows before; ``local_ranges_plain`` searches the rows)."""
    starts = np.array([lo for lo, _ in windows])
    before = np.concatenate([[0], np.cumsum([hi - lo for lo, hi in windows])])
    out = []
    for lo, hi in rough:
        w = int(np.searchsorted(starts, lo, side="right")) - 1
        out.append((int(before[w]) + lo - int(starts[w]), int(before[w]) + hi - int(starts[w])))
    return out


def local_ranges_plain(rough: list[tuple[int, int]], windows: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """:func:`local_ranges` by searching the rows (the reference, for the tests)."""
    rows = rows_of_windows(windows)
    first = np.searchsorted(rows, [lo for lo, _ in rough])
    last = np.searchsorted(rows, [hi - 1 for _, hi in rough])
    return [(int(i), int(j) + 1) for i, j in zip(first, last)]


def contact_breaks(t: np.ndarray) -> np.ndarray:
    """Gaps that split a contact segment: over GAP_FACTOR x the median step and over CONTACT_GAP_S."""
    dt = np.diff(t)
    med = float(np.median(dt)) if len(dt) else 0.0
    return np.flatnonzero((dt > GAP_FACTOR * med) & (dt > CONTACT_GAP_S)) + 1


def median_step_and_breaks(t: np.ndarray, block: int = 1 << 16) -> tuple[float, np.ndarray]:
    """``float(np.median(np.diff(t)))`` and :func:`contact_breaks` (``len(t) >= 2``) from one array of steps:
    the median taken in it (an order statistic: the same value), the steps of the breaks again by blocks
    (elementwise: the same steps)."""
    med = float(np.median(np.diff(t), overwrite_input=True))
    parts = []
    for i in range(0, len(t) - 1, block):
        dt = np.diff(t[i:i + block + 1])  # steps i .. i + block - 1
        parts.append(np.flatnonzero((dt > GAP_FACTOR * med) & (dt > CONTACT_GAP_S)) + (i + 1))
    return med, np.concatenate(parts) if parts else np.empty(0, dtype=np.intp)


def _grow(rough: list[tuple[int, int]], margin: int, n: int) -> list[tuple[int, int]]:
    """Rough segments grown by ``margin`` samples, merged where they overlap."""
    out: list[list[int]] = []
    for a, b in rough:
        a2, b2 = max(0, a - margin), min(n, b + margin)
        if out and a2 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b2)
        else:
            out.append([a2, b2])
    return [(a, b) for a, b in out]


def _bias(force: ForceRows, opt: IdentifyOptions) -> Bias:
    """The given bias (with the noise of the free motion), or one estimated from free motion."""
    if opt.force_bias is None:
        return estimate_bias(force, opt.threshold)
    bias = Bias(np.asarray(opt.force_bias, float), np.zeros(3), 0, True)
    free0 = row_norms(force, bias.force) < 0.5 * opt.threshold
    if free0.sum() > 10:
        bias.noise_std = masked_std(force, free0)  # = force[free0].std(axis=0), by blocks
    return bias


def _no_contact(raw: ForceRows, bias: np.ndarray, threshold: float) -> FitError:
    mag = row_norms(raw, bias)
    return FitError(
        f"no contact found: the force (bias removed) never exceeds the threshold {threshold:g} N; "
        f"the largest force seen is {float(np.nanmax(mag)) if mag.size else 0.0:.3g} N "
        f"(raw |F| up to {float(np.nanmax(row_norms(raw))) if len(raw) else 0.0:.3g} N). "
        "Check the force topic, or lower --threshold"
    )


def detect_contacts(aligned: AlignedStreams, opt: IdentifyOptions) -> Contacts:
    """Bias, rough contacts where the smoothed ``|F - b|`` exceeds the threshold, and their windows."""
    raw, tv = aligned.force, aligned.t_valid
    bias = _bias(raw, opt)
    b = bias.force
    dt_med, breaks = median_step_and_breaks(tv)  # = np.median(np.diff(tv)), contact_breaks(tv)
    merge = max(1, int(round(MERGE_S / dt_med)))
    # detect on the force averaged over a few samples, so that noise alone does not count as contact
    # (each axis of F - b smoothed, then |.|), one block of rows at a time
    axes = [offset_column(raw, b, i) for i in range(3)]
    rough = [s for s in segments(smoothed_above(axes, len(raw), SMOOTH_SAMPLES, opt.threshold), breaks, merge)
             if s[1] - s[0] >= 2]
    if not rough:
        raise _no_contact(raw, b, opt.threshold)
    margin = max(2, int(round(WINDOW_MARGIN_S / dt_med)))
    windows = _grow(rough, margin, len(tv))
    noise_n = float(np.sqrt(np.mean(bias.noise_std**2))) if bias.noise_std.size else 0.0
    # only the windows' force is read later (= (raw - b)[rows], made as it is read): the whole stream's is as
    # large as the log's force
    return Contacts(bias, WindowForce.of(raw, b, windows), merge, rough, windows, local_ranges(rough, windows),
                    noise_n)


def window_force_of(raw: ForceRows, b: np.ndarray, windows: list[tuple[int, int]]) -> np.ndarray:
    """``(raw - b)[rows]`` over the windows' rows, window by window into one array (elementwise: the same
    bits; no (W,) index array cast to intp for the gather)."""
    out = np.empty((sum(hi - lo for lo, hi in windows), raw.shape[1]))
    at = 0
    for lo, hi in windows:
        np.subtract(raw[lo:hi], b, out=out[at:at + hi - lo])
        at += hi - lo
    return out
