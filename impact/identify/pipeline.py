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
from impact.identify import timebase as TB
from impact.identify.streams import JointStream, LogData, PoseStream, Stream, WrenchStream

BASE_FRAME_NAMES = {"", "world", "base", "base_link", "map", "odom", "O (base)"}
MERGE_S = 0.005  # contact runs closer than this are one segment (s)
WINDOW_MARGIN_S = 0.03  # kinematics are computed this far around each contact (s)
MIN_SEGMENT_SAMPLES = 5
SMOOTH_SAMPLES = 5  # moving average used to detect contacts (not in the fit)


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
    clock_offset: float | None = None  # s, force stamps minus kinematic stamps; None: from the log times


@dataclass
class Dataset:
    """The contact samples the fit uses (for statistics and the plot)."""

    t: np.ndarray  # s since the first kinematic sample
    z: np.ndarray  # m (onset-corrected)
    zd: np.ndarray  # m/s
    f: np.ndarray  # N
    group: np.ndarray  # segment index of each sample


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
    if len(t) < 5:
        return np.gradient(p, t, axis=0)
    dt = np.diff(t)
    if np.ptp(dt) < 0.05 * np.median(dt):
        from scipy.signal import savgol_filter

        return savgol_filter(p, 5, 2, deriv=1, delta=float(np.median(dt)), axis=0)
    return np.gradient(p, t, axis=0)


def identify_log(log: LogData, robot_factory: Callable[[], object] | None, opt: IdentifyOptions = IdentifyOptions()
                 ) -> IdentifyResult:
    """Identify ``k`` and ``d`` from one data set. FitError/LogError say precisely why not."""
    notes = list(log.notes)
    warnings: list[str] = []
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

    # -- time base -------------------------------------------------------
    separate = force_stream is not kin and force_stream.topic != kin.topic
    clock, clock_reason = TB.choose_clock([kin, force_stream] if separate else [kin], opt.time)
    kin_fields = ["position"] + (["velocity"] if uses_joints and kin.velocity is not None else [])  # type: ignore[attr-defined]
    if method == "torques":
        kin_fields.append("external_torque")
    kin, kin_timing = TB.clean(kin, clock, kin_fields, opt.max_bad_fraction)
    timings = [kin_timing]
    offset_ns = 0
    if separate:
        force_stream, f_timing = TB.clean(force_stream, clock, ["force"], opt.max_bad_fraction)
        timings.append(f_timing)
        if opt.clock_offset is not None:
            offset_ns = int(round(opt.clock_offset * 1e9))
            notes.append(f"clock offset {opt.clock_offset * 1e3:.3f} ms of the force stream removed (given)")
        elif clock == "header" and opt.time == "auto":
            off = TB.clock_offset_ns(kin, force_stream)
            if abs(off) > TB.ALIGN_TOLERANCE_S * 1e9:
                offset_ns = off
                notes.append(
                    f"the header clock of {force_stream.topic} runs {off * 1e-6:.3f} ms ahead of {kin.topic}'s "
                    "(judged from the log times); removed"
                )
        f_timing.offset_removed_s = offset_ns * 1e-9
    t_ns = TB.times_of(kin, clock)
    t0 = int(t_ns[0])

    # -- one time base: the slower of the two streams ---------------------
    if method == "torques":
        from impact.identify.kinematics import force_from_torques

        t = (t_ns - t0) * 1e-9
        F = force_from_torques(robot, kin.position, kin.external_torque)  # type: ignore[arg-type, attr-defined]
        frame_kind = "base"
        base_note = f"time base: {kin.topic} ({clock} clock)"
    else:
        w: WrenchStream = force_stream  # type: ignore[assignment]
        tk = (t_ns - t0) * 1e-9
        tf = (TB.times_of(w, clock) - t0 - offset_ns) * 1e-9
        med_f = float(np.median(np.diff(tf))) if len(tf) > 1 else 0.0
        med_k = float(np.median(np.diff(tk)))
        frame_kind = _wrench_frame_kind(w, method, robot, log.pose, notes)
        if separate and med_f > 1.2 * med_k:
            # The force is the slower stream: interpolate the smooth kinematics onto its stamps
            # (interpolating a force that jumps at impacts would smear the jumps).
            inside = (tf >= tk[0]) & (tf <= tk[-1])
            t = tf[inside]
            kin = _resample_stream(kin, tk, t, TB.GAP_FACTOR * med_k, t0)
            F = w.force[inside]
            base_note = f"time base: {w.topic} at {1 / med_f:.0f} Hz; {kin.topic} interpolated onto it ({clock} clock)"
        else:
            t = tk
            F = TB.resample(tf, w.force, t, max_step=TB.GAP_FACTOR * med_f) if separate else w.force
            base_note = f"time base: {kin.topic} at {1 / med_k:.0f} Hz" + (
                f"; {w.topic} interpolated onto it" if separate else "") + f" ({clock} clock)"
        if len(t) < 2 or not np.isfinite(F).all(axis=1).any():
            raise LogError(
                f"the force stream {w.topic} ({tf[0]:.3f} .. {tf[-1]:.3f} s) and the kinematic stream {kin.topic} "
                f"({tk[0]:.3f} .. {tk[-1]:.3f} s, {clock} clock) do not overlap in time; try --time log"
            )
    notes.append(base_note)
    valid = np.isfinite(F).all(axis=1)
    if valid.sum() < 2:
        raise LogError(f"the force and kinematic streams do not overlap in time ({clock} clock)")
    idx_valid = np.flatnonzero(valid)
    if len(idx_valid) == len(t):
        Fv, tv = F, t  # no copies when every sample has a force
    else:
        Fv, tv = F[idx_valid], t[idx_valid]

    # -- bias and rough contact (frame-free: |F - b|) --------------------
    if opt.force_bias is not None:
        bias = C.Bias(np.asarray(opt.force_bias, float), np.zeros(3), 0, True)
        free0 = np.linalg.norm(Fv - bias.force, axis=1) < 0.5 * opt.threshold
        if free0.sum() > 10:
            bias.noise_std = Fv[free0].std(axis=0)
    else:
        bias = C.estimate_bias(Fv, opt.threshold)
    Fc = Fv - bias.force
    del F
    mag = np.linalg.norm(Fc, axis=1)
    dt_med = float(np.median(np.diff(tv)))
    breaks = TB.gap_breaks(tv)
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
    pos, vel, rot = _kinematics(method, robot, kin, idx_valid[W], t, frame_kind, log.pose, notes, windows)
    Fw = Fc[W]
    if rot is not None:
        Fw = np.einsum("nij,nj->ni", rot, Fw)
    # map rough segments to window-local indices
    where = np.full(len(tv), -1)
    where[W] = np.arange(len(W))

    # -- normal and sign -------------------------------------------------
    rough_local = [(where[a], where[b - 1] + 1) for a, b in rough]
    in_contact = np.concatenate([np.arange(a, b) for a, b in rough_local])
    disp = np.concatenate([pos[a:b] - pos[a] for a, b in rough_local])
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
            angle = float(np.degrees(np.arccos(np.clip(abs(n @ n_motion), -1.0, 1.0))))
            normal_source = (f"estimated from the contact force direction, oriented by the motion into the material "
                             f"(the motion's principal axis is {angle:.1f} deg away)")
            if angle > 15:
                warnings.append(f"the tool moved {angle:.0f} deg away from the force direction during contact "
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
    local_breaks = np.union1d(local_breaks, TB.gap_breaks(t_w)) if len(t_w) > 2 else local_breaks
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
    # each segment may move within its region: up to its neighbours in the same window
    regions = []
    for j, (a, b, blk, _) in enumerate(seg_info):
        r0 = seg_info[j - 1][1] if j > 0 and seg_info[j - 1][2] == blk else int(bounds[blk])
        r1 = seg_info[j + 1][0] if j + 1 < len(seg_info) and seg_info[j + 1][2] == blk else int(bounds[blk + 1])
        regions.append((r0, r1))

    def collect(spans: list[tuple[int, int]], shift: np.ndarray):
        parts = [((pos[a:b] - seg_info[j][3]) @ n + shift[j], vel[a:b] @ n, f_all[a:b], t_w[a:b], np.full(b - a, j))
                 for j, (a, b) in enumerate(spans)]
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(5))

    spans = [(a, b) for a, b, _, _ in seg_info]
    G = len(seg_info)
    shift = np.zeros(G)

    # -- fit -------------------------------------------------------------
    for rnd in range(3):
        z, zd, f, tt, g = collect(spans, shift)
        theta0, c = FIT.onset_corrections(z, zd, f, g, G)
        if not theta0[0] > 0:
            raise FitError(
                f"the fit gives stiffness k = {theta0[0]:.4g} N/m <= 0: the force does not grow with the penetration. "
                "Likely causes: a wrong contact normal (--normal points into the material), a wrong force sign "
                "(--force-sign), or force and motion from different contacts"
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
    z, zd, f, tt, g = collect(spans, shift)
    theta = FIT.batch_fit(z, zd, f, opt.regularization)  # eq. 18
    rls = FIT.RecursiveLeastSquares(opt.regularization)
    trace = rls.update_many(z, zd, f)  # eqs. 20-22
    rls_diff = float(np.max(np.abs(trace[-1] - theta) / np.maximum(np.abs(theta), 1e-12)))
    stats = FIT.fit_statistics(z, zd, f, theta, g, G)
    k, d = float(theta[0]), float(theta[1])
    if d < 0:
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
            notes.append(f"{tm.topic}: {tm.gaps} gaps (largest {tm.largest_gap_s * 1e3:.1f} ms); no segment spans one")
    return IdentifyResult(
        stiffness=k, damping=d, max_penetration=zmax, max_penetration_given=given, observed_max_penetration=observed,
        stats=stats, rls_final=trace[-1], rls_batch_max_difference=rls_diff, segments=segs, method=method, normal=n,
        normal_source=normal_source, force_sign=sign, sign_source=sign_source, bias=bias, clock=clock,
        clock_reason=clock_reason, clock_offset_s=offset_ns * 1e-9, timings=timings, topics=dict(log.topics),
        notes=notes, warnings=warnings, data=Dataset(tt, z, zd, f, g), largest_force=float(np.max(f_all)),
    )


def _resample_stream(stream: Stream, t_src: np.ndarray, t_dst: np.ndarray, max_step: float, t0: int) -> Stream:
    """``stream`` linearly interpolated at ``t_dst`` (s since ``t0``); quaternions renormalised."""
    kwargs = {}
    for name in stream.__dataclass_fields__:
        value = getattr(stream, name)
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == len(stream):
            if name in ("stamp_ns", "log_ns"):
                value = (np.round(t_dst * 1e9) + t0).astype(np.int64)
            else:
                flat = TB.resample(t_src, value.reshape(len(value), -1), t_dst, max_step)
                value = flat.reshape((len(t_dst), *value.shape[1:]))
                if name == "orientation":
                    value = value / np.linalg.norm(value, axis=1, keepdims=True)
        kwargs[name] = value
    return type(stream)(**kwargs)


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


def _wrench_frame_kind(w: WrenchStream, method: str, robot, pose: PoseStream | None, notes: list[str]) -> str:
    """'base', 'pose' (rotate by the tool pose) or a model frame name to rotate by."""
    if w.in_base_frame:
        return "base"
    fid = w.frame_id
    if method == "joints" and robot is not None and fid and robot.model.existFrame(fid):
        frame = robot.model.frames[robot.model.getFrameId(fid)]
        if frame.parentJoint == 0 and np.allclose(frame.placement.rotation, np.eye(3)):
            notes.append(f"force in frame {fid}, the robot's base frame")
            return "base"
        notes.append(f"force in frame {fid}, rotated to the base frame with the robot model")
        return f"frame:{fid}"
    if method == "pose" and pose is not None:
        if fid == pose.frame_id or fid in BASE_FRAME_NAMES:
            notes.append(f"force in frame {fid or '(none)'}, the frame of the pose: the base frame")
            return "base"
        notes.append(f"force in frame {fid}, taken as the tool frame of {pose.topic} (rotated by its orientation)")
        return "pose"
    notes.append(f"force frame {fid or '(none)'} is unknown to the model; taken as the base frame")
    return "base"


def _kinematics(method: str, robot, kin: Stream, rows: np.ndarray, t: np.ndarray, frame_kind: str,
                pose: PoseStream | None, notes: list[str], windows: list[tuple[int, int]]):
    """Positions, velocities (base frame) and sensor rotations at ``rows`` of ``kin``."""
    lengths = [b - a for a, b in windows]
    splits = np.cumsum(lengths)[:-1]
    if method in ("joints", "torques"):
        from impact.identify.kinematics import tool_motion

        j: JointStream = kin  # type: ignore[assignment]
        rot_frame = None
        if frame_kind.startswith("frame:"):
            rot_frame = robot.model.getFrameId(frame_kind[6:])
        pos, vel, rot = tool_motion(robot, j.position, j.velocity, rot_frame, rows=rows)
        if vel is None:
            notes.append(f"{j.topic} has no velocities: tool velocity from differentiated positions")
            vel = np.concatenate([_savgol_velocity(p, tt) for p, tt in
                                  zip(np.split(pos, splits), np.split(t[rows], splits))])
        return pos, vel, rot
    ps: PoseStream = kin  # type: ignore[assignment]
    pos = ps.position[rows]
    vel = np.concatenate([_savgol_velocity(p, tt) for p, tt in zip(np.split(pos, splits), np.split(t[rows], splits))])
    rot = None
    if frame_kind == "pose":
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat(ps.orientation[rows]).as_matrix()  # type: ignore[index]
    return pos, vel, rot
