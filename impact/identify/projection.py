"""Project on the normal: the tool's motion on the contact windows, the wrench turned into the
base frame, the contact normal ``n`` and the force's sign, and the normal force ``f = s n.F``
(docs/identify.md, "Contacts")."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from impact.identify.align import AlignedStreams, PreparedStreams
from impact.identify.blocked import masked_mean
from impact.identify.contact import detect_sign, estimate_normal, normal_from_mean_force
from impact.identify.contacts import Contacts
from impact.identify.force_rows import Rows
from impact.identify.frames import Reading
from impact.identify.kinds import ForceSign, FrameKind, NormalFrom
from impact.identify.messages import Diagnostics
from impact.identify.methods import JointKinematics, Kinematics, kinematics_for
from impact.identify.options import IdentifyOptions


@dataclass(frozen=True)
class Projection:
    """The window samples along the contact normal."""

    zn: np.ndarray  # (W,) m, tool position along n (base frame: n . p)
    vn: np.ndarray  # (W,) m/s, tool velocity along n
    normal: np.ndarray  # (3,) unit, into the material
    normal_source: str
    normal_angle_deg: float  # between the force direction and the motion's principal axis (NaN: not compared)
    sign: int  # +1: the log holds the force on the material, -1: on the robot
    sign_source: str
    f: np.ndarray  # (W,) N, normal force on the material


def _normal(magnitude: np.ndarray, mean: np.ndarray, displacements: Callable[[], np.ndarray],
            opt: IdentifyOptions, report: Diagnostics) -> tuple[np.ndarray, str, float]:
    """The contact normal, where it comes from, and its angle to the motion (deg); ``magnitude`` the contact
    runs' force norms, ``mean`` the contact force's mean, ``displacements`` the tool's from each run's start
    (:func:`_displacements`; called only when the normal is estimated)."""
    if opt.normal is not None:
        n = np.asarray(opt.normal, float)
        return n / np.linalg.norm(n), "given (--normal)", float("nan")
    disp = displacements()
    n_motion, share = estimate_normal(disp, magnitude)
    if opt.normal_from is NormalFrom.MOTION:
        return n_motion, f"estimated from the motion during contact ({100 * share:.1f} % of it along n)", float("nan")
    n = normal_from_mean_force(mean, magnitude, disp)
    angle = float(np.degrees(np.arccos(np.clip(abs(n @ n_motion), -1.0, 1.0))))
    source = (f"estimated from the contact force direction, oriented by the motion into the material "
              f"(the motion's principal axis is {angle:.1f} deg away)")
    if angle > 15:
        report.warn(f"the tool moved {angle:.0f} deg away from the force direction during contact "
                    "(sliding or a compliant controller); check the normal or give --normal")
    return n, source, angle


def _sign(fn_contact: np.ndarray, opt: IdentifyOptions, report: Diagnostics) -> tuple[int, str]:
    """Whether the logged force is the force on the material (+1) or on the robot (-1), and why."""
    if opt.force_sign is ForceSign.AUTO:
        sign = detect_sign(fn_contact)
        return sign, ("detected: the logged force is the force on the material (f = n.F)" if sign > 0 else
                      "detected: the logged force is the force on the robot (f = -n.F)")
    sign = 1 if opt.force_sign is ForceSign.ON_MATERIAL else -1
    if np.sum(sign * fn_contact) < 0:
        report.warn("with the given --force-sign the contact force is mostly negative; the sign is likely wrong")
    return sign, f"given (--force-sign {opt.force_sign})"


def _displacements(pos: np.ndarray, spans: list[tuple[int, int]]) -> np.ndarray:
    """``np.concatenate([pos[a:b] - pos[a] for a, b in spans])``, each span written into its place."""
    out = np.empty((sum(b - a for a, b in spans), 3))
    at = 0
    for a, b in spans:
        np.subtract(pos[a:b], pos[a], out=out[at:at + b - a])
        at += b - a
    return out


def _displacements_at(kinematics: JointKinematics, rows: np.ndarray, spans: list[tuple[int, int]]) -> np.ndarray:
    """:func:`_displacements` of the tool positions at ``rows``, computed for the samples of ``spans`` only
    and turned into displacements in place (each sample's position its own: the same values)."""
    out = kinematics.positions(np.concatenate([rows[a:b] for a, b in spans]))
    at = 0
    for a, b in spans:
        run = out[at:at + b - a]
        np.subtract(run, run[0].copy(), out=run)
        at += b - a
    return out


def along(force: Rows, n: np.ndarray, block: int = 1 << 14) -> np.ndarray:
    """``force @ n`` one block of rows at a time (each row's product its own: the same values as the whole
    array's, tests/test_identify_lean.py), the force's blocks made as they are read."""
    out = np.empty(len(force))
    for i in range(0, len(force), block):
        out[i:i + block] = force[i:min(i + block, len(force))] @ n
    return out


def _lean(kinematics: Kinematics, reading: Reading) -> JointKinematics | None:
    """The joint kinematics when the window motion can go by blocks, straight onto n: logged velocities,
    the wrench not turned by a model frame (else None: the whole (W, 3) motion is made first)."""
    if (isinstance(kinematics, JointKinematics) and kinematics.joints.velocity is not None
            and (reading is None or reading.kind is not FrameKind.MODEL_FRAME)):
        return kinematics
    return None


def project_on_normal(prep: PreparedStreams, aligned: AlignedStreams, contacts: Contacts, t_w: np.ndarray,
                      reading: Reading, opt: IdentifyOptions, report: Diagnostics, lean: bool = True) -> Projection:
    """Kinematics on the windows (``t_w``: their samples' times, s), the wrench read in ``reading``, normal
    and sign, normal force. ``lean``
    (the default): with joint velocities and no model frame to turn the wrench, the tool's motion is
    computed by blocks straight onto n, and positions in full only for the contact runs' displacements;
    else (the reference) the whole (W, 3) motion first. Either way the same values."""
    rows = aligned.rows_of(contacts.window_rows())
    kinematics = kinematics_for(prep.method, prep.robot, aligned.kin)
    rough_local = contacts.rough_local
    joints = _lean(kinematics, reading) if lean else None
    force: Rows = contacts.window_force  # made as it is read (lean), else whole
    if joints is not None:
        def disp() -> np.ndarray:
            return _displacements_at(joints, rows, rough_local)
    else:
        force = contacts.window_force.whole()
        motion = kinematics.motion(rows, t_w, contacts.windows, report.notes, reading)
        pos, vel, rot = motion.position, motion.velocity, motion.rotation
        del motion  # its (W, 3) arrays go once they are projected on n
        if rot is not None:
            force = np.einsum("nij,nj->ni", rot, force)
            del rot

        def disp() -> np.ndarray:
            return _displacements(pos, rough_local)
    in_contact = np.zeros(len(force), dtype=bool)  # the rough runs: sorted, apart (force[mask] = force[indices])
    for a, b in rough_local:
        in_contact[a:b] = True
    # = force[in_contact].mean(axis=0), by blocks, and on the way (when the normal is estimated) the rows'
    # norms = concatenate([row_norms(force[a:b]) for a, b in rough_local]) (each row's norm its own)
    norms: list[np.ndarray] | None = [] if opt.normal is None else None
    direction = masked_mean(force, in_contact, norms)
    magnitude = np.concatenate(norms) if norms else np.empty(0)
    del norms
    n, normal_source, normal_angle = _normal(magnitude, direction, disp, opt, report)
    del magnitude
    del disp
    # only the components along n are read from here on: (W,) instead of (W, 3)
    if joints is not None:
        zn, vn = joints.along(rows, n)
        fn_raw = along(force, n)  # = force @ n, by blocks
    else:
        zn = pos @ n
        del pos
        vn = vel @ n
        del vel
        fn_raw = np.asarray(force) @ n
    sign, sign_source = _sign(fn_raw[in_contact], opt, report)
    if np.linalg.norm(direction) > 0:
        angle = np.degrees(np.arccos(np.clip(abs(direction @ n) / np.linalg.norm(direction), -1, 1)))
        if angle > 20:
            report.warn(f"the mean contact force is {angle:.0f} deg away from the normal: friction or a wrong normal")
    # = sign * fn_raw, written into it (not read again; a product by +-1 is exact either way)
    return Projection(zn, vn, n, normal_source, normal_angle, sign, sign_source, np.multiply(fn_raw, sign, out=fn_raw))
