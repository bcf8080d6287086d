"""One fit of a log: the stages in order, with the force stream's stamps moved by a given offset
and the wrench read in a given frame, and what the delay scan needs from it."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from impact.identify.align import AlignedStreams, PreparedStreams, align_streams
from impact.identify.contacts import CONTACT_GAP_S, WINDOW_MARGIN_S, Contacts, detect_contacts
from impact.identify.frames import Reading
from impact.identify.latency import ScanData, kept_samples
from impact.identify.material_fit import fit_material
from impact.identify.messages import Diagnostics
from impact.identify.methods import kinematics_for, window_pieces
from impact.identify.onsets import Onsets, index_type, refine_onsets
from impact.identify.options import IdentifyOptions
from impact.identify.projection import Projection, project_on_normal
from impact.identify.result import Dataset, IdentifyResult
from impact.identify.smoothing import smooth_pieces, smooth_pieces_in_place
from impact.identify.timebase import StreamTiming


def timing_notes(timings: list[StreamTiming]) -> list[str]:
    """What cleaning the streams dropped or reordered."""
    notes = []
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
    return notes


def gather(x: np.ndarray, rows: np.ndarray, block: int = 1 << 16) -> np.ndarray:
    """``x[rows]`` one block of rows at a time (each element its own: the same values, without an intp copy
    of a whole int32 ``rows``)."""
    out = np.empty(len(rows), dtype=x.dtype)
    for i in range(0, len(rows), block):
        out[i:i + block] = x[rows[i:i + block]]
    return out


def _scan_kinematics(prep: PreparedStreams, aligned: AlignedStreams, contacts: Contacts, proj: Projection,
                     t_w: np.ndarray, max_latency: float, along_n: tuple[np.ndarray, np.ndarray] | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, position and velocity along ``n`` for the delay scan: at the kinematic stream's own rate
    (not interpolated onto a slower force stream) and smoothed by a zero-phase quadratic
    Savitzky-Golay filter, so that interpolating them at a fraction of a sample does not change
    their noise (which would ripple the residual with the sample period). ``along_n``: the window
    samples' position and velocity along n (without native kinematics)."""
    n, windows = proj.normal, contacts.windows
    if aligned.native is None:
        assert along_n is not None
        return t_w, along_n[0], along_n[1]  # smoothed in place by smooth_along_normal
    kin, tk = aligned.native
    tv = aligned.t_valid
    pad = max_latency + WINDOW_MARGIN_S
    mask = np.zeros(len(tk), dtype=bool)
    for a, b in windows:
        mask |= (tk >= tv[a] - pad) & (tk <= tv[b - 1] + pad)
    rows = np.flatnonzero(mask)
    runs = np.flatnonzero(np.diff(rows) != 1) + 1
    win = [(int(r[0]), int(r[-1]) + 1) for r in np.split(rows, runs)] if len(rows) else []
    scratch: list[str] = []
    t_s = tk[rows]
    motion = kinematics_for(prep.method, prep.robot, kin).motion(rows, t_s, win or [(0, 0)], scratch)
    zn, vn = motion.position @ n, motion.velocity @ n
    splits = window_pieces(win, t_s) if win else np.array([], dtype=int)
    return t_s, smooth_pieces(zn, splits), smooth_pieces(vn, splits)  # = savgol_filter(., 7, 2) per piece


def along_normal(aligned: AlignedStreams, proj: Projection) -> tuple[np.ndarray, np.ndarray] | None:
    """The window samples' position and velocity along n, for the delay scan (None: it uses the
    kinematics at their own rate): the projection's own arrays."""
    return (proj.zn, proj.vn) if aligned.native is None else None


def smooth_along_normal(along_n: tuple[np.ndarray, np.ndarray], contacts: Contacts, t_w: np.ndarray) -> None:
    """The delay scan's ``along_n`` smoothed in place, piece by piece (``x[:] = smooth_pieces(x, splits)``:
    the same values), once the onsets no longer read them raw and before the fit's own temporaries."""
    splits = window_pieces(contacts.windows, t_w)
    for x in along_n:
        smooth_pieces_in_place(x, splits)  # = savgol_filter(., 7, 2) per piece, a run of pieces at a time


def scan_data(prep: PreparedStreams, aligned: AlignedStreams, contacts: Contacts, proj: Projection,
              onsets: Onsets, max_latency: float, along_n: tuple[np.ndarray, np.ndarray] | None, t_w: np.ndarray,
              local: np.ndarray, samples: list[np.ndarray]) -> ScanData:
    """What a delay scan needs: the kinematics along n on the windows, and the fit samples it keeps with their
    blocks (``along_n``: :func:`along_normal`; ``t_w``: the window samples' times; ``local``: the fit samples'
    index among them; ``samples``: their times, force and segment, replaced one by one by the kept ones: the
    arrays :class:`~impact.identify.latency._Scan` would take of them, taken here where the whole ones go)."""
    bounds = onsets.bounds
    # the block of each sample, in the smallest index type that holds the blocks (a quarter of int64's memory)
    blk_of = np.empty(len(local), dtype=index_type(len(bounds)))  # = searchsorted(bounds, local, "right") - 1
    for i in range(0, len(local), 1 << 16):  # by blocks: each sample's block its own
        blk_of[i:i + (1 << 16)] = np.searchsorted(bounds, local[i:i + (1 << 16)], side="right") - 1
    starts = t_w[bounds[:-1]]
    ends = t_w[np.maximum(bounds[1:] - 1, 0)]
    keep = kept_samples(samples[0], blk_of, starts, ends, max_latency)
    if keep is not None:  # (the scan keeps these: it finds them all kept, and reads the same values)
        for i in range(len(samples)):
            samples[i] = samples[i][keep]
        blk_of = blk_of[keep]
    t_s, zn_s, vn_s = _scan_kinematics(prep, aligned, contacts, proj, t_w, max_latency, along_n)
    return ScanData(t_w=t_s, zn_w=zn_s, vn_w=vn_s, block_start_s=starts, block_end_s=ends, t=samples[0],
                    f=samples[1], group=samples[2], n_groups=onsets.n_segments, step_s=aligned.step_s, block=blk_of)


def _times_kept(aligned: AlignedStreams) -> bool:
    """Whether the valid samples' times stay held (the scan takes the kinematics at their own rate, or they
    cannot be made again from the stamps by slices)."""
    return aligned.native is not None or aligned.base_ns is None or aligned.valid_from is None


def fit_once(prep: PreparedStreams, opt: IdentifyOptions, reading: Reading, offset_ns: int,
             topics: dict[str, str], final: bool = True, keep_data: bool = True) -> IdentifyResult:
    """One fit with the force stream's stamps moved by ``offset_ns`` and the wrench read in ``reading``
    (``final``: a negative damping is an error or refitted with d = 0; else kept, a delay scan follows;
    ``keep_data``: the result holds the fitted samples, else its data are empty: the scan's own are made)."""
    report = Diagnostics(notes=list(prep.notes))
    aligned = align_streams(prep, offset_ns)
    report.note(aligned.note)
    contacts = detect_contacts(aligned, opt)
    # the whole stream's force and time base are not read again, nor are the valid samples' times (once the
    # windows' are taken) while they can be made again from the stamps: their memory back
    aligned = replace(aligned, force=np.empty((0, 3)))
    # s, the window samples' times (= t_valid[window_rows()], window by window: no rows made for it)
    t_w: np.ndarray | None = aligned.window_times(contacts.windows)
    assert t_w is not None
    aligned = replace(aligned, t=np.empty(0), t_valid=aligned.t_valid if _times_kept(aligned) else np.empty(0))
    proj = project_on_normal(prep, aligned, contacts, t_w, reading, opt, report)
    # nor the windows' force in the sensor frame, nor the valid rows unless the windows' times are made from
    # them (the window rows were made by the projection and went with it; the onsets take the windows' breaks
    # from their lengths)
    contacts = replace(contacts, window_force=contacts.window_force.without_rows())
    if not _times_kept(aligned):
        aligned = replace(aligned, valid_rows=np.empty(0, dtype=np.intp))
    onsets = refine_onsets(t_w, contacts, proj, opt, times=False)
    along_n = along_normal(aligned, proj) if not final else None  # a final fit builds no scan data
    largest_force = float(np.max(proj.f))
    # kept as along_n when the scan reads them (smoothed now, before the fit's temporaries); the normal force is
    # not read again either
    proj = replace(proj, zn=np.empty(0), vn=np.empty(0), f=np.empty(0))
    if along_n is not None:
        smooth_along_normal(along_n, contacts, t_w)
    if not len(aligned.t_valid):
        # nor the windows' times through the fit: made again from the stamps after it (the same values)
        onsets = replace(onsets, t_w=np.empty(0), start_s=onsets.starts_s())
        t_w = None
    fitted = fit_material(onsets, opt, final, report)
    report.notes.extend(timing_notes(aligned.timings))
    if not keep_data:  # the penetrations and speeds are not read again (the scan reads t, f and group)
        fitted = replace(fitted, samples=replace(fitted.samples, z=np.empty(0), zd=np.empty(0)))
        onsets = replace(onsets, samples=fitted.samples)
    local = fitted.samples.local if len(fitted.samples.local) else onsets.local()
    # the fitted samples' times, taken now that the fit's temporaries are gone (the same values as collected)
    t_w = aligned.window_times(contacts.windows) if t_w is None else t_w
    fitted = replace(fitted, samples=replace(fitted.samples, t=gather(t_w, local), local=np.empty(0, local.dtype)))
    onsets = replace(onsets, samples=fitted.samples)
    s = fitted.samples
    data = (Dataset(s.t, s.z, s.zd, s.f, s.group, fitted.depth, onsets.shift if fitted.depth is None else None)
            if keep_data else Dataset(*(np.empty(0) for _ in range(5))))
    scan = None  # a delay scan follows only a fit that is not final: a final fit's result holds no scan data
    if not final:
        samples = [s.t, s.f, s.group]  # then the scan data's only hold on them, unless the result keeps them
        fitted = replace(fitted, samples=replace(s, t=np.empty(0), f=np.empty(0), group=np.empty(0, s.group.dtype)))
        onsets = replace(onsets, samples=fitted.samples)
        del s
        scan = scan_data(prep, aligned, contacts, proj, onsets, opt.max_latency, along_n, t_w, local, samples)
        del samples
    del local, t_w, along_n
    return IdentifyResult(
        stiffness=fitted.stiffness, damping=fitted.damping, max_penetration=fitted.max_penetration,
        max_penetration_given=fitted.max_penetration_given, observed_max_penetration=fitted.observed_max_penetration,
        stats=fitted.stats, rls_final=fitted.rls_final, rls_batch_max_difference=fitted.rls_batch_max_difference,
        segments=fitted.segments, method=prep.method, normal=proj.normal, normal_source=proj.normal_source,
        force_sign=proj.sign, sign_source=proj.sign_source, bias=contacts.bias, clock=prep.clock,
        clock_reason=prep.clock_reason, clock_offset_s=offset_ns * 1e-9, timings=aligned.timings,
        topics=dict(topics), report=report,
        data=data,
        largest_force=largest_force, reading=reading, frame_choice=reading.label, scan=scan,
        noise_n=contacts.noise_n,
        normal_angle_deg=proj.normal_angle_deg,
    )
