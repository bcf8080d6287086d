"""Choose the wrench's frame: the readings the labels allow are each fitted, the most consistent one
kept, and why said (docs/identify.md, "Frames")."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from impact.errors import FitError, LogError
from impact.identify.align import PreparedStreams
from impact.identify.frames import Reading, candidate_readings
from impact.identify.kinds import FrameKind
from impact.identify.one_fit import fit_once
from impact.identify.options import IdentifyOptions
from impact.identify.result import IdentifyResult
from impact.identify.streams import PoseStream

BASE_FRAME_NAMES = {"", "world", "base", "base_link", "map", "odom", "O (base)"}
QUATERNION_TOLERANCE = 1e-3  # | |q| - 1 | allowed in logged orientations
CLEARLY_BETTER = 1.1  # a frame reading wins on the data when the other's RMSE is this many times larger


def _check_quaternions(pose: PoseStream) -> None:
    """Orientations must be unit quaternions (x, y, z, w)."""
    q = pose.orientation
    if q is None or len(q) == 0:
        return
    norm = np.linalg.norm(q, axis=1)
    bad = np.isfinite(norm) & (np.abs(norm - 1.0) > QUATERNION_TOLERANCE)
    if bad.any():
        raise LogError(
            f"{pose.topic}: {int(bad.sum())} of {len(q)} orientations are not unit quaternions (norms "
            f"{float(norm[np.isfinite(norm)].min()):.4g} .. {float(norm[np.isfinite(norm)].max()):.4g}, allowed "
            f"1 +- {QUATERNION_TOLERANCE:g}); the pose's orientation must be a unit quaternion (x, y, z, w). "
            "If the wrench is in the base frame, say so with --wrench-frame base"
        )


def _has_orientation(pose: PoseStream | None) -> bool:
    return pose is not None and pose.orientation is not None and len(pose.orientation) > 0 and bool(
        np.any(np.abs(pose.orientation) > 0))


def frame_readings(prep: PreparedStreams, opt: IdentifyOptions) -> tuple[PreparedStreams, list[Reading]]:
    """The readings of the wrench's frame to fit (the streams with the notes about the pose's labels)."""
    readings, label_notes = candidate_readings(prep.method, prep.robot, prep.force_stream, prep.pose,
                                               opt.wrench_frame, opt.pose_frames, BASE_FRAME_NAMES)
    prep = replace(prep, notes=(*prep.notes, *label_notes))
    if any(r.kind is FrameKind.POSE for r in readings) and prep.pose is not None:
        if opt.wrench_frame != "auto" or len(readings) == 1:
            _check_quaternions(prep.pose)
        elif not _has_orientation(prep.pose):
            readings = [r for r in readings if r.kind is not FrameKind.POSE]
        else:
            _check_quaternions(prep.pose)
    return prep, readings


def fit_frames(prep: PreparedStreams, opt: IdentifyOptions, readings: list[Reading], topics: dict[str, str],
               final: bool) -> IdentifyResult:
    """The fit in the one reading, or in the most consistent of several."""
    if len(readings) == 1:
        res = fit_once(prep, opt, readings[0], prep.offset_ns, topics, final, keep_data=final)
        res.report.note(readings[0].note)
        return res
    return _choose_reading(prep, opt, readings, topics, final)


Tried = list[tuple[Reading, "IdentifyResult | None", str]]


def _describe(tried: Tried) -> str:
    return "; ".join(
        f"{r.label}: " + (f"k = {res.stiffness:.4g} N/m, RMSE {res.stats.rmse:.3g} N, R^2 {res.stats.r2:.3f}"
                          if res is not None else msg.split(":")[0])
        for r, res, msg in tried)


def _choose_reading(prep: PreparedStreams, opt: IdentifyOptions, readings: list[Reading], topics: dict[str, str],
                    final: bool) -> IdentifyResult:
    """Fit every physically possible frame reading; keep the most consistent one (say which and why)."""
    tried: Tried = []
    for r in readings:
        try:
            tried.append((r, fit_once(prep, opt, r, prep.offset_ns, topics, final, keep_data=final), ""))
        except FitError as exc:
            tried.append((r, None, str(exc)))
    ok = [(r, res) for r, res, _ in tried if res is not None]
    if not ok:
        # every reading fails: report the failure of the reading the labels favour
        raise FitError(next(msg for r, _, msg in tried if r.by_labels) if any(r.by_labels for r, _, _ in tried)
                       else tried[0][2])
    ok.sort(key=lambda x: x[1].stats.rmse)
    best_r, best = ok[0]
    labelled = next(((r, res) for r, res in ok if r.by_labels), None)
    describe = _describe(tried)
    clear = len(ok) == 1 or ok[1][1].stats.rmse > CLEARLY_BETTER * best.stats.rmse
    if not clear and labelled is not None:
        best_r, best = labelled
        why = (f"the data cannot tell the readings apart ({describe}); chose {best_r.label} from the frame labels")
    elif not clear:
        why = f"the data barely tell the readings apart ({describe}); chose the tightest fit, {best_r.label}"
    else:
        why = f"chose {best_r.label}, the tightest fit with the force growing with the penetration ({describe})"
    best.report.note(f"wrench frame: {why}")
    best.frame_choice = best_r.label
    if clear and labelled is not None and labelled[0] is not best_r:
        best.report.frame_warnings.append(
            f"the log's frame labels say {labelled[0].label}, but the data fit {best_r.label} much better "
            f"({describe}); check the frame ids, or give --wrench-frame / --pose-frames")
    failed_labelled = [r for r, res, _ in tried if res is None and r.by_labels]
    if failed_labelled:
        best.report.frame_warnings.append(
            f"the log's frame labels say {failed_labelled[0].label}, but read so the data do not fit ({describe}); "
            f"used {best_r.label}. Check the frame ids, or give --wrench-frame / --pose-frames")
    if any(res is None for _, res, _ in tried):
        failed = [f"{r.label} ({msg.split('. ')[0]})" for r, res, msg in tried if res is None]
        best.report.note("readings that do not fit: " + "; ".join(failed))
    return best
