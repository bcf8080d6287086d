"""Align streams: a log's streams cleaned, put on one clock and one time base (docs/identify.md,
"Time base").

:func:`prepare_streams` runs once per identification (method, clock, cleaning, the clock offset
the stamps reveal); :func:`align_streams` runs once per fit, with the force stream's stamps moved
by the offset being tried, and interpolates the other stream onto the slower one.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from impact.errors import LogError
from impact.identify.force_rows import ForceRows, ResampledForce
from impact.identify.kinematics import force_from_torques
from impact.identify.kinds import Clock, Method, OffsetSource, TimeChoice
from impact.identify.methods import check_units, choose_method, map_joints
from impact.identify.options import IdentifyOptions
from impact.identify.streams import LogData, PoseStream, Stream, WrenchStream
from impact.identify.timebase import (ALIGN_TOLERANCE_S, GAP_FACTOR, StreamTiming, choose_clock, clean,
                                      clock_offset_ns, resample, times_of)
from impact.robot import RobotModel


@dataclass(frozen=True)
class PreparedStreams:
    """A log's streams cleaned and on one clock, before any frame or delay is chosen."""

    method: Method
    robot: RobotModel | None  # the model, for the methods that use the joints
    kin: Stream
    force_stream: Stream
    separate: bool  # force and kinematics are different streams (each with its own clock)
    clock: Clock
    clock_reason: str
    timings: tuple[StreamTiming, ...]
    offset_ns: int  # from --clock-offset or the stamps
    offset_source: OffsetSource
    notes: tuple[str, ...]
    pose: PoseStream | None


def _load_robot(log: LogData, robot_factory: Callable[[], RobotModel] | None
                ) -> tuple[RobotModel | None, tuple[str, ...] | None]:
    if robot_factory is None or log.joints is None:
        return None, None
    robot = robot_factory()
    return robot, tuple(robot.joint_names)


def _clock_offset(kin: Stream, force_stream: Stream, clock: Clock, opt: IdentifyOptions,
                  notes: list[str]) -> tuple[int, OffsetSource]:
    """The force stream's clock offset (ns) to remove, and where it comes from."""
    if opt.clock_offset is not None:
        notes.append(f"clock offset {opt.clock_offset * 1e3:.3f} ms of the force stream removed (given)")
        return int(round(opt.clock_offset * 1e9)), OffsetSource.GIVEN
    if clock is Clock.HEADER and opt.time is TimeChoice.AUTO:
        off = clock_offset_ns(kin, force_stream)
        if abs(off) > ALIGN_TOLERANCE_S * 1e9:
            notes.append(
                f"the header clock of {force_stream.topic} runs {off * 1e-6:.3f} ms ahead of {kin.topic}'s "
                "(judged from the log times); removed"
            )
            return off, OffsetSource.STAMPS
    return 0, OffsetSource.NONE


def prepare_streams(log: LogData, robot_factory: Callable[[], RobotModel] | None,
                    opt: IdentifyOptions) -> PreparedStreams:
    """Choose the method and the clock; drop bad samples; find the clock offset the stamps reveal."""
    notes = list(log.notes)
    robot, model_names = _load_robot(log, robot_factory)
    method, why = choose_method(log, opt.method, opt.joint_map, model_names)
    notes += why
    kin: Stream = log.joints if method.uses_joints else log.pose  # type: ignore[assignment]  # choose_method checked it
    if method.uses_joints:
        assert robot is not None and model_names is not None
        kin = map_joints(log.joints, opt.joint_map, model_names)  # type: ignore[arg-type]  # checked above
    check_units(kin)
    force_stream: Stream = kin if method is Method.TORQUES else log.wrench  # type: ignore[assignment]  # checked
    separate = force_stream is not kin and force_stream.topic != kin.topic
    clock, clock_reason = choose_clock([kin, force_stream] if separate else [kin], opt.time)
    kin_fields = ["position"] + (["velocity"] if method.uses_joints and kin.velocity is not None else [])  # type: ignore[attr-defined]  # a JointStream
    if method is Method.TORQUES:
        kin_fields.append("external_torque")
    kin, kin_timing = clean(kin, clock, kin_fields, opt.max_bad_fraction)
    timings = [kin_timing]
    offset_ns, source = 0, OffsetSource.NONE
    if separate:
        force_stream, f_timing = clean(force_stream, clock, ["force"], opt.max_bad_fraction)
        timings.append(f_timing)
        offset_ns, source = _clock_offset(kin, force_stream, clock, opt, notes)
    pose = kin if method is Method.POSE else log.pose
    return PreparedStreams(method, robot, kin, force_stream, separate, clock, clock_reason, tuple(timings),
                           offset_ns, source, tuple(notes), pose)  # type: ignore[arg-type]  # pose: a PoseStream


@dataclass(frozen=True)
class AlignedStreams:
    """Kinematics and force on one time base (s since the first kinematic sample)."""

    kin: Stream  # on the time base (interpolated onto a slower force stream)
    native: tuple[Stream, np.ndarray] | None  # the kinematics at their own rate and times, when interpolated
    t: np.ndarray  # s, the time base
    step_s: float  # median step of the time base
    note: str  # which stream sets the time base
    timings: list[StreamTiming]
    valid_rows: np.ndarray  # rows of the time base with a finite force (empty when ``valid_from`` says them)
    force: ForceRows  # (N, 3) N, the force at them (sensor frame; a ResampledForce is made when read)
    t_valid: np.ndarray  # s, their times
    valid_from: int | None = None  # the valid rows are one run from this row (then valid_rows is not kept)
    base_ns: np.ndarray | None = None  # the stamps the time base is made of (t = seconds_since(base_ns, t0)), if so
    t0: int = 0  # ns, the time base's zero

    def rows_of(self, valid: np.ndarray) -> np.ndarray:
        """The rows of the time base of the valid samples ``valid`` (= ``valid_rows[valid]``)."""
        if self.valid_from == 0:
            return valid  # the same values as valid + 0, without a copy
        return valid + self.valid_from if self.valid_from is not None else self.valid_rows[valid]

    def window_times(self, windows: list[tuple[int, int]]) -> np.ndarray:
        """``concatenate([t_valid[lo:hi] for lo, hi in windows])``; once ``t_valid`` has let go, made again from
        the stamps (``seconds_since(base_ns, t0)`` at the windows' rows: each time its own, the same bits)."""
        if len(self.t_valid) or self.base_ns is None or not windows:
            return np.concatenate([self.t_valid[lo:hi] for lo, hi in windows]) if windows else np.empty(0)
        out = np.empty(sum(hi - lo for lo, hi in windows))
        at = 0
        for lo, hi in windows:
            if self.valid_from is not None:
                ns = self.base_ns[lo + self.valid_from:hi + self.valid_from]
            else:
                ns = self.base_ns[self.valid_rows[lo:hi]]
            out[at:at + hi - lo] = (ns - self.t0) * 1e-9
            at += hi - lo
        return out


# kinematics, native kinematics, time base, force, note, median step, rows with a finite force
_TimeBase = tuple[Stream, "tuple[Stream, np.ndarray] | None", np.ndarray, "ForceRows", str, float, np.ndarray]


def _torque_base(prep: PreparedStreams, t_ns: np.ndarray, t0: int) -> _TimeBase:
    """Method torques: the joint stream is the time base, the force F = pinv(J_p^T) tau_ext."""
    kin = prep.kin
    assert prep.robot is not None
    t = (t_ns - t0) * 1e-9
    force = force_from_torques(prep.robot, kin.position, kin.external_torque)  # type: ignore[attr-defined]  # a JointStream
    return (kin, None, t, force, f"time base: {kin.topic} ({prep.clock} clock)", float(np.median(np.diff(t))),
            np.isfinite(force).all(axis=1))


def seconds_steps(t_ns: np.ndarray, t0: int, offset_ns: int = 0, block: int = 1 << 16) -> np.ndarray:
    """``np.diff(seconds_since(t_ns, t0, offset_ns))``, one block of times at a time (each time and each step
    its own: the same bits, without the times as a whole array)."""
    out = np.empty(max(len(t_ns) - 1, 0))
    for i in range(0, len(t_ns) - 1, block):
        out[i:i + block] = np.diff((t_ns[i:i + block + 1] - t0 - offset_ns) * 1e-9)
    return out


def _wrench_base(prep: PreparedStreams, t_ns: np.ndarray, t0: int, offset_ns: int) -> _TimeBase:
    """A wrench stream: the slower of the two streams is the time base, the other interpolated onto it
    (a force interpolated onto the kinematics' times is a :class:`ResampledForce`, made block by block)."""
    kin, clock, separate = prep.kin, prep.clock, prep.separate
    w: WrenchStream = prep.force_stream  # type: ignore[assignment]  # not the torque method
    tk = seconds_since(t_ns, t0)  # = (t_ns - t0) * 1e-9
    f_ns = times_of(w, clock)
    # the steps' medians computed in the steps' own array (a median is an order statistic: the same value)
    med_f = float(np.median(seconds_steps(f_ns, t0, offset_ns), overwrite_input=True)) if len(f_ns) > 1 else 0.0
    med_k = float(np.median(np.diff(tk), overwrite_input=True))
    native: tuple[Stream, np.ndarray] | None = None
    force: ForceRows
    if separate and med_f > 1.2 * med_k:
        # The force is the slower stream: interpolate the smooth kinematics onto its stamps
        # (interpolating a force that jumps at impacts would smear the jumps).
        tf = seconds_since(f_ns, t0, offset_ns)  # = (stamps - t0 - offset_ns) * 1e-9
        inside = (tf >= tk[0]) & (tf <= tk[-1])
        t = tf[inside]
        del tf
        native = (kin, tk)  # the scan of the delay interpolates the kinematics at their own rate
        kin = resample_stream(kin, tk, t, GAP_FACTOR * med_k, t0)
        force = w.force[inside]
        note = f"time base: {w.topic} at {1 / med_f:.0f} Hz; {kin.topic} interpolated onto it ({clock} clock)"
        step_s = med_f
    else:
        t = tk
        # = resample(tf, w.force, t, max_step=GAP_FACTOR * med_f), made when read
        force = ResampledForce(t_ns, f_ns, t0, offset_ns, w.force, GAP_FACTOR * med_f) if separate else w.force
        note = f"time base: {kin.topic} at {1 / med_k:.0f} Hz" + (
            f"; {w.topic} interpolated onto it" if separate else "") + f" ({clock} clock)"
        step_s = med_k
    valid = finite_rows(force)
    if len(t) < 2 or not valid.any():
        tf0, tf1 = (float(x) for x in seconds_since(f_ns[[0, -1]], t0, offset_ns))
        raise LogError(
            f"the force stream {w.topic} ({tf0:.3f} .. {tf1:.3f} s) and the kinematic stream {kin.topic} "
            f"({tk[0]:.3f} .. {tk[-1]:.3f} s, {clock} clock) do not overlap in time; try --time log"
        )
    return kin, native, t, force, note, step_s, valid


def finite_rows(force: ForceRows) -> np.ndarray:
    """``np.isfinite(force).all(axis=1)`` (of a :class:`ResampledForce`, one block at a time)."""
    return force.finite_rows() if isinstance(force, ResampledForce) else np.asarray(np.isfinite(force).all(axis=1))


def seconds_since(t_ns: np.ndarray, t0: int, offset_ns: int = 0, block: int = 1 << 16) -> np.ndarray:
    """``(t_ns - t0 - offset_ns) * 1e-9`` one block of rows at a time (every element is its own: the same
    bits, without the integer temporaries as long as the stream; ``seconds_since_plain``)."""
    out = np.empty(len(t_ns))
    for i in range(0, len(t_ns), block):
        out[i:i + block] = (t_ns[i:i + block] - t0 - offset_ns) * 1e-9
    return out


def seconds_since_plain(t_ns: np.ndarray, t0: int, offset_ns: int = 0) -> np.ndarray:
    """:func:`seconds_since` as one expression (the reference, for the tests)."""
    return np.asarray((t_ns - t0 - offset_ns) * 1e-9)


def align_streams(prep: PreparedStreams, offset_ns: int) -> AlignedStreams:
    """One time base, the slower of the two streams, with the force's stamps moved by ``offset_ns``."""
    timings = [StreamTiming(**tm.as_dict()) for tm in prep.timings]
    for tm in timings[1:]:
        tm.offset_removed_s = offset_ns * 1e-9
    t_ns = times_of(prep.kin, prep.clock)
    t0 = int(t_ns[0])
    if prep.method is Method.TORQUES:
        kin, native, t, force, note, step_s, valid = _torque_base(prep, t_ns, t0)
    else:
        kin, native, t, force, note, step_s, valid = _wrench_base(prep, t_ns, t0, offset_ns)
    if valid.sum() < 2:
        raise LogError(f"the force and kinematic streams do not overlap in time ({prep.clock} clock)")
    first, count = int(np.argmax(valid)), int(np.count_nonzero(valid))
    base = None if native is not None else t_ns  # t = seconds_since(t_ns, t0) unless the force's times are the base
    if count == len(t):
        # no copies when every sample has a force, nor the rows' indices (they are 0 .. N - 1)
        return AlignedStreams(kin, native, t, step_s, note, timings, np.empty(0, dtype=np.intp), force, t, 0, base, t0)
    if bool(np.asarray(valid)[first:first + count].all()):
        # one run of valid samples (the force missing only at the ends): views of it, not copies
        run = slice(first, first + count)
        at_run = force.run(first, count) if isinstance(force, ResampledForce) else force[run]
        return AlignedStreams(kin, native, t, step_s, note, timings, np.empty(0, dtype=np.intp), at_run, t[run], first,
                              base, t0)
    idx_valid = np.flatnonzero(valid)
    at_valid = force.rows(idx_valid) if isinstance(force, ResampledForce) else force[idx_valid]
    return AlignedStreams(kin, native, t, step_s, note, timings, idx_valid, at_valid, t[idx_valid], None, base, t0)


def resample_stream(stream: Stream, t_src: np.ndarray, t_dst: np.ndarray, max_step: float, t0: int) -> Stream:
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
                flat = resample(t_src, value.reshape(len(value), -1), t_dst, max_step)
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
    return np.asarray(out)
