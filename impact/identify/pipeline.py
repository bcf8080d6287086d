"""From extracted streams to stiffness and damping: the whole of ``impact identify``.

Three ways to get deformation and force, chosen from what the log holds:

- ``pose``: a tool pose and a wrench topic; no robot model (any robot);
- ``joints``: joint states through the robot model (``p = FK(q)``, ``pdot = J_p qd``),
  force from a wrench topic or FrankaState's ``O_F_ext_hat_K``;
- ``torques``: joint states and external joint torques only, ``F = pinv(J_p^T) tau_ext``.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from impact.errors import FitError, LogError
from impact.identify import contact as C
from impact.identify import fit as FIT
from impact.identify import frames as F
from impact.identify import latency as L
from impact.identify import timebase as TB
from impact.identify.motion_memo import MotionMemo
from impact.identify.smoothing import smooth_pieces
from impact.identify.streams import JointStream, LogData, PoseStream, Stream, WrenchStream

BASE_FRAME_NAMES = {"", "world", "base", "base_link", "map", "odom", "O (base)"}
MERGE_S = 0.005  # contact runs closer than this are one segment (s)
WINDOW_MARGIN_S = 0.03  # kinematics are computed this far around each contact (s)
MIN_SEGMENT_SAMPLES = 5
SMOOTH_SAMPLES = 5  # moving average used to detect contacts (not in the fit)
CONTACT_GAP_S = 0.04  # a time gap longer than this (and GAP_FACTOR x the median step) splits a contact segment (s)
QUATERNION_TOLERANCE = 1e-3  # | |q| - 1 | allowed in logged orientations
CLEARLY_BETTER = 1.1  # a frame reading wins on the data when the other's RMSE is this many times larger
MIN_SCAN_SPEED_SPREAD = 2e-3  # m/s: with less spread of the speed along n a delay is not identifiable
LATENCY_LOCAL_S = 0.003  # s, after a delay is removed, what remains is looked for within +- this
LATENCY_SIGNIFICANT_SE = 2.0  # a delay estimate is removed when it is this many standard errors from zero
HYSTERESIS_SHARE = 0.25  # loading and unloading stiffness further apart than this share of k are reported
RESIDUAL_NOISE_RATIO = 2.0  # fit RMSE above this many free-motion noise levels: the model mismatch is reported


@dataclass(frozen=True)
class IdentifyOptions:
    threshold: float = C.DEFAULT_THRESHOLD  # N
    normal: tuple[float, float, float] | None = None  # into the material; None: estimate
    normal_from: str = "force"  # force (mean contact force direction) | motion (principal axis of the motion)
    force_sign: str = "auto"  # auto | on-material (logged force is the robot's on the material) | on-robot
    time: str = "auto"  # auto | header | log
    method: str = "auto"  # auto | pose | joints | torques
    regularization: float = FIT.DEFAULT_REGULARIZATION
    max_penetration: float | None = None  # m
    joint_map: dict[str, str] = field(default_factory=dict)
    max_bad_fraction: float = 0.1
    min_samples: int = 50
    force_bias: tuple[float, float, float] | None = None  # N, sensor frame
    clock_offset: float | None = None  # s, force stamps minus kinematic stamps; None: from the log times and the data
    max_latency: float = L.DEFAULT_MAX_LATENCY_S  # s, latency search range +-; 0: no search
    wrench_frame: str = "auto"  # auto | base | tool | a frame name
    pose_frames: str = "auto"  # auto | as-labelled | swapped
    depth_range: tuple[float, float] | None = None  # m, fit only penetrations in this range
    upper_bound: bool = False  # the material is the upper-bounding one, not the least-squares fit


@dataclass
class Dataset:
    """The contact samples the fit uses (for statistics and the plot)."""

    t: np.ndarray  # s since the first kinematic sample
    z: np.ndarray  # m (onset-corrected)
    zd: np.ndarray  # m/s
    f: np.ndarray  # N
    group: np.ndarray  # segment index of each sample
    depth: np.ndarray | None = None  # m, penetration from the force onset (before the fitted onset correction)


@dataclass
class IdentifyResult:
    stiffness: float
    damping: float
    max_penetration: float
    max_penetration_given: bool
    observed_max_penetration: float
    stats: FIT.FitStatistics
    rls_final: np.ndarray
    rls_batch_max_difference: float
    segments: list[FIT.SegmentFit]
    method: str
    normal: np.ndarray
    normal_source: str
    force_sign: int
    sign_source: str
    bias: C.Bias
    clock: str
    clock_reason: str
    clock_offset_s: float
    timings: list[TB.StreamTiming]
    topics: dict[str, str]
    notes: list[str]
    warnings: list[str]
    data: Dataset
    largest_force: float
    reading: F.Reading | None = None
    frame_choice: str = ""
    scan: L.ScanData | None = None
    noise_n: float = 0.0  # N, free-motion noise of the force along n (per-axis RMS)
    normal_angle_deg: float = float("nan")
    latency: L.LatencyEstimate | None = None
    depth: FIT.DepthTrend | None = None
    upper_bound: FIT.UpperBound | None = None
    frame_warnings: list[str] = field(default_factory=list)
    phases: list[FIT.PhaseFit] = field(default_factory=list)


def _fail_no_contact(mag: np.ndarray, threshold: float, raw: np.ndarray) -> FitError:
    return FitError(
        f"no contact found: the force (bias removed) never exceeds the threshold {threshold:g} N; "
        f"the largest force seen is {float(np.nanmax(mag)) if mag.size else 0.0:.3g} N "
        f"(raw |F| up to {float(np.nanmax(np.linalg.norm(raw, axis=1))) if raw.size else 0.0:.3g} N). "
        "Check the force topic, or lower --threshold"
    )


def map_joints(joints: JointStream, joint_map: dict[str, str], model_names: tuple[str, ...]) -> JointStream:
    """The joint stream with names renamed by ``joint_map`` and columns in the model's order."""
    names = [joint_map.get(n, n) for n in joints.names]
    unknown_map = [k for k in joint_map if k not in joints.names]
    if unknown_map:
        raise LogError(f"--joint-map renames {', '.join(unknown_map)}, which {joints.topic} does not hold; "
                       f"its joints: {', '.join(joints.names)}")
    missing = [n for n in model_names if n not in names]
    if missing:
        raise LogError(
            f"joint names do not match the robot model: {joints.topic} has {', '.join(names)}, "
            f"the model needs {', '.join(model_names)} (missing: {', '.join(missing)}). "
            "Rename them with --joint-map old=new,... or load the robot that recorded the log with --urdf"
        )
    cols = np.array([names.index(n) for n in model_names])
    identity = len(names) == len(model_names) and bool(np.all(cols == np.arange(len(cols))))

    def pick(a: np.ndarray | None) -> np.ndarray | None:
        if a is None or identity:
            return a  # no copy when the log already has the model's joints in its order
        return a[:, cols]

    return JointStream(joints.topic, joints.msgtype, joints.stamp_ns, joints.log_ns, joints.frame_id,
                       joints.has_header, names=tuple(model_names), position=pick(joints.position),  # type: ignore[arg-type]
                       velocity=pick(joints.velocity), effort=pick(joints.effort),
                       external_torque=pick(joints.external_torque))


def check_units(stream: Stream, method: str) -> None:
    """Positions that look like millimetres (or degrees) are an error."""
    def largest(a: np.ndarray) -> float:
        finite = np.isfinite(a)
        return float(np.abs(np.where(finite, a, 0.0)).max()) if finite.any() else 0.0

    if isinstance(stream, PoseStream):
        top = largest(stream.position)
        if top > 5.0:
            raise LogError(
                f"{stream.topic}: tool positions reach {top:.4g} m; they look like millimetres. "
                "Positions must be in metres"
            )
    if isinstance(stream, JointStream):
        top = largest(stream.position)
        if top > 2 * np.pi + 0.1:
            raise LogError(
                f"{stream.topic}: joint positions reach {top:.4g}; they look like millimetres "
                "or degrees. Joint positions must be in radians"
            )


def choose_method(log: LogData, opt: IdentifyOptions, model_names: tuple[str, ...] | None) -> tuple[str, list[str]]:
    """'pose', 'joints' or 'torques', and why."""
    notes: list[str] = []
    joints, wrench, pose = log.joints, log.wrench, log.pose
    if joints is None and pose is None:
        raise LogError(
            "no robot topics with kinematics: identify needs joint states (sensor_msgs/JointState or FrankaState) "
            f"or a tool pose (PoseStamped/TransformStamped); topics there: {log.describe_available()}"
        )
    if opt.method != "auto":
        need = {"pose": (pose, wrench), "joints": (joints, wrench), "torques": (joints,)}[opt.method]
        if any(x is None for x in need) or (opt.method == "torques" and joints.external_torque is None):  # type: ignore[union-attr]
            raise LogError(f"--method {opt.method}: the log lacks the streams it needs; topics there: "
                           f"{log.describe_available()}")
        return opt.method, [f"method {opt.method} (given)"]
    names_ok = False
    if joints is not None and model_names is not None:
        mapped = [opt.joint_map.get(n, n) for n in joints.names]
        names_ok = all(n in mapped for n in model_names)
    if joints is not None and names_ok and wrench is not None:
        return "joints", ["method joints: tool motion from the joint states and the robot model (J qd), force from "
                          f"{wrench.topic}"]
    if pose is not None and wrench is not None:
        if joints is not None and not names_ok:
            notes.append(f"the joints of {joints.topic} do not match the robot model; using the tool pose instead")
        return "pose", [*notes, f"method pose: tool motion from {pose.topic}, force from {wrench.topic} (no robot model)"]
    if joints is not None and names_ok and joints.external_torque is not None:
        return "torques", ["method torques: force from the external joint torques, F = pinv(J_p^T) tau_ext"]
    if joints is not None and not names_ok:
        map_joints(joints, opt.joint_map, model_names or ())  # raises the precise name error
    raise LogError(
        "no force signal: identify needs a geometry_msgs/WrenchStamped topic, a FrankaState, or external joint "
        f"torques; topics there: {log.describe_available()}"
    )


def _savgol_velocity(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Velocity of positions sampled at times ``t`` (Savitzky-Golay when uniform)."""
    if len(t) < 2:
        return np.zeros_like(p)
    if len(t) < 5:
        return np.gradient(p, t, axis=0)
    dt = np.diff(t)
    if np.ptp(dt) < 0.05 * np.median(dt):
        from scipy.signal import savgol_filter

        return savgol_filter(p, 5, 2, deriv=1, delta=float(np.median(dt)), axis=0)
    return np.gradient(p, t, axis=0)


@dataclass
class _Prepared:
    """A log's streams cleaned and on one clock, before any frame or delay is chosen."""

    method: str
    robot: object
    kin: Stream
    force_stream: Stream
    separate: bool
    clock: str
    clock_reason: str
    timings: list[TB.StreamTiming]
    offset_ns: int  # from --clock-offset or the stamps
    offset_source: str  # "given" | "stamps" | "none"
    notes: list[str]
    pose: PoseStream | None
    motion: MotionMemo | None = None  # forward kinematics of ``kin``, shared by the fits of the delay scan


def _prepare(log: LogData, robot_factory: Callable[[], object] | None, opt: IdentifyOptions) -> _Prepared:
    notes = list(log.notes)
    robot = None
    model_names = None
    if robot_factory is not None and (log.joints is not None):
        robot = robot_factory()
        model_names = tuple(robot.joint_names)  # type: ignore[attr-defined]
    method, why = choose_method(log, opt, model_names)
    notes += why
    uses_joints = method in ("joints", "torques")
    kin: Stream = log.joints if uses_joints else log.pose  # type: ignore[assignment]
    if uses_joints:
        assert robot is not None and model_names is not None
        kin = map_joints(log.joints, opt.joint_map, model_names)  # type: ignore[arg-type]
    check_units(kin, method)
    force_stream: Stream = kin if method == "torques" else log.wrench  # type: ignore[assignment]
    separate = force_stream is not kin and force_stream.topic != kin.topic
    clock, clock_reason = TB.choose_clock([kin, force_stream] if separate else [kin], opt.time)
    kin_fields = ["position"] + (["velocity"] if uses_joints and kin.velocity is not None else [])  # type: ignore[attr-defined]
    if method == "torques":
        kin_fields.append("external_torque")
    kin, kin_timing = TB.clean(kin, clock, kin_fields, opt.max_bad_fraction)
    timings = [kin_timing]
    offset_ns, source = 0, "none"
    if separate:
        force_stream, f_timing = TB.clean(force_stream, clock, ["force"], opt.max_bad_fraction)
        timings.append(f_timing)
        if opt.clock_offset is not None:
            offset_ns, source = int(round(opt.clock_offset * 1e9)), "given"
            notes.append(f"clock offset {opt.clock_offset * 1e3:.3f} ms of the force stream removed (given)")
        elif clock == "header" and opt.time == "auto":
            off = TB.clock_offset_ns(kin, force_stream)
            if abs(off) > TB.ALIGN_TOLERANCE_S * 1e9:
                offset_ns, source = off, "stamps"
                notes.append(
                    f"the header clock of {force_stream.topic} runs {off * 1e-6:.3f} ms ahead of {kin.topic}'s "
                    "(judged from the log times); removed"
                )
    pose = log.pose
    if method == "pose":
        pose = kin  # type: ignore[assignment]
    motion = (MotionMemo(robot, kin.position, kin.velocity)  # type: ignore[attr-defined]
              if method in ("joints", "torques") and isinstance(kin, JointStream) and robot is not None else None)
    return _Prepared(method, robot, kin, force_stream, separate, clock, clock_reason, timings, offset_ns, source,
                     notes, pose, motion)  # type: ignore[arg-type]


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


def identify_log(log: LogData, robot_factory: Callable[[], object] | None, opt: IdentifyOptions = IdentifyOptions()
                 ) -> IdentifyResult:
    """Identify ``k`` and ``d`` from one data set. FitError/LogError say precisely why not."""
    prep = _prepare(log, robot_factory, opt)
    readings, label_note = F.candidate_readings(prep.method, prep.robot, prep.force_stream, prep.pose, opt.wrench_frame,
                                               opt.pose_frames, BASE_FRAME_NAMES)
    prep.notes.extend(label_note)
    if any(r.kind == "pose" for r in readings) and prep.pose is not None:
        if opt.wrench_frame != "auto" or len(readings) == 1:
            _check_quaternions(prep.pose)
        elif not _has_orientation(prep.pose):
            readings = [r for r in readings if r.kind != "pose"]
        else:
            _check_quaternions(prep.pose)
    scan = _latency_search(prep, opt)
    if len(readings) == 1:
        res = _identify_at(prep, opt, readings[0], prep.offset_ns, log.topics, final=not scan)
        res.notes.append(readings[0].note)
    else:
        res = _choose_reading(prep, opt, readings, log.topics, final=not scan)
    if scan and res.scan is not None and float(np.std(res.scan.vn_w)) < MIN_SCAN_SPEED_SPREAD:
        res.notes.append(
            f"latency search skipped: the tool's speed along n barely varies (spread {np.std(res.scan.vn_w) * 1e3:.2f} "
            f"mm/s, under {MIN_SCAN_SPEED_SPREAD * 1e3:g} mm/s), so a delay cannot be told from the data; none removed "
            "(give --clock-offset if the force stream is known to lag)")
        res = _identify_at(prep, opt, res.reading, prep.offset_ns, log.topics, final=True) if res.damping < 0 else res
        if res.damping < 0:
            pass
    elif scan:
        res = _with_latency(prep, opt, res, log.topics)
    elif prep.separate and opt.clock_offset is None and opt.time == "auto":
        res.notes.append("latency search off (--max-latency 0)")
    _final_warnings(res, opt)
    return res


def _latency_search(prep: _Prepared, opt: IdentifyOptions) -> bool:
    """Whether the force's delay is estimated from the data: separate streams, nothing given."""
    return prep.separate and opt.clock_offset is None and opt.time == "auto" and opt.max_latency > 0


def _choose_reading(prep: _Prepared, opt: IdentifyOptions, readings: list[F.Reading], topics,
                    final: bool) -> IdentifyResult:
    """Fit every physically possible frame reading; keep the most consistent one (say which and why)."""
    tried: list[tuple[F.Reading, IdentifyResult | None, str]] = []
    for r in readings:
        try:
            tried.append((r, _identify_at(prep, opt, r, prep.offset_ns, topics, final), ""))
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
    describe = "; ".join(
        f"{r.label}: " + (f"k = {res.stiffness:.4g} N/m, RMSE {res.stats.rmse:.3g} N, R^2 {res.stats.r2:.3f}"
                          if res is not None else msg.split(":")[0])
        for r, res, msg in tried)
    clear = len(ok) == 1 or ok[1][1].stats.rmse > CLEARLY_BETTER * best.stats.rmse
    if not clear and labelled is not None:
        best_r, best = labelled
        why = (f"the data cannot tell the readings apart ({describe}); chose {best_r.label} from the frame labels")
    elif not clear:
        why = f"the data barely tell the readings apart ({describe}); chose the tightest fit, {best_r.label}"
    else:
        why = f"chose {best_r.label}, the tightest fit with the force growing with the penetration ({describe})"
    best.notes.append(f"wrench frame: {why}")
    best.frame_choice = best_r.label
    if clear and labelled is not None and labelled[0] is not best_r:
        best.frame_warnings.append(f"the log's frame labels say {labelled[0].label}, but the data fit {best_r.label} "
                             f"much better ({describe}); check the frame ids, or give --wrench-frame / --pose-frames")
    failed_labelled = [r for r, res, _ in tried if res is None and r.by_labels]
    if failed_labelled:
        best.frame_warnings.append(f"the log's frame labels say {failed_labelled[0].label}, but read so the data do "
                                   f"not fit ({describe}); used {best_r.label}. Check the frame ids, or give "
                                   "--wrench-frame / --pose-frames")
    if any(res is None for _, res, _ in tried):
        failed = [f"{r.label} ({msg.split('. ')[0]})" for r, res, msg in tried if res is None]
        best.notes.append("readings that do not fit: " + "; ".join(failed))
    return best


def _with_latency(prep: _Prepared, opt: IdentifyOptions, res: IdentifyResult, topics) -> IdentifyResult:
    """Estimate the force's delay behind the motion from the data; refit with it removed."""
    assert res.scan is not None and res.reading is not None
    first = L.estimate_latency(res.scan, opt.max_latency)
    est = first
    # A delay and a damping change look alike to first order (f(t) ~ k z + (d - k tau) zd); only the
    # accelerations tell them apart. A delay the data do not support clearly (|tau| < SIGNIFICANT_SE
    # standard errors) is not removed, but the intervals widen to cover it.
    significant = abs(est.latency_s) > LATENCY_SIGNIFICANT_SE * est.se_s
    offset = prep.offset_ns
    if significant:
        # The first scan used the contact samples chosen without the delay: choose them again with it
        # removed and scan what remains (twice at most), so that the samples do not bias the delay.
        # Other minima about as low (short contacts, a few samples long) are followed the same way and
        # the delay whose own fit leaves the smallest residual is kept.
        best_fit: tuple[float, int, L.LatencyEstimate] | None = None
        starts = [est.latency_s, *L.other_minima(est)]
        for start in starts:
            off = prep.offset_ns + int(round(start * 1e9))
            total, cand = start, est
            try:
                for _ in range(2):
                    again = _identify_at(prep, opt, res.reading, off, topics, final=False)
                    assert again.scan is not None
                    rest = L.estimate_latency(again.scan, opt.max_latency, local=LATENCY_LOCAL_S)
                    total += rest.latency_s
                    off += int(round(rest.latency_s * 1e9))
                    cand = L.replace_latency(rest, total)
                    if abs(rest.latency_s) < 0.05 * max(cand.se_s, 1e-5):
                        break
                rmse = (_identify_at(prep, opt, res.reading, off, topics, final=False).stats.rmse
                        if len(starts) > 1 else 0.0)  # one candidate: nothing to compare
            except FitError:
                continue
            if best_fit is None or rmse < best_fit[0]:
                best_fit = (rmse, off, cand)
        if best_fit is not None:
            _, offset, est = best_fit
    new = _identify_at(prep, opt, res.reading, offset, topics, final=True)
    new.notes = list(res.notes) + [n for n in new.notes if n not in res.notes]
    new.frame_choice = res.frame_choice
    new.frame_warnings = list(res.frame_warnings)
    new.latency = est
    interval = f"95 % {est.ci95[0] * 1e3:.3f} .. {est.ci95[1] * 1e3:.3f} ms"
    if not significant:
        new.notes.append(
            f"latency from the data: {est.latency_s * 1e3:+.3f} ms ({interval}"
            + (", beyond the clock offset the stamps revealed" if prep.offset_source == "stamps" else "")
            + f"): not clearly different from zero (under {LATENCY_SIGNIFICANT_SE:g} standard errors), not removed; "
            "the k and d intervals include it (--clock-offset overrides, --max-latency 0 turns the search off)")
        spread = np.hypot(est.se_s, est.latency_s)
        new.stats = FIT.widen(new.stats, new.stiffness, new.damping, np.abs(est.dtheta_dtau) * spread)
        return new
    new.notes.append(
        f"latency from the data: the force lags the motion by {est.latency_s * 1e3:.3f} ms ({interval}; the delay "
        f"within +-{est.max_latency_s * 1e3:g} ms that minimises the fit residual: RMSE {est.rmse_best:.3g} N, "
        f"{first.rmse_zero:.3g} N at no delay); removed"
        + (" on top of the clock offset the stamps revealed" if prep.offset_source == "stamps" else "")
        + " (--clock-offset overrides, --max-latency 0 turns the search off)")
    # carry the delay's uncertainty into k and d: se^2 = se_fit^2 + (d theta / d tau)^2 se_tau^2
    new.stats = FIT.widen(new.stats, new.stiffness, new.damping, np.abs(est.dtheta_dtau) * est.se_s)
    return new


def _identify_at(prep: _Prepared, opt: IdentifyOptions, reading: F.Reading, offset_ns: int,
                 topics: dict[str, str], final: bool = True) -> IdentifyResult:
    """One fit with the force stream's stamps moved by ``offset_ns`` and the wrench read in ``reading``
    (``final``: a negative damping is an error or refitted with d = 0; else kept, a delay scan follows)."""
    notes = list(prep.notes)
    warnings: list[str] = []
    method, robot, kin, clock, separate = prep.method, prep.robot, prep.kin, prep.clock, prep.separate
    timings = [TB.StreamTiming(**tm.as_dict()) for tm in prep.timings]
    for tm in timings[1:]:
        tm.offset_removed_s = offset_ns * 1e-9
    t_ns = TB.times_of(kin, clock)
    t0 = int(t_ns[0])
    frame_kind = reading.kind
    native: tuple[Stream, np.ndarray] | None = None

    # -- one time base: the slower of the two streams ---------------------
    if method == "torques":
        from impact.identify.kinematics import force_from_torques

        t = (t_ns - t0) * 1e-9
        Fz = force_from_torques(robot, kin.position, kin.external_torque)  # type: ignore[arg-type, attr-defined]
        base_note = f"time base: {kin.topic} ({clock} clock)"
        step_s = float(np.median(np.diff(t)))
    else:
        w: WrenchStream = prep.force_stream  # type: ignore[assignment]
        tk = (t_ns - t0) * 1e-9
        tf = (TB.times_of(w, clock) - t0 - offset_ns) * 1e-9
        med_f = float(np.median(np.diff(tf))) if len(tf) > 1 else 0.0
        med_k = float(np.median(np.diff(tk)))
        if separate and med_f > 1.2 * med_k:
            # The force is the slower stream: interpolate the smooth kinematics onto its stamps
            # (interpolating a force that jumps at impacts would smear the jumps).
            inside = (tf >= tk[0]) & (tf <= tk[-1])
            t = tf[inside]
            native = (kin, tk)  # the scan of the delay interpolates the kinematics at their own rate
            kin = _resample_stream(kin, tk, t, TB.GAP_FACTOR * med_k, t0)
            Fz = w.force[inside]
            base_note = f"time base: {w.topic} at {1 / med_f:.0f} Hz; {kin.topic} interpolated onto it ({clock} clock)"
            step_s = med_f
        else:
            t = tk
            Fz = TB.resample(tf, w.force, t, max_step=TB.GAP_FACTOR * med_f) if separate else w.force
            base_note = f"time base: {kin.topic} at {1 / med_k:.0f} Hz" + (
                f"; {w.topic} interpolated onto it" if separate else "") + f" ({clock} clock)"
            step_s = med_k
        if len(t) < 2 or not np.isfinite(Fz).all(axis=1).any():
            raise LogError(
                f"the force stream {w.topic} ({tf[0]:.3f} .. {tf[-1]:.3f} s) and the kinematic stream {kin.topic} "
                f"({tk[0]:.3f} .. {tk[-1]:.3f} s, {clock} clock) do not overlap in time; try --time log"
            )
    notes.append(base_note)
    valid = np.isfinite(Fz).all(axis=1)
    if valid.sum() < 2:
        raise LogError(f"the force and kinematic streams do not overlap in time ({clock} clock)")
    idx_valid = np.flatnonzero(valid)
    if len(idx_valid) == len(t):
        Fv, tv = Fz, t  # no copies when every sample has a force
    else:
        Fv, tv = Fz[idx_valid], t[idx_valid]

    # -- bias and rough contact (frame-free: |F - b|) --------------------
    if opt.force_bias is not None:
        bias = C.Bias(np.asarray(opt.force_bias, float), np.zeros(3), 0, True)
        free0 = np.linalg.norm(Fv - bias.force, axis=1) < 0.5 * opt.threshold
        if free0.sum() > 10:
            bias.noise_std = Fv[free0].std(axis=0)
    else:
        bias = C.estimate_bias(Fv, opt.threshold)
    Fc = Fv - bias.force
    del Fz
    mag = np.linalg.norm(Fc, axis=1)
    dt_med = float(np.median(np.diff(tv)))
    breaks = _contact_breaks(tv)
    merge = max(1, int(round(MERGE_S / dt_med)))
    # detect on the force averaged over a few samples, so that noise alone does not count as contact
    mag_s = np.linalg.norm(np.stack([C.smooth(Fc[:, i], SMOOTH_SAMPLES) for i in range(3)], axis=1), axis=1)
    rough = [s for s in C.segments(mag_s > opt.threshold, breaks, merge) if s[1] - s[0] >= 2]
    if not rough:
        raise _fail_no_contact(mag, opt.threshold, Fv)

    # -- kinematics on windows around the contacts -----------------------
    margin = max(2, int(round(WINDOW_MARGIN_S / dt_med)))
    windows = _windows(rough, margin, len(tv), breaks)
    W = np.concatenate([np.arange(a, b) for a, b in windows])
    pos, vel, rot = _kinematics(method, robot, kin, idx_valid[W], t, frame_kind, prep.pose, notes, windows,
                                prep.motion)
    Fw = Fc[W]
    if rot is not None:
        Fw = np.einsum("nij,nj->ni", rot, Fw)
    where = np.full(len(tv), -1)
    where[W] = np.arange(len(W))

    # -- normal and sign -------------------------------------------------
    rough_local = [(where[a], where[b - 1] + 1) for a, b in rough]
    in_contact = np.concatenate([np.arange(a, b) for a, b in rough_local])
    disp = np.concatenate([pos[a:b] - pos[a] for a, b in rough_local])
    normal_angle = float("nan")
    if opt.normal is not None:
        n = np.asarray(opt.normal, float)
        n = n / np.linalg.norm(n)
        normal_source = "given (--normal)"
    else:
        n_motion, share = C.estimate_normal(disp, np.linalg.norm(Fw[in_contact], axis=1))
        if opt.normal_from == "motion":
            n = n_motion
            normal_source = f"estimated from the motion during contact ({100 * share:.1f} % of it along n)"
        else:
            n = C.normal_from_force(Fw[in_contact], disp)
            normal_angle = float(np.degrees(np.arccos(np.clip(abs(n @ n_motion), -1.0, 1.0))))
            normal_source = (f"estimated from the contact force direction, oriented by the motion into the material "
                             f"(the motion's principal axis is {normal_angle:.1f} deg away)")
            if normal_angle > 15:
                warnings.append(f"the tool moved {normal_angle:.0f} deg away from the force direction during contact "
                                "(sliding or a compliant controller); check the normal or give --normal")
    fn_raw = Fw @ n
    if opt.force_sign == "auto":
        sign = C.detect_sign(fn_raw[in_contact])
        sign_source = ("detected: the logged force is the force on the material (f = n.F)" if sign > 0 else
                       "detected: the logged force is the force on the robot (f = -n.F)")
    else:
        sign = 1 if opt.force_sign == "on-material" else -1
        sign_source = f"given (--force-sign {opt.force_sign})"
        if np.sum(sign * fn_raw[in_contact]) < 0:
            warnings.append("with the given --force-sign the contact force is mostly negative; the sign is likely wrong")
    f_all = sign * fn_raw
    direction = Fw[in_contact].mean(axis=0)
    if np.linalg.norm(direction) > 0:
        angle = np.degrees(np.arccos(np.clip(abs(direction @ n) / np.linalg.norm(direction), -1, 1)))
        if angle > 20:
            warnings.append(f"the mean contact force is {angle:.0f} deg away from the normal: friction or a wrong normal")

    # -- fine segments and onsets ----------------------------------------
    sigma_n = float(np.sqrt(np.mean(bias.noise_std**2))) if bias.noise_std.size else 0.0
    level = max(3.0 * sigma_n, 0.05 * opt.threshold)
    t_w = tv[W]
    local_breaks = np.flatnonzero(np.diff(W) != 1) + 1
    local_breaks = np.union1d(local_breaks, _contact_breaks(t_w)) if len(t_w) > 2 else local_breaks
    f_smooth = C.smooth(f_all, SMOOTH_SAMPLES)
    fine = [(a, b) for a, b in C.segments(f_all > opt.threshold, local_breaks, merge)
            if f_smooth[a:b].max() > opt.threshold]
    bounds = np.concatenate([[0], local_breaks, [len(W)]]).astype(int)
    seg_info = []
    last_stop = 0
    for a, b in fine:
        if a < last_stop:
            continue  # already inside the previous segment, grown to its free-motion level
        blk = int(np.searchsorted(bounds, a, side="right") - 1)
        lo, hi = max(int(bounds[blk]), last_stop), int(bounds[blk + 1])
        a, b = C.extend_to_level(f_all, a, b, level, lo, hi)
        if b - a < MIN_SEGMENT_SAMPLES:
            continue
        if a > lo:
            frac = C.onset_fraction(f_all[a - 1], f_all[a], level)
            p_c = pos[a - 1] + frac * (pos[a] - pos[a - 1])
        else:
            p_c = pos[a]
        last_stop = b
        seg_info.append((a, b, blk, p_c))
    total = int(sum(b - a for a, b, _, _ in seg_info))
    if total < opt.min_samples:
        raise FitError(
            f"too few contact samples: {total} samples in {len(seg_info)} contact segment(s) "
            f"(need at least {opt.min_samples}, --min-samples); the largest force seen is {float(np.max(f_all)):.3g} N. "
            "Record longer or deeper contacts"
        )
    regions = []
    for j, (a, b, blk, _) in enumerate(seg_info):
        r0 = seg_info[j - 1][1] if j > 0 and seg_info[j - 1][2] == blk else int(bounds[blk])
        r1 = seg_info[j + 1][0] if j + 1 < len(seg_info) and seg_info[j + 1][2] == blk else int(bounds[blk + 1])
        regions.append((r0, r1))

    def collect(spans: list[tuple[int, int]], shift: np.ndarray):
        parts = [((pos[a:b] - seg_info[j][3]) @ n + shift[j], vel[a:b] @ n, f_all[a:b], t_w[a:b], np.full(b - a, j),
                  np.arange(a, b)) for j, (a, b) in enumerate(spans)]
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(6))

    spans = [(a, b) for a, b, _, _ in seg_info]
    G = len(seg_info)
    shift = np.zeros(G)

    # -- fit -------------------------------------------------------------
    for rnd in range(3):
        z, zd, f, tt, g, _ = collect(spans, shift)
        theta0, c = FIT.onset_corrections(z, zd, f, g, G)
        if not theta0[0] > 0:
            raise FitError(
                f"the fit gives stiffness k = {theta0[0]:.4g} N/m <= 0: the force does not grow with the penetration. "
                "Likely causes: a wrong contact normal (--normal points into the material), a wrong force sign "
                "(--force-sign), a wrench frame read wrongly (--wrench-frame), or force and motion from different "
                "contacts"
            )
        shift = shift + c / theta0[0]  # each segment's reference moved to its estimated true onset
        if rnd == 2:
            break
        # Choose the contact samples by the model's state (z > 0 and a pushing force k z + d zd > 0),
        # not by the noisy measured force: selecting on the measured force would truncate its noise.
        new_spans = []
        for j, ((a, b), (r0, r1)) in enumerate(zip(spans, regions)):
            zz = (pos[r0:r1] - seg_info[j][3]) @ n + shift[j]
            pushing = (zz > 0) & (theta0[0] * zz + theta0[1] * (vel[r0:r1] @ n) > 0)
            peak = a + int(np.argmax(f_all[a:b])) - r0
            if not pushing[peak]:
                new_spans.append((a, b))
                continue
            s0 = peak
            while s0 > 0 and pushing[s0 - 1]:
                s0 -= 1
            e0 = peak + 1
            while e0 < len(pushing) and pushing[e0]:
                e0 += 1
            new_spans.append((r0 + s0, r0 + e0) if e0 - s0 >= MIN_SEGMENT_SAMPLES else (a, b))
        spans = new_spans
    z, zd, f, tt, g, local = collect(spans, shift)
    depth = z - shift[g]  # m, from the onset where the force left its free-motion level (no fitted correction)
    d_whole = None
    if opt.depth_range is not None:
        # the damping of the whole contact (a narrow depth range holds too little velocity to fit it), >= 0
        d_whole = max(float(FIT.batch_fit(z, zd, f, opt.regularization)[1]), 0.0)
        lo_z, hi_z = opt.depth_range
        keep = (depth >= lo_z) & (depth <= hi_z)
        if keep.sum() < max(10, opt.min_samples // 5):
            raise FitError(
                f"--depth-range {lo_z * 1e3:g}..{hi_z * 1e3:g} mm holds {int(keep.sum())} contact samples; the observed "
                f"penetrations (from the force onset) are {float(depth.min()) * 1e3:.2f} .. {float(depth.max()) * 1e3:.2f} "
                "mm. Choose a range inside them")
        z, zd, f, tt, g, local, depth = (a[keep] for a in (z, zd, f, tt, g, local, depth))
        notes.append(f"fit restricted to penetrations {lo_z * 1e3:g} .. {hi_z * 1e3:g} mm (--depth-range): "
                     f"{int(keep.sum())} samples")
    theta = FIT.batch_fit(z, zd, f, opt.regularization)  # eq. 18
    rls = FIT.RecursiveLeastSquares(opt.regularization)
    trace = rls.update_many(z, zd, f)  # eqs. 20-22
    rls_diff = float(np.max(np.abs(trace[-1] - theta) / np.maximum(np.abs(theta), 1e-12)))
    if d_whole is not None:
        # k over the depth range with d held at the whole contact's: k = sum (f - d zd) z / sum z^2
        theta = np.array([float(np.dot(f - d_whole * zd, z) / (np.dot(z, z) + opt.regularization)), d_whole])
        notes.append(f"--depth-range: k fitted over the range with d held at the whole contact's {d_whole:.4g} N s/m")
    stats = FIT.fit_statistics(z, zd, f, theta, g, G)
    k, d = float(theta[0]), float(theta[1])
    if d < 0 and final:
        if stats.damping_ci95[1] < 0:
            raise FitError(
                f"the fit gives damping d = {d:.4g} N s/m < 0 (95 % interval {stats.damping_ci95[0]:.3g} .. "
                f"{stats.damping_ci95[1]:.3g}): the force lags the motion. Likely causes: a clock offset between the "
                "force and the kinematics (try --time log or --clock-offset), a filtered (delayed) force signal, "
                "or joint velocities that lead the positions"
            )
        warnings.append(f"damping estimate {d:.3g} N s/m is negative but not significantly so; fitted k alone with d = 0")
        k = float(np.dot(f, z) / (np.dot(z, z) + opt.regularization))
        d = 0.0
        theta = np.array([k, d])
        stats = FIT.fit_statistics(z, zd, f, theta, g, G)
    warnings += stats.warnings
    big = np.abs(shift) > 0.002
    if big.any():
        warnings.append(f"{int(big.sum())} contact onset(s) moved by more than 2 mm (largest {np.abs(shift).max() * 1e3:.2f} mm) "
                        "by the fit: the first contact samples may not follow the linear model")

    per = FIT.per_segment(z, zd, f, g, G, opt.regularization)
    segs = []
    for j, ((a, b), (m, kj, dj)) in enumerate(zip(spans, per)):
        sel = g == j
        if not sel.any():
            continue
        segs.append(FIT.SegmentFit(j, float(t_w[a]), m, kj, dj, float(z[sel].max()), float(f[sel].max()),
                                   float(shift[j])))
    observed = float(z.max())
    if opt.max_penetration is not None:
        zmax, given = float(opt.max_penetration), True
    else:
        zmax, given = observed, False
        warnings.append(f"max_penetration set to the largest observed penetration {observed * 1e3:.2f} mm; "
                        "give the allowed deformation with --max-penetration")
    for tm in timings:
        if tm.nonfinite_dropped:
            notes.append(f"{tm.topic}: dropped {tm.nonfinite_dropped} samples with NaN or infinite values")
        if tm.backwards:
            notes.append(f"{tm.topic}: time went backwards {tm.backwards} times; samples sorted by time")
        if tm.duplicates:
            notes.append(f"{tm.topic}: dropped {tm.duplicates} samples with repeated stamps")
        if tm.gaps:
            notes.append(f"{tm.topic}: {tm.gaps} gaps (largest {tm.largest_gap_s * 1e3:.1f} ms); no segment spans "
                         f"one longer than {CONTACT_GAP_S * 1e3:g} ms, no velocity is differentiated across one")
    # what a latency scan needs: the kinematics along n on the windows, and each fit sample's block
    blk_of = np.searchsorted(bounds, local, side="right") - 1
    starts = t_w[bounds[:-1]]
    ends = t_w[np.maximum(bounds[1:] - 1, 0)]
    t_s, zn_s, vn_s = _scan_kinematics(method, robot, native, t_w, pos, vel, n, windows, tv, opt.max_latency)
    scan = L.ScanData(t_w=t_s, zn_w=zn_s, vn_w=vn_s, block_start_s=starts[blk_of], block_end_s=ends[blk_of],
                      t=tt, f=f, group=g, n_groups=G, step_s=step_s)
    return IdentifyResult(
        stiffness=k, damping=d, max_penetration=zmax, max_penetration_given=given, observed_max_penetration=observed,
        stats=stats, rls_final=trace[-1], rls_batch_max_difference=rls_diff, segments=segs, method=method, normal=n,
        normal_source=normal_source, force_sign=sign, sign_source=sign_source, bias=bias, clock=clock,
        clock_reason=prep.clock_reason, clock_offset_s=offset_ns * 1e-9, timings=timings, topics=dict(topics),
        notes=notes, warnings=warnings, data=Dataset(tt, z, zd, f, g, depth), largest_force=float(np.max(f_all)),
        reading=reading, frame_choice=reading.label, scan=scan, noise_n=sigma_n, normal_angle_deg=normal_angle,
    )


def _scan_kinematics(method: str, robot, native: tuple[Stream, np.ndarray] | None, t_w: np.ndarray, pos: np.ndarray,
                     vel: np.ndarray, n: np.ndarray, windows: list[tuple[int, int]], tv: np.ndarray,
                     max_latency: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, position and velocity along ``n`` for the delay scan: at the kinematic stream's own rate
    (not interpolated onto a slower force stream) and smoothed by a zero-phase quadratic
    Savitzky-Golay filter, so that interpolating them at a fraction of a sample does not change
    their noise (which would ripple the residual with the sample period)."""
    if native is None:
        t_s, zn, vn = t_w, pos @ n, vel @ n
        splits = _pieces(windows, t_w)
    else:
        kin, tk = native
        pad = max_latency + WINDOW_MARGIN_S
        mask = np.zeros(len(tk), dtype=bool)
        for a, b in windows:
            mask |= (tk >= tv[a] - pad) & (tk <= tv[b - 1] + pad)
        rows = np.flatnonzero(mask)
        runs = np.flatnonzero(np.diff(rows) != 1) + 1
        win = [(int(r[0]), int(r[-1]) + 1) for r in np.split(rows, runs)] if len(rows) else []
        scratch: list[str] = []
        p, v, _ = _kinematics(method, robot, kin, rows, tk, "base", None, scratch, win or [(0, 0)])
        t_s, zn, vn = tk[rows], p @ n, v @ n
        splits = _pieces(win, t_s) if win else np.array([], dtype=int)
    return t_s, smooth_pieces(zn, splits), smooth_pieces(vn, splits)  # = savgol_filter(., 7, 2) per piece


def _contact_breaks(t: np.ndarray) -> np.ndarray:
    """Gaps that split a contact segment: over GAP_FACTOR x the median step and over CONTACT_GAP_S."""
    dt = np.diff(t)
    med = float(np.median(dt)) if len(dt) else 0.0
    return np.flatnonzero((dt > TB.GAP_FACTOR * med) & (dt > CONTACT_GAP_S)) + 1


def _resample_stream(stream: Stream, t_src: np.ndarray, t_dst: np.ndarray, max_step: float, t0: int) -> Stream:
    """``stream`` interpolated at ``t_dst`` (s since ``t0``): linearly, orientations by slerp."""
    kwargs = {}
    for name in stream.__dataclass_fields__:
        value = getattr(stream, name)
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == len(stream):
            if name in ("stamp_ns", "log_ns"):
                value = (np.round(t_dst * 1e9) + t0).astype(np.int64)
            elif name == "orientation":
                value = slerp_quaternions(t_src, value, t_dst, max_step)
            else:
                flat = TB.resample(t_src, value.reshape(len(value), -1), t_dst, max_step)
                value = flat.reshape((len(t_dst), *value.shape[1:]))
        kwargs[name] = value
    return type(stream)(**kwargs)


def slerp_quaternions(t_src: np.ndarray, quat: np.ndarray, t_dst: np.ndarray, max_step: float = np.inf) -> np.ndarray:
    """Unit quaternions (x, y, z, w) at ``t_dst``: each neighbour pair aligned to one hemisphere
    (``q`` and ``-q`` are the same rotation), then spherical linear interpolation; NaN outside
    ``t_src`` or across gaps longer than ``max_step``."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    aligned = q.copy()
    # hemisphere alignment: flip each quaternion whose dot product with its predecessor is negative
    flips = np.concatenate([[False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    sign = np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)
    aligned *= sign[:, None]
    idx = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    t_a, t_b = t_src[idx], t_src[idx + 1]
    span = t_b - t_a
    u = np.clip(np.where(span > 0, (t_dst - t_a) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    qa, qb = aligned[idx], aligned[idx + 1]
    cos = np.clip(np.einsum("ij,ij->i", qa, qb), -1.0, 1.0)
    omega = np.arccos(cos)
    so = np.sin(omega)
    small = so < 1e-9
    wa = np.where(small, 1.0 - u, np.sin((1.0 - u) * omega) / np.where(small, 1.0, so))
    wb = np.where(small, u, np.sin(u * omega) / np.where(small, 1.0, so))
    out = wa[:, None] * qa + wb[:, None] * qb
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    bad = (t_dst < t_src[0]) | (t_dst > t_src[-1]) | (span > max_step)
    out[bad] = np.nan
    return out


def _windows(rough: list[tuple[int, int]], margin: int, n: int, breaks: np.ndarray) -> list[tuple[int, int]]:
    """Rough segments grown by ``margin`` samples, merged where they overlap."""
    out: list[list[int]] = []
    for a, b in rough:
        a2, b2 = max(0, a - margin), min(n, b + margin)
        if out and a2 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b2)
        else:
            out.append([a2, b2])
    return [(a, b) for a, b in out]


def _pieces(windows: list[tuple[int, int]], t_rows: np.ndarray) -> np.ndarray:
    """Split points of the window samples: window ends and time gaps (no derivative across either)."""
    lengths = [b - a for a, b in windows]
    splits = set(np.cumsum(lengths)[:-1].tolist())
    window_ends = set(splits)
    splits |= set(TB.gap_breaks(t_rows).tolist())
    out: list[int] = []
    for s in sorted(x for x in splits if 0 < x < len(t_rows)):
        # a gap that would leave fewer than 3 samples on a side does not split (window ends always do)
        if s in window_ends or (s - (out[-1] if out else 0) >= 3 and len(t_rows) - s >= 3):
            out.append(s)
    return np.array(out, dtype=int)


def _kinematics(method: str, robot, kin: Stream, rows: np.ndarray, t: np.ndarray, frame_kind: str,
                pose: PoseStream | None, notes: list[str], windows: list[tuple[int, int]],
                memo: MotionMemo | None = None):
    """Positions, velocities (base frame) and sensor rotations at ``rows`` of ``kin``."""
    splits = _pieces(windows, t[rows])
    if method in ("joints", "torques"):
        from impact.identify.kinematics import tool_motion

        j: JointStream = kin  # type: ignore[assignment]
        rot_frame = None
        if frame_kind.startswith("frame:"):
            rot_frame = robot.model.getFrameId(frame_kind[6:])
        if memo is not None and memo.q is j.position:
            pos, vel, rot = memo.at(rows, rot_frame)
        else:
            pos, vel, rot = tool_motion(robot, j.position, j.velocity, rot_frame, rows=rows)
        if vel is None:
            notes.append(f"{j.topic} has no velocities: tool velocity from differentiated positions")
            vel = np.concatenate([_savgol_velocity(p, tt) for p, tt in
                                  zip(np.split(pos, splits), np.split(t[rows], splits))])
        return pos, vel, rot
    ps: PoseStream = kin  # type: ignore[assignment]
    pos = ps.position[rows]
    vel = np.concatenate([_savgol_velocity(p, tt) for p, tt in zip(np.split(pos, splits), np.split(t[rows], splits))])
    notes.append(f"tool velocity differentiated from the positions of {ps.topic}")
    rot = None
    if frame_kind == "pose":
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat(ps.orientation[rows]).as_matrix()  # type: ignore[index]
    return pos, vel, rot


def _final_warnings(res: IdentifyResult, opt: IdentifyOptions) -> None:
    """What the fit as a whole says: model mismatch against the sensor noise, segments that disagree
    in sign, a stiffness that changes with depth; and the upper-bounding material."""
    data, s = res.data, res.stats
    res.warnings = list(res.frame_warnings) + res.warnings
    res.depth = FIT.depth_trend(data.z if data.depth is None else data.depth, data.zd, data.f, data.group, s.segments)
    res.upper_bound = FIT.upper_bound(data.z, data.zd, data.f, res.stiffness, res.damping, res.noise_n)
    res.phases = FIT.phase_fits(data.z, data.zd, data.f, opt.regularization)
    if len(res.phases) == 2:
        load, unload = res.phases
        if abs(load.stiffness - unload.stiffness) > HYSTERESIS_SHARE * abs(res.stiffness):
            res.warnings.append(
                f"loading and unloading differ: k = {load.stiffness:.4g} N/m pressing in ({load.samples} samples), "
                f"{unload.stiffness:.4g} N/m letting go ({unload.samples} samples), fitted apart: the material "
                "dissipates more than a Kelvin-Voigt damper (hysteresis, as real tissue does)")
    # per-segment fits that disagree in sign with the whole
    ks = [(g.index, g.stiffness) for g in res.segments if g.samples >= 20 and np.isfinite(g.stiffness)]
    neg = [(j, kj) for j, kj in ks if kj <= 0]
    if neg and len(ks) >= 2:
        res.warnings.append(
            f"PER-SEGMENT FITS DISAGREE IN SIGN: {len(neg)} of {len(ks)} contact segments fitted alone give a "
            f"stiffness <= 0 ({', '.join(f'#{j}: {kj:.3g}' for j, kj in neg[:5])} N/m) while the whole fit gives "
            f"k = {res.stiffness:.4g} N/m. Do not use this material before finding why: the force may not come "
            "from this contact, its scale or sign may be wrong (check the units of the force), or the material "
            "does not follow f = k z + d zd")
    if res.noise_n > 0.5 * opt.threshold:
        res.warnings.append(
            f"the force noise in free motion ({res.noise_n:.3g} N) is above half the contact threshold "
            f"({opt.threshold:g} N): sensor noise alone may count as contact. Check the force's units (N) and "
            "scale, or raise --threshold")
    trend = res.depth
    if trend is not None and trend.significant and abs(trend.k_deep - trend.k_shallow) > 0.2 * abs(res.stiffness):
        way = "grows" if trend.k_deep > trend.k_shallow else "falls"
        res.warnings.append(
            f"the stiffness {way} with depth: tangent k = {trend.k_shallow:.4g} N/m at {trend.z_shallow * 1e3:.2f} mm, "
            f"{trend.k_deep:.4g} N/m at {trend.z_deep * 1e3:.2f} mm (quadratic fit, t = {trend.t_statistic:.1f}); "
            "a linear Kelvin-Voigt material is only an average over the observed depths. To plan safely, fit "
            "the depths the robot will reach with --depth-range LO,HI, or write the upper-bounding material with "
            "--upper-bound")
    if res.noise_n > 0 and s.rmse > RESIDUAL_NOISE_RATIO * res.noise_n:
        tried = []
        if res.latency is not None:
            tried.append(f"a force delay scan over +-{res.latency.max_latency_s * 1e3:g} ms (best "
                         f"{res.latency.latency_s * 1e3:.2f} ms, RMSE {res.latency.rmse_best:.3g} N there)")
        elif opt.clock_offset is not None:
            tried.append(f"the given clock offset {opt.clock_offset * 1e3:.3f} ms")
        if res.frame_choice:
            tried.append(f"the wrench frame ({res.frame_choice})")
        tried.append("per-segment onset corrections")
        res.warnings.append(
            f"the Kelvin-Voigt model explains {100 * s.r2:.1f} % of the force variance, but its residual (RMSE "
            f"{s.rmse:.3g} N) is {s.rmse / res.noise_n:.1f} times the sensor noise measured in free motion "
            f"({res.noise_n:.3g} N): the model mismatch is real, not noise. Tried: {'; '.join(tried)}. Remaining "
            "causes: a nonlinear or viscoelastic material (creep, relaxation: real tissue), a filtered force, "
            "friction, or a wrong normal")
