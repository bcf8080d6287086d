"""Refine onsets: the fine contact segments on the normal force, each grown back to where the force
leaves its free-motion level, and the samples chosen by the model's state with each segment's onset
corrected by the fit (docs/identify.md, "Contacts" and "Fit")."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from impact.errors import FitError
from impact.identify.contact import extend_to_level, onset_fraction, segments, smooth
from impact.identify.contacts import SMOOTH_SAMPLES, Contacts, contact_breaks
from impact.identify.fit import onset_corrections
from impact.identify.options import IdentifyOptions
from impact.identify.projection import Projection

MIN_SEGMENT_SAMPLES = 5
ONSET_ROUNDS = 3  # onset corrections; the samples are chosen again between rounds


@dataclass(frozen=True)
class ContactSamples:
    """The samples of the contact segments, one row each."""

    z: np.ndarray  # m, penetration along n from the segment's (corrected) onset
    zd: np.ndarray  # m/s
    f: np.ndarray  # N, normal force
    t: np.ndarray  # s (empty when left to the caller: it is t_w[local])
    group: np.ndarray  # segment index
    local: np.ndarray  # index among the window samples

    def take(self, keep: np.ndarray) -> ContactSamples:
        return ContactSamples(self.z[keep], self.zd[keep], self.f[keep], self.t[keep] if len(self.t) else self.t,
                              self.group[keep], self.local[keep] if len(self.local) else self.local)


@dataclass(frozen=True)
class Segment:
    start: int  # window sample
    stop: int
    block: int  # contiguous block of window samples holding it
    onset: float  # m, tool position along n where the force leaves its free-motion level


@dataclass(frozen=True)
class Onsets:
    samples: ContactSamples
    spans: list[tuple[int, int]]  # final sample range of each segment
    shift: np.ndarray  # m, each segment's fitted onset correction
    t_w: np.ndarray  # s, times of the window samples (empty once let go: start_s holds what is read of them)
    bounds: np.ndarray  # starts of the contiguous blocks of window samples, and their end
    start_s: np.ndarray | None = None  # s, each span's first time (= t_w[[a for a, _ in spans]])

    @property
    def n_segments(self) -> int:
        return len(self.spans)

    def starts_s(self) -> np.ndarray:
        """Each span's first time (s)."""
        return self.start_s if self.start_s is not None else self.t_w[[a for a, _ in self.spans]]

    def local(self) -> np.ndarray:
        """The samples' index among the window samples, when the samples leave it empty (``times=False``):
        each span's range in order, in :func:`index_type` (= :func:`_collect`'s ``local``)."""
        idx = index_type(int(self.bounds[-1]))
        return np.concatenate([np.arange(a, b, dtype=idx) for a, b in self.spans]) if self.spans else np.empty(0, idx)


def _fine_segments(f: np.ndarray, zn: np.ndarray, local_breaks: np.ndarray, bounds: np.ndarray, merge: int,
                   level: float, opt: IdentifyOptions) -> list[Segment]:
    """Segments where ``f`` exceeds the threshold, grown to ``level`` within their blocks."""
    f_smooth = smooth(f, SMOOTH_SAMPLES)
    fine = [(a, b) for a, b in segments(f > opt.threshold, local_breaks, merge) if f_smooth[a:b].max() > opt.threshold]
    out: list[Segment] = []
    last_stop = 0
    for a, b in fine:
        if a < last_stop:
            continue  # already inside the previous segment, grown to its free-motion level
        blk = int(np.searchsorted(bounds, a, side="right") - 1)
        lo, hi = max(int(bounds[blk]), last_stop), int(bounds[blk + 1])
        a, b = extend_to_level(f, a, b, level, lo, hi)
        if b - a < MIN_SEGMENT_SAMPLES:
            continue
        if a > lo:
            frac = onset_fraction(f[a - 1], f[a], level)
            z_c = float(zn[a - 1] + frac * (zn[a] - zn[a - 1]))
        else:
            z_c = float(zn[a])
        last_stop = b
        out.append(Segment(a, b, blk, z_c))
    return out


def _regions(segs: list[Segment], bounds: np.ndarray) -> list[tuple[int, int]]:
    """The samples each segment may grow over: its block, up to its neighbours in it."""
    regions = []
    for j, s in enumerate(segs):
        r0 = segs[j - 1].stop if j > 0 and segs[j - 1].block == s.block else int(bounds[s.block])
        r1 = segs[j + 1].start if j + 1 < len(segs) and segs[j + 1].block == s.block else int(bounds[s.block + 1])
        regions.append((r0, r1))
    return regions


def index_type(n: int) -> type[np.signedinteger]:
    """The smallest index type that holds ``0 .. n`` (int32 below 2**31: half of int64's memory)."""
    return np.int32 if n < 2**31 else np.intp


def _collect(segs: list[Segment], spans: list[tuple[int, int]], shift: np.ndarray, proj: Projection,
             t_w: np.ndarray, fitted_only: bool = False, times: bool = True) -> ContactSamples:
    """The samples of ``spans``, each segment's written into its place (no per-segment parts kept
    beside the whole: the same values as :func:`collect_plain`'s concatenation; ``local`` in
    :func:`index_type`). ``fitted_only``: only what the onset corrections read (z and zd as the columns
    of one (K, 2) array, f, group in :func:`index_type`; t and local left empty). ``times=False``: t and local
    left empty (``t_w[local]`` and :meth:`Onsets.local`, taken once the fit no longer holds its temporaries),
    group in :func:`index_type`."""
    zn, vn, f = proj.zn, proj.vn, proj.f
    total = sum(b - a for a, b in spans)
    if fitted_only:
        X = np.empty((total, 2))
        z, zd = X[:, 0], X[:, 1]
    else:
        z, zd = np.empty(total), np.empty(total)
    ff = np.empty(total)
    idx = index_type(len(t_w))
    t = np.empty(total if times and not fitted_only else 0)
    local = np.empty(total if times and not fitted_only else 0, dtype=idx)
    group = np.empty(total, dtype=np.int_ if times and not fitted_only else index_type(len(spans)))
    at = 0
    for j, (a, b) in enumerate(spans):
        out = slice(at, at + b - a)
        z[out] = zn[a:b] - segs[j].onset + shift[j]
        zd[out], ff[out], group[out] = vn[a:b], f[a:b], j
        if len(t):
            t[out] = t_w[a:b]
        if len(local):
            local[out] = np.arange(a, b, dtype=idx)
        at += b - a
    return ContactSamples(z, zd, ff, t, group, local)


def collect_plain(segs: list[Segment], spans: list[tuple[int, int]], shift: np.ndarray, proj: Projection,
                  t_w: np.ndarray) -> ContactSamples:
    """:func:`_collect` by concatenating each segment's arrays (the reference, for the tests)."""
    zn, vn, f = proj.zn, proj.vn, proj.f
    parts = [(zn[a:b] - segs[j].onset + shift[j], vn[a:b], f[a:b], t_w[a:b], np.full(b - a, j),
              np.arange(a, b, dtype=index_type(len(t_w)))) for j, (a, b) in enumerate(spans)]
    return ContactSamples(*(np.concatenate([p[i] for p in parts]) for i in range(6)))


def _pushing_spans(segs: list[Segment], spans: list[tuple[int, int]], regions: list[tuple[int, int]],
                   shift: np.ndarray, theta0: np.ndarray, proj: Projection) -> list[tuple[int, int]]:
    """Each segment's samples chosen by the model's state (z > 0 and a pushing force k z + d zd > 0),
    not by the noisy measured force: selecting on the measured force would truncate its noise."""
    zn, vn, f = proj.zn, proj.vn, proj.f
    new_spans = []
    for j, ((a, b), (r0, r1)) in enumerate(zip(spans, regions)):
        zz = zn[r0:r1] - segs[j].onset + shift[j]
        pushing = (zz > 0) & (theta0[0] * zz + theta0[1] * vn[r0:r1] > 0)
        peak = a + int(np.argmax(f[a:b])) - r0
        if not pushing[peak]:
            new_spans.append((a, b))
            continue
        # the run of pushing samples around the peak: from after the last gap before it to the first gap after
        gaps_before = np.flatnonzero(~pushing[:peak])
        gaps_after = np.flatnonzero(~pushing[peak + 1:])
        s0 = int(gaps_before[-1]) + 1 if len(gaps_before) else 0
        e0 = peak + 1 + int(gaps_after[0]) if len(gaps_after) else len(pushing)
        new_spans.append((r0 + s0, r0 + e0) if e0 - s0 >= MIN_SEGMENT_SAMPLES else (a, b))
    return new_spans


def _too_few(segs: list[Segment], total: int, proj: Projection, opt: IdentifyOptions) -> FitError:
    return FitError(
        f"too few contact samples: {total} samples in {len(segs)} contact segment(s) "
        f"(need at least {opt.min_samples}, --min-samples); the largest force seen is {float(np.max(proj.f)):.3g} N. "
        "Record longer or deeper contacts"
    )


def _non_positive_stiffness(k: float) -> FitError:
    return FitError(
        f"the fit gives stiffness k = {k:.4g} N/m <= 0: the force does not grow with the penetration. "
        "Likely causes: a wrong contact normal (--normal points into the material), a wrong force sign "
        "(--force-sign), a wrench frame read wrongly (--wrench-frame), or force and motion from different "
        "contacts"
    )


def refine_onsets(t_w: np.ndarray, contacts: Contacts, proj: Projection, opt: IdentifyOptions,
                  times: bool = True) -> Onsets:
    """Fine segments and their onsets; the onset corrections of the fit, the samples chosen again
    (``t_w``: the window samples' times, s; ``times=False``: the samples' times left empty, for the
    caller to take as ``t_w[local]``, and their index among the window samples, :meth:`Onsets.local`)."""
    level = max(3.0 * contacts.noise_n, 0.05 * opt.threshold)
    local_breaks = window_breaks(contacts.windows)
    local_breaks = np.union1d(local_breaks, contact_breaks(t_w)) if len(t_w) > 2 else local_breaks
    bounds = np.concatenate([[0], local_breaks, [len(t_w)]]).astype(int)
    segs = _fine_segments(proj.f, proj.zn, local_breaks, bounds, contacts.merge, level, opt)
    total = int(sum(s.stop - s.start for s in segs))
    if total < opt.min_samples:
        raise _too_few(segs, total, proj, opt)
    regions = _regions(segs, bounds)
    spans = [(s.start, s.stop) for s in segs]
    shift = np.zeros(len(segs))
    for rnd in range(ONSET_ROUNDS):
        s = _collect(segs, spans, shift, proj, t_w, fitted_only=True)
        # z and zd are the columns of one (K, 2) array: the stack onset_corrections makes of them, as it is
        theta0, c = onset_corrections(s.z, s.zd, s.f, s.group, len(segs), stacked=s.z.base, own_f=True)
        del s  # not read again: its memory back before the next round's samples are made
        if not theta0[0] > 0:
            raise _non_positive_stiffness(theta0[0])
        shift = shift + c / theta0[0]  # each segment's reference moved to its estimated true onset
        if rnd == ONSET_ROUNDS - 1:
            break
        spans = _pushing_spans(segs, spans, regions, shift, theta0, proj)
    return Onsets(_collect(segs, spans, shift, proj, t_w, times=times), spans, shift, t_w, bounds)


def window_breaks(windows: list[tuple[int, int]]) -> np.ndarray:
    """Where the window samples jump from one window to the next (``flatnonzero(diff(rows) != 1) + 1`` of
    their rows: windows apart, each a run of rows), from the windows' lengths (:func:`window_breaks_plain`)."""
    return np.cumsum(np.array([hi - lo for lo, hi in windows], dtype=np.intp))[:-1]


def window_breaks_plain(rows: np.ndarray) -> np.ndarray:
    """:func:`window_breaks` from the window samples' rows (the reference, for the tests)."""
    return np.flatnonzero(np.diff(rows) != 1) + 1
