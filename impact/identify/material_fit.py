"""Fit: ``f = k z + d zd`` on the contact samples by the batch least squares of eq. 18, checked
against the recursive eqs. 20-22, with statistics and per-segment fits (docs/identify.md, "Fit")."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from impact.errors import FitError
from impact.identify.fit import (FitStatistics, RecursiveLeastSquares, SegmentFit, batch_fit, fit_statistics,
                                 per_segment)
from impact.identify.messages import Diagnostics
from impact.identify.onsets import ContactSamples, Onsets
from impact.identify.options import IdentifyOptions

BIG_ONSET_SHIFT_M = 0.002  # onset corrections larger than this are reported


@dataclass(frozen=True)
class MaterialFit:
    stiffness: float  # N/m
    damping: float  # N s/m
    stats: FitStatistics
    rls_final: np.ndarray
    rls_batch_max_difference: float
    segments: list[SegmentFit]
    max_penetration: float  # m
    max_penetration_given: bool
    observed_max_penetration: float  # m
    samples: ContactSamples  # those fitted (within --depth-range)
    depth: np.ndarray | None  # m, their penetration from the force onset (no fitted correction); None: it is
    # z - shift[group] (Dataset.depths), taken when read


def _restrict_depth(samples: ContactSamples, depth: np.ndarray, opt: IdentifyOptions,
                    report: Diagnostics) -> tuple[ContactSamples, np.ndarray, float]:
    """The samples within --depth-range, and the damping of the whole contact (>= 0; a narrow
    depth range holds too little velocity to fit it)."""
    assert opt.depth_range is not None
    d_whole = max(float(batch_fit(samples.z, samples.zd, samples.f, opt.regularization)[1]), 0.0)
    lo_z, hi_z = opt.depth_range
    keep = (depth >= lo_z) & (depth <= hi_z)
    if keep.sum() < max(10, opt.min_samples // 5):
        raise FitError(
            f"--depth-range {lo_z * 1e3:g}..{hi_z * 1e3:g} mm holds {int(keep.sum())} contact samples; the observed "
            f"penetrations (from the force onset) are {float(depth.min()) * 1e3:.2f} .. {float(depth.max()) * 1e3:.2f} "
            "mm. Choose a range inside them")
    report.note(f"fit restricted to penetrations {lo_z * 1e3:g} .. {hi_z * 1e3:g} mm (--depth-range): "
                f"{int(keep.sum())} samples")
    return samples.take(keep), depth[keep], d_whole


def _without_negative_damping(s: ContactSamples, n_groups: int, theta: np.ndarray, stats: FitStatistics,
                              opt: IdentifyOptions, report: Diagnostics) -> tuple[np.ndarray, FitStatistics]:
    """A damping significantly below zero is an error; one not significantly so is refitted as d = 0."""
    d = float(theta[1])
    if stats.damping_ci95[1] < 0:
        raise FitError(
            f"the fit gives damping d = {d:.4g} N s/m < 0 (95 % interval {stats.damping_ci95[0]:.3g} .. "
            f"{stats.damping_ci95[1]:.3g}): the force lags the motion. Likely causes: a clock offset between the "
            "force and the kinematics (try --time log or --clock-offset), a filtered (delayed) force signal, "
            "or joint velocities that lead the positions"
        )
    report.warn(f"damping estimate {d:.3g} N s/m is negative but not significantly so; fitted k alone with d = 0")
    k = float(np.dot(s.f, s.z) / (np.dot(s.z, s.z) + opt.regularization))
    theta = np.array([k, 0.0])
    return theta, fit_statistics(s.z, s.zd, s.f, theta, s.group, n_groups)


def _non_decreasing(a: np.ndarray, block: int = 1 << 16) -> bool:
    """``bool(np.all(np.diff(a) >= 0))``, one block at a time."""
    for i in range(0, max(len(a) - 1, 0), block):
        part = a[i:i + block + 1]  # the block and the next one's first value
        if not bool(np.all(part[1:] >= part[:-1])):
            return False
    return True


def _segment_fits(s: ContactSamples, onsets: Onsets, reg: float, lean: bool = True) -> list[SegmentFit]:
    """Each segment's own fit and extremes. ``lean``: samples already in segment order (as the onsets
    collect them) are read as they are, not sorted into copies (a stable sort of them is the identity)."""
    per = per_segment(s.z, s.zd, s.f, s.group, onsets.n_segments, reg)
    if lean and _non_decreasing(s.group):
        z, f, g = s.z, s.f, s.group
    else:
        order = np.argsort(s.group, kind="stable")  # each segment's samples one slice (a max needs no order)
        z, f, g = s.z[order], s.f[order], s.group[order]
    edges = np.searchsorted(g, np.arange(onsets.n_segments + 1))
    starts = onsets.starts_s()  # = t_w[a] of each span
    segs = []
    for j, ((a, _), (m, kj, dj)) in enumerate(zip(onsets.spans, per)):
        lo, hi = int(edges[j]), int(edges[j + 1])
        if lo == hi:
            continue
        segs.append(SegmentFit(j, float(starts[j]), m, kj, dj, float(z[lo:hi].max()), float(f[lo:hi].max()),
                               float(onsets.shift[j])))
    return segs


def fit_material(onsets: Onsets, opt: IdentifyOptions, final: bool, report: Diagnostics) -> MaterialFit:
    """The fit (``final``: a negative damping is an error or refitted with d = 0; else kept)."""
    s = onsets.samples
    depth: np.ndarray | None = None
    d_whole = None
    if opt.depth_range is not None:
        if not len(s.local):  # the samples' index among the window samples, restricted with them
            s = replace(s, local=onsets.local())
        s, depth, d_whole = _restrict_depth(s, _depth(s, onsets), opt, report)
    G = onsets.n_segments
    theta = batch_fit(s.z, s.zd, s.f, opt.regularization)  # eq. 18
    rls_last = RecursiveLeastSquares(opt.regularization).update_last(s.z, s.zd, s.f)  # eqs. 20-22, the last step
    rls_diff = float(np.max(np.abs(rls_last - theta) / np.maximum(np.abs(theta), 1e-12)))
    if d_whole is not None:
        # k over the depth range with d held at the whole contact's: k = sum (f - d zd) z / sum z^2
        theta = np.array([float(np.dot(s.f - d_whole * s.zd, s.z) / (np.dot(s.z, s.z) + opt.regularization)), d_whole])
        report.note(f"--depth-range: k fitted over the range with d held at the whole contact's {d_whole:.4g} N s/m")
    stats = fit_statistics(s.z, s.zd, s.f, theta, s.group, G)
    if theta[1] < 0 and final:
        theta, stats = _without_negative_damping(s, G, theta, stats, opt, report)
    report.warnings.extend(stats.warnings)
    shift = onsets.shift
    big = np.abs(shift) > BIG_ONSET_SHIFT_M
    if big.any():
        report.warn(f"{int(big.sum())} contact onset(s) moved by more than 2 mm (largest "
                    f"{np.abs(shift).max() * 1e3:.2f} mm) by the fit: the first contact samples may not follow the "
                    "linear model")
    segs = _segment_fits(s, onsets, opt.regularization)
    observed = float(s.z.max())
    if opt.max_penetration is not None:
        zmax, given = float(opt.max_penetration), True
    else:
        zmax, given = observed, False
        report.warn(f"max_penetration set to the largest observed penetration {observed * 1e3:.2f} mm; "
                    "give the allowed deformation with --max-penetration")
    # without --depth-range the penetrations are z - shift[group], taken when read (Dataset.depths)
    return MaterialFit(float(theta[0]), float(theta[1]), stats, rls_last, rls_diff, segs, zmax, given, observed,
                       s, depth)


def _depth(s: ContactSamples, onsets: Onsets) -> np.ndarray:
    """``s.z - onsets.shift[s.group]`` (m, from the onset where the force left its free-motion level), the
    difference written into the gathered shifts (elementwise: the same values)."""
    depth: np.ndarray = onsets.shift[s.group]
    np.subtract(s.z, depth, out=depth)
    return depth
