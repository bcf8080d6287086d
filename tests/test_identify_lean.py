"""The lean forms of identify's whole-stream steps (fewer or smaller temporaries) against the plain
expressions they replace: the same bits, on random data with the edge cases each form splits on."""
from __future__ import annotations

import numpy as np
import pytest

from impact.identify.align import seconds_since, seconds_since_plain
from impact.identify.contact import noise_std, noise_std_plain, smooth, smooth_plain
from impact.identify.fit import RecursiveLeastSquares, demean_by_group, demean_by_group_plain
from impact.identify.latency import _GroupBlocks
from impact.identify.timebase import resample, resample_plain


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


@pytest.mark.parametrize("n", [2, 3, 4, 5, 1001, 70000])
def test_noise_std_in_place_is_the_plain_one(n: int) -> None:
    rng = np.random.default_rng(n)
    x = rng.normal(0, 0.3, (n, 3)) + np.linspace(0, 5, n)[:, None]
    x[::7, 1] += 2.0  # steps: differences far from the median
    before = x.copy()
    assert _same(noise_std(x), noise_std_plain(x))
    assert _same(np.asarray(noise_std(x[:, 2])), np.asarray(noise_std_plain(x[:, 2])))
    assert np.array_equal(x, before)  # the signal itself is not touched


@pytest.mark.parametrize("width", [1, 2, 3, 4, 5, 6, 9])
def test_smooth_with_its_counts_at_the_ends_is_the_plain_one(width: int) -> None:
    rng = np.random.default_rng(width)
    for n in (1, 2, width, 2 * width - 1, 2 * width, 2 * width + 1, 3 * width + 2, 5000):
        x = rng.normal(0, 1, n) * 10.0 ** rng.integers(-3, 4)
        assert _same(smooth(x, width), smooth_plain(x, width)), (n, width)


def test_resample_by_blocks_is_the_plain_one() -> None:
    rng = np.random.default_rng(3)
    t_src = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 5000))
    t_src[2000:] += 0.05  # a gap
    values = rng.normal(0, 1, (5000, 3))
    t_dst = np.sort(np.concatenate([rng.uniform(t_src[0] - 0.01, t_src[-1] + 0.01, 7000), t_src[::13]]))
    for block in (1, 7, 1000, 1 << 16):
        assert _same(resample(t_src, values, t_dst, 5e-3, block=block), resample_plain(t_src, values, t_dst, 5e-3))
    # each block against the source samples its points fall between: unsorted points too, and a strided source
    shuffled = rng.permutation(t_dst)
    wide = rng.normal(0, 1, (5000, 5))
    for block in (1, 7, 1000, 1 << 16):
        assert _same(resample(t_src, values, shuffled, 5e-3, block=block),
                     resample_plain(t_src, values, shuffled, 5e-3))
        assert _same(resample(t_src, wide[:, 1:4], t_dst, 5e-3, block=block),
                     resample_plain(t_src, wide[:, 1:4], t_dst, 5e-3))


def test_seconds_since_by_blocks_is_the_plain_one() -> None:
    rng = np.random.default_rng(4)
    t_ns = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(900_000, 1_100_000, 200_003)).astype(np.int64)
    t0 = int(t_ns[0])
    for offset in (0, 3_000_000, -123_456_789):
        for block in (1000, 1 << 16):
            assert _same(seconds_since(t_ns, t0, offset, block=block), seconds_since_plain(t_ns, t0, offset))


def test_demean_by_group_column_by_column_is_the_plain_one() -> None:
    rng = np.random.default_rng(5)
    groups = np.sort(rng.integers(0, 40, 9000))
    groups[::11] = rng.integers(0, 45, len(groups[::11]))  # out of order, and some groups empty
    for values in (rng.normal(0, 1, 9000), rng.normal(0, 1, (9000, 2)), rng.normal(0, 1, (9000, 3))):
        got, ref = demean_by_group(values, groups, 45), demean_by_group_plain(values, groups, 45)
        assert _same(got[0], ref[0]) and _same(got[1], ref[1])


@pytest.mark.parametrize("n", [1, 2, 65535, 65536, 65537, 200000])
def test_recursive_last_estimate_is_the_trace_s_last(n: int) -> None:
    rng = np.random.default_rng(n)
    z = rng.uniform(0, 0.01, n)
    zd = rng.normal(0, 0.05, n)
    f = 500 * z + 3 * zd + rng.normal(0, 0.1, n)
    last = RecursiveLeastSquares(1e-9).update_last(z, zd, f)
    assert _same(last, RecursiveLeastSquares(1e-9).update_many(z, zd, f)[-1])


def test_scan_sums_in_place_are_the_copying_ones() -> None:
    rng = np.random.default_rng(6)
    group = np.repeat(np.arange(30), rng.integers(5, 400, 30))
    f = rng.normal(5, 1, len(group))
    blocks = _GroupBlocks.of(group, f, 30)
    assert blocks is not None
    z, v = rng.normal(0, 1e-3, len(group)), rng.normal(0, 1e-2, len(group))
    ref = blocks.sums(z, v)
    got = blocks.sums(z.copy(), v.copy(), overwrite=True)
    for a, b in zip(got, ref):
        assert _same(a, b)


def test_run_edges_in_bytes_are_the_plain_ones() -> None:
    from impact.identify.contact import run_edges, run_edges_plain

    rng = np.random.default_rng(7)
    for mask in (np.zeros(0, bool), np.ones(5, bool), np.zeros(5, bool), rng.random(10000) > 0.3,
                 rng.random(10000) > 0.97, (rng.random(300) > 0.5).astype(np.int64)):
        for got, ref in zip(run_edges(mask), run_edges_plain(mask)):
            assert _same(got, ref)


def test_rows_of_the_valid_samples_are_the_indexed_ones() -> None:
    from impact.identify.align import AlignedStreams

    t = np.arange(100) * 1e-3
    rows = np.array([0, 3, 4, 5, 50, 89])
    for valid in (np.ones(100, bool), np.r_[np.zeros(10, bool), np.ones(90, bool)],
                  np.r_[np.zeros(5, bool), np.ones(90, bool), np.zeros(5, bool)]):
        first = int(np.argmax(valid))
        lean = AlignedStreams(None, None, t, 1e-3, "", [], np.empty(0, dtype=np.intp), np.zeros((0, 3)), t,  # type: ignore[arg-type]
                              first)
        assert _same(lean.rows_of(rows), np.flatnonzero(valid)[rows])


def test_samples_for_the_onset_rounds_are_the_full_ones() -> None:
    from impact.identify import onsets
    from impact.identify.projection import Projection

    rng = np.random.default_rng(8)
    w = 20_000
    proj = Projection(rng.normal(size=w), rng.normal(size=w), np.array([0.0, 0.6, -0.8]), "", float("nan"),
                      1, "", rng.normal(size=w))
    spans = [(10, 900), (1000, 1001), (2000, 15_000), (15_500, 19_999)]
    segs = [onsets.Segment(a, b, 0, float(rng.normal())) for a, b in spans]
    shift = rng.normal(size=len(spans)) * 1e-3
    t_w = np.cumsum(np.full(w, 1e-3))
    part = onsets._collect(segs, spans, shift, proj, t_w, fitted_only=True)
    full = onsets.collect_plain(segs, spans, shift, proj, t_w)
    for name in ("z", "zd", "f"):
        assert _same(getattr(part, name), getattr(full, name))
    # the segment index in int32 there (half the memory): the same values
    assert part.group.dtype == np.int32 and _same(part.group.astype(full.group.dtype), full.group)
    # z and zd are the columns of one (K, 2) array: the stack onset_corrections would make of them
    assert part.z.base is part.zd.base and _same(part.z.base, np.stack([full.z, full.zd], axis=1))
    assert len(part.t) == 0 and len(part.local) == 0
    # the final samples without their times nor indices: the rest as collected, the indices as Onsets.local(),
    # the times as t_w[local], the segment index in int32
    lean = onsets._collect(segs, spans, shift, proj, t_w, times=False)
    for name in ("z", "zd", "f"):
        assert _same(getattr(lean, name), getattr(full, name))
    assert lean.group.dtype == np.int32 and _same(lean.group.astype(full.group.dtype), full.group)
    on = onsets.Onsets(lean, spans, shift, t_w, np.array([0, w]))
    assert len(lean.t) == 0 and len(lean.local) == 0 and _same(on.local(), full.local)
    assert _same(t_w[on.local()], full.t) and full.local.dtype == np.int32
    assert _same(on.starts_s(), t_w[[a for a, _ in spans]])


def test_onset_corrections_on_the_caller_s_stack_are_the_stacked_ones() -> None:
    from impact.identify.fit import onset_corrections

    rng = np.random.default_rng(12)
    k = 30_000
    g = np.sort(rng.integers(0, 7, k))
    z, zd = rng.normal(size=k), rng.normal(size=k)
    f = 900.0 * z + 20.0 * zd + rng.normal(size=k) + g
    X = np.stack([z, zd], axis=1)
    want = onset_corrections(z, zd, f, g, 7)
    got = onset_corrections(X[:, 0], X[:, 1], f, g.astype(np.int32), 7, stacked=X)
    assert all(_same(a, b) for a, b in zip(got, want))


def test_window_breaks_from_their_lengths_are_the_rows_jumps() -> None:
    from impact.identify.onsets import window_breaks, window_breaks_plain

    for windows in ([(0, 10)], [(3, 10), (12, 40)], [(0, 5), (6, 7), (100, 1000), (1001, 1002)]):
        rows = np.concatenate([np.arange(a, b, dtype=np.int32) for a, b in windows])
        assert _same(window_breaks(windows), window_breaks_plain(rows))


@pytest.mark.parametrize("chunk", [1, 37, 1000, 1 << 16])
def test_scan_sums_by_chunks_of_runs_are_the_whole_ones(chunk: int) -> None:
    rng = np.random.default_rng(9)
    group = np.repeat(rng.permutation(40), rng.integers(1, 900, 40))
    f = rng.normal(5, 1, len(group))
    blocks = _GroupBlocks.of(group, f, 40)
    assert blocks is not None
    t_w = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 3 * len(group)))
    zn, vn = rng.normal(0, 1e-3, len(t_w)), rng.normal(0, 1e-2, len(t_w))
    t = np.sort(rng.uniform(t_w[0], t_w[-1], len(group)))

    def shifted(a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        return np.interp(t[a:b] - 0.0007, t_w, zn), np.interp(t[a:b] - 0.0007, t_w, vn)

    ref = blocks.sums(*shifted(0, len(t)))
    for a, b in zip(blocks.sums_by_chunks(shifted, chunk=chunk), ref):
        assert _same(a, b)


@pytest.mark.parametrize("width", [2, 3, 5, 6])
def test_smoothing_by_blocks_is_the_whole_array_s(width: int) -> None:
    from impact.identify.contact import smoothed_blocks

    rng = np.random.default_rng(10 + width)
    for n in (2 * width, 2 * width + 1, 3 * width, 1000, 70001):
        x = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4, n)
        ref = smooth(x, width)
        for block in (1, 2 * width, 7, 64, 1 << 16):
            got = np.full(n, np.nan)
            for a, c, part in smoothed_blocks(lambda lo, hi: x[lo:hi].copy(), n, width, block):
                got[a:c] = part
            assert _same(got, ref), (n, block)


def test_smoothed_magnitude_above_by_blocks_is_the_plain_one() -> None:
    from impact.identify.blocked import row_norms
    from impact.identify.contact import smoothed_above, smoothed_above_plain

    rng = np.random.default_rng(11)
    for n in (3, 9, 10, 11, 5000, 140_001):
        raw = rng.normal(0, 1.5, (n, 3)) + rng.normal(0, 0.5, 3)
        b = rng.normal(0, 0.5, 3)
        axes = [lambda lo, hi, i=i: raw[lo:hi, i] - b[i] for i in range(3)]
        ref = smoothed_above_plain([raw[:, i] - b[i] for i in range(3)], 5, 2.0)
        assert _same(smoothed_above(axes, n, 5, 2.0), ref)
        norms = smoothed_above([lambda lo, hi: row_norms(raw[lo:hi], b)], n, 5, 2.0)
        assert _same(norms, smooth(row_norms(raw, b), 5) > 2.0)


def test_demean_by_group_in_place_is_the_plain_one() -> None:
    rng = np.random.default_rng(12)
    groups = np.sort(rng.integers(0, 30, 5000))
    for shape in ((5000,), (5000, 2), (5000, 3)):
        values = rng.normal(0, 1, shape)
        ref = demean_by_group_plain(values, groups, 30)
        own = values.copy()
        got = demean_by_group(own, groups, 30, in_place=True)
        assert got[0] is own or got[0].base is own  # written over, not copied
        assert _same(got[0], ref[0]) and _same(got[1], ref[1])


@pytest.mark.parametrize("log, options", [
    ("foam_rosbag2_mcap", {}), ("foam_rosbag2_mcap", {"normal_from": "motion"}),
    ("foam_rosbag2_mcap", {"normal": (0.0, 0.0, -1.0)}), ("suction_franka_state.bag", {}),
    ("soft_soft.mcap", {"wrench_frame": "base"}),
])
def test_projection_by_blocks_is_the_whole_motion_s(log: str, options: dict, robot) -> None:
    """project_on_normal's motion straight onto n by blocks (positions only for the contact runs)
    against the whole (W, 3) motion projected: the same bits on sample logs of the joints method."""
    from pathlib import Path

    from impact.identify.align import align_streams, prepare_streams
    from impact.identify.contacts import detect_contacts
    from impact.identify.frame_choice import frame_readings
    from impact.identify.messages import Diagnostics
    from impact.identify.options import IdentifyOptions
    from impact.identify.methods import kinematics_for
    from impact.identify.projection import _lean, project_on_normal
    from impact.identify.readers import read_log

    opt = IdentifyOptions(**options)
    prep = prepare_streams(read_log([Path(__file__).resolve().parent.parent / "sample_logs" / log]), lambda: robot, opt)
    prep, readings = frame_readings(prep, opt)
    assert prep.method.uses_joints
    aligned = align_streams(prep, prep.offset_ns)
    assert _lean(kinematics_for(prep.method, prep.robot, aligned.kin), readings[0]) is not None  # the blocks are taken
    contacts = detect_contacts(aligned, opt)
    plain_report, lean_report = Diagnostics(notes=[]), Diagnostics(notes=[])
    t_w = aligned.t_valid[contacts.window_rows()]
    plain = project_on_normal(prep, aligned, contacts, t_w, readings[0], opt, plain_report, lean=False)
    lean = project_on_normal(prep, aligned, contacts, t_w, readings[0], opt, lean_report, lean=True)
    assert len(lean.zn) == len(contacts.window_rows()) > 100
    for name in ("zn", "vn", "normal", "f"):
        assert _same(getattr(lean, name), getattr(plain, name)), name
    assert (lean.sign, lean.sign_source, lean.normal_source) == (plain.sign, plain.sign_source, plain.normal_source)
    assert lean_report == plain_report


def test_newey_west_in_place_is_the_copying_one() -> None:
    from impact.identify.fit import _newey_west

    rng = np.random.default_rng(11)
    X, u = rng.normal(size=(5000, 2)), rng.normal(size=5000)
    want = _newey_west(X, u, 7)
    mine = X.copy()
    assert _same(_newey_west(mine, u, 7, overwrite=True), want)
    assert _same(mine, X * u[:, None])  # what it leaves in X: the products


def test_segment_fits_without_the_sort_are_the_sorted_ones() -> None:
    from impact.identify import material_fit, onsets

    rng = np.random.default_rng(12)
    spans = [(0, 40), (50, 51), (60, 400), (500, 900)]
    group = np.concatenate([np.full(b - a, j) for j, (a, b) in enumerate(spans)])
    k = len(group)
    s = onsets.ContactSamples(rng.uniform(0, 3e-3, k), rng.normal(0, 0.01, k), rng.normal(2, 1, k),
                              np.arange(k) * 1e-3, group, np.arange(k))
    on = onsets.Onsets(s, spans, rng.normal(0, 1e-4, len(spans)), np.arange(1000) * 1e-3, np.array([0, 1000]))
    assert material_fit._non_decreasing(group, block=7) and not material_fit._non_decreasing(group[::-1], block=7)
    want = repr(material_fit._segment_fits(s, on, 1e-9, lean=False))  # repr: NaN (a one-sample fit) equals itself
    assert repr(material_fit._segment_fits(s, on, 1e-9)) == want
    shuffled = s.take(rng.permutation(k))  # out of order: sorted either way
    assert (repr(material_fit._segment_fits(shuffled, on, 1e-9))
            == repr(material_fit._segment_fits(shuffled, on, 1e-9, lean=False)))


def test_demean_by_group_by_blocks_is_the_plain_one() -> None:
    rng = np.random.default_rng(21)
    groups = np.sort(rng.integers(0, 12, 3000))
    for values in (rng.normal(0, 1, 3000), rng.normal(0, 1, (3000, 2))):
        ref = demean_by_group_plain(values, groups, 12)
        for block in (1, 7, 1000, 1 << 16):
            got = demean_by_group(values, groups, 12, block=block)
            assert _same(got[0], ref[0]) and _same(got[1], ref[1])
            own = values.copy()
            got = demean_by_group(own, groups.astype(np.int32), 12, in_place=True, block=block)
            assert _same(got[0], ref[0]) and _same(got[1], ref[1])


@pytest.mark.parametrize("n", [2, 3, 1000, 70001])
def test_median_step_and_breaks_from_one_array_are_the_plain_ones(n: int) -> None:
    from impact.identify.contacts import contact_breaks, median_step_and_breaks

    rng = np.random.default_rng(n)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    t[n // 3:] += 0.05  # gaps long enough to split a contact
    t[2 * n // 3:] += 0.01  # and one too short to
    for block in (1, 2, 999, 1 << 16):
        med, breaks = median_step_and_breaks(t, block=block)
        assert med == float(np.median(np.diff(t))) and _same(breaks, contact_breaks(t))


def test_penetrations_written_into_the_gathered_shifts_are_the_difference() -> None:
    from impact.identify.material_fit import _depth
    from impact.identify.onsets import ContactSamples, Onsets

    rng = np.random.default_rng(22)
    k = 5000
    group = np.sort(rng.integers(0, 9, k))
    s = ContactSamples(rng.normal(size=k), rng.normal(size=k), rng.normal(size=k), np.empty(0), group,
                       np.arange(k, dtype=np.int32))
    onsets = Onsets(s, [(0, 1)] * 9, rng.normal(size=9) * 1e-3, np.arange(k) * 1e-3, np.array([0, k]))
    assert _same(_depth(s, onsets), s.z - onsets.shift[s.group])


def test_window_force_and_gathers_by_blocks_are_the_indexed_ones() -> None:
    from impact.identify.contacts import window_force_of
    from impact.identify.one_fit import gather

    rng = np.random.default_rng(23)
    raw, b = rng.normal(size=(9000, 3)), rng.normal(size=3)
    windows = [(0, 10), (12, 4000), (4001, 4002), (5000, 9000)]
    rows = np.concatenate([np.arange(lo, hi, dtype=np.int32) for lo, hi in windows])
    assert _same(window_force_of(raw, b, windows), (raw - b)[rows])
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 9000))
    for block in (1, 7, 1 << 16):
        assert _same(gather(t, rows, block), t[rows])


def test_rough_segments_placed_by_the_windows_lengths_are_the_searched_ones() -> None:
    from impact.identify.contacts import local_ranges, local_ranges_plain, rows_of_windows

    windows = [(0, 40), (50, 400), (401, 402), (900, 5000)]
    rough = [(0, 3), (10, 40), (60, 70), (71, 399), (401, 402), (900, 901), (1000, 4999), (4999, 5000)]
    assert local_ranges(rough, windows) == local_ranges_plain(rough, windows)
    rows = rows_of_windows(windows)
    assert rows.dtype == np.int32 and _same(rows.astype(np.intp), np.concatenate([np.arange(a, b) for a, b in windows]))
    t = np.cumsum(np.full(5000, 1e-3))
    assert _same(np.concatenate([t[lo:hi] for lo, hi in windows]), t[rows])


# --- fifth pass: the force on the time base made by blocks, and the forms that let go of whole arrays ---

def _force_streams(seed: int, gap: bool = True, offset_ns: int = 0):
    """A kinematic time base and a force stream at about the same rate with jitter, a gap, a later start."""
    rng = np.random.default_rng(seed)
    t0 = 1_700_000_000_000_000_000
    dst = t0 + np.cumsum(rng.integers(900_000, 1_100_000, 30_000)).astype(np.int64)
    src = t0 + 2_500_000 + np.cumsum(rng.integers(950_000, 1_050_000, 29_000)).astype(np.int64)
    if gap:
        src[15_000:] += 60_000_000
    values = rng.normal(0, 1, (len(src), 3)) * [1.0, 10.0, 0.1]
    return dst, src, int(dst[0]), offset_ns, values


@pytest.mark.parametrize("gap, offset", [(True, 0), (False, 0), (True, 3_000_123), (False, -7_654_321)])
def test_resampled_force_by_slices_is_the_whole_resample(gap: bool, offset: int) -> None:
    from impact.identify.align import seconds_since
    from impact.identify.force_rows import ResampledForce, column, column_steps

    dst, src, t0, off, values = _force_streams(5, gap, offset)
    t, ts = seconds_since(dst, t0), seconds_since(src, t0, off)
    whole = resample_plain(ts, values, t, 5e-3)
    lazy = ResampledForce(dst, src, t0, off, values, 5e-3)
    valid = np.isfinite(whole).all(axis=1)
    assert _same(lazy.finite_rows(), valid) and 0 < valid.sum() < len(t)
    first, count = int(np.argmax(valid)), int(valid.sum())
    rows = np.flatnonzero(valid)
    for part in ([lazy.rows(rows)] + ([lazy.run(first, count)] if valid[first:first + count].all() else [])):
        want = whole[valid]
        assert len(part) == len(want)
        for lo, hi in ((0, len(want)), (0, 1), (17, 9000), (len(want) - 5, len(want)), (300, 300)):
            assert _same(part[lo:hi], want[lo:hi])
            assert _same(part[lo:hi, 1], want[lo:hi, 1])
        assert _same(column(part, 2), np.ascontiguousarray(want[:, 2]))
        for block in (1, 1000, 1 << 16):
            assert _same(column_steps(part, 0, block), np.diff(want[:, 0]))
        picked = np.sort(np.random.default_rng(1).choice(len(want), 500, replace=False))
        assert _same(part.at(picked), want[picked])


def test_window_force_by_slices_is_the_indexed_one() -> None:
    from impact.identify.align import seconds_since
    from impact.identify.contacts import window_force_of
    from impact.identify.force_rows import ResampledForce, WindowForce

    dst, src, t0, off, values = _force_streams(6, False)
    lazy = ResampledForce(dst, src, t0, off, values, 5e-3)
    valid = lazy.finite_rows()
    first, count = int(np.argmax(valid)), int(valid.sum())
    raw_lazy = lazy.run(first, count)
    raw = resample_plain(seconds_since(src, t0, off), values, seconds_since(dst, t0), 5e-3)[first:first + count]
    b = np.array([0.3, -1.0, 2.0])
    windows = [(0, 10), (12, 4000), (4001, 4002), (5000, 9000), (20_000, count)]
    want = window_force_of(raw, b, windows)
    for source in (raw, raw_lazy):
        wf = WindowForce.of(source, b, windows)
        assert len(wf) == len(want) and _same(wf.whole(), want)
        for lo, hi in ((0, 5), (5, 4000), (3990, 4100), (0, len(want)), (len(want) - 3, len(want))):
            assert _same(wf[lo:hi], want[lo:hi]) and _same(wf[lo:hi, 2], np.ascontiguousarray(want[lo:hi, 2]))


def test_bias_and_contacts_on_the_resampled_force_are_those_on_the_whole_array() -> None:
    from impact.identify.align import seconds_since
    from impact.identify.contact import estimate_bias, noise_std, noise_std_plain, whole_median
    from impact.identify.force_rows import ResampledForce

    dst, src, t0, off, values = _force_streams(7, False)
    values = values * 0.05 + [0.5, -0.3, 1.2]
    values[8000:8400] += [0.0, 0.0, 12.0]  # a contact
    lazy = ResampledForce(dst, src, t0, off, values, 5e-3)
    valid = lazy.finite_rows()
    first, count = int(np.argmax(valid)), int(valid.sum())
    part = lazy.run(first, count)
    whole = resample_plain(seconds_since(src, t0, off), values, seconds_since(dst, t0), 5e-3)[first:first + count]
    assert _same(noise_std(part), noise_std_plain(whole)) and _same(noise_std(whole), noise_std_plain(whole))
    assert _same(whole_median(part), np.median(whole, axis=0))
    a, b = estimate_bias(part, 2.0), estimate_bias(whole, 2.0)
    assert _same(a.force, b.force) and _same(a.noise_std, b.noise_std) and a.samples == b.samples
    noisy = whole.copy()
    noisy[: len(noisy) // 10] += np.random.default_rng(2).normal(0, 5.0, (len(noisy) // 10, 3))  # start not quiet
    assert _same(whole_median(lazy.rows(np.arange(first, first + count))), np.median(whole, axis=0))


def test_seconds_steps_and_window_times_are_the_whole_arrays() -> None:
    from impact.identify.align import AlignedStreams, seconds_since, seconds_steps

    rng = np.random.default_rng(9)
    t_ns = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(900_000, 1_100_000, 70_001)).astype(np.int64)
    t0 = int(t_ns[0])
    for off in (0, 2_000_000, -5):
        for block in (1, 999, 1 << 16):
            assert _same(seconds_steps(t_ns, t0, off, block), np.diff(seconds_since_plain(t_ns, t0, off)))
    t = seconds_since(t_ns, t0)
    windows = [(0, 10), (100, 5000), (5001, 5002), (60_000, 69_000)]
    for first in (0, 1000):
        tv = t[first:first + 69_001]
        held = AlignedStreams(None, None, t, 1e-3, "", [], np.empty(0, dtype=np.intp), np.zeros((0, 3)), tv,  # type: ignore[arg-type]
                              first, t_ns, t0)
        gone = AlignedStreams(None, None, np.empty(0), 1e-3, "", [], np.empty(0, dtype=np.intp), np.zeros((0, 3)),  # type: ignore[arg-type]
                              np.empty(0), first, t_ns, t0)
        want = np.concatenate([tv[lo:hi] for lo, hi in windows])
        assert _same(held.window_times(windows), want) and _same(gone.window_times(windows), want)


def test_group_sums_and_sorted_demeaning_are_bincount_s() -> None:
    from impact.identify.blocked import group_sums, sorted_groups

    rng = np.random.default_rng(10)
    for k, g_n in ((50, 3), (70_000, 600), (200_000, 1), (30_000, 5000)):
        g = np.sort(rng.integers(0, g_n, k)).astype(np.int32)
        w = rng.normal(size=(k, 2)) * 10.0 ** rng.integers(-3, 3, (k, 2))
        assert sorted_groups(g) and not sorted_groups(g[::-1].copy() if k > 1 and g[0] != g[-1] else np.array([1, 0]))
        for block in (1, 7, 1000, 1 << 16):
            counts, s0, s1 = group_sums(g, g_n, None, block) + group_sums(g, g_n, [w[:, 0], w[:, 1]], block)
            assert _same(counts, np.bincount(g, minlength=g_n))
            assert _same(s0, np.bincount(g, weights=w[:, 0], minlength=g_n))
            assert _same(s1, np.bincount(g, weights=w[:, 1], minlength=g_n))
        for got, want in zip(demean_by_group(w.copy(), g, g_n, in_place=True), demean_by_group_plain(w, g, g_n)):
            assert _same(got, want)


@pytest.mark.parametrize("n", [1, 2, 7, 8, 9, 129, 1000, 65_537, 314_159])
def test_pairwise_sums_and_std_by_blocks_are_numpy_s(n: int) -> None:
    from impact.identify.blocked import pairwise_sum, std

    x = np.random.default_rng(n).normal(size=n) * 10.0 ** np.random.default_rng(n + 1).integers(-6, 6, n)
    for leaf in (128, 1000, 1 << 16):
        assert pairwise_sum(lambda a, b: x[a:b], 0, n, leaf) == float(np.add.reduce(x))
        assert std(x, leaf) == float(np.std(x))


def test_fit_statistics_pieces_are_the_plain_expressions() -> None:
    from impact.identify.fit import _minus_product, correlation, depth_trend

    rng = np.random.default_rng(11)
    k = 40_000
    z, zd = rng.uniform(0, 3e-3, k), rng.normal(0, 0.01, k)
    g = np.sort(rng.integers(0, 40, k)).astype(np.int32)
    shift = rng.normal(0, 1e-4, 40)
    f = 900.0 * z + 20.0 * zd + rng.normal(0, 0.1, k)
    X, theta = np.stack([z, zd], axis=1), np.array([901.0, 19.5])
    assert _same(_minus_product(f.copy(), X, theta), f - X @ theta)
    assert correlation(z, zd) == float(np.corrcoef(z, zd)[0, 1])
    depth = z - shift[g]

    def trend_plain(zz: np.ndarray) -> tuple[float, ...]:  # the stacked expressions the trend was written as
        Xd = demean_by_group_plain(np.stack([zz, zz * zz, zd], axis=1), g, 40)[0]
        fd = demean_by_group_plain(f, g, 40)[0]
        th = np.linalg.lstsq(Xd, fd, rcond=None)[0]
        r = fd - Xd @ th
        cov = (r @ r / max(len(f) - 3 - 40, 1)) * np.linalg.pinv(Xd.T @ Xd)
        se2 = float(np.sqrt(max(cov[1, 1], 0.0)))
        zs, zdp = 0.25 * float(zz.max()), 0.9 * float(zz.max())
        return zs, zdp, float(th[0] + 2 * th[1] * zs), float(th[0] + 2 * th[1] * zdp), float(th[1] / se2)

    for got in (depth_trend(depth, zd, f, g, 40), depth_trend(z, zd, f, g, 40, shift=shift)):
        assert got is not None
        assert (got.z_shallow, got.z_deep, got.k_shallow, got.k_deep, got.t_statistic) == trend_plain(depth)


def test_dataset_depths_and_breaks_and_in_place_smoothing_are_the_whole_forms() -> None:
    from impact.identify.result import Dataset
    from impact.identify.smoothing import smooth_pieces, smooth_pieces_in_place
    from impact.identify.timebase import gap_breaks, gap_breaks_plain

    rng = np.random.default_rng(12)
    k = 20_000
    z, g, shift = rng.normal(size=k), np.sort(rng.integers(0, 9, k)), rng.normal(size=9)
    assert _same(Dataset(z, z, z, z, g, None, shift).depths(), z - shift[g])
    t = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, 200_001))
    t[[5, 70_000, 150_000]] += 0.05
    t = np.cumsum(np.diff(np.concatenate([[0.0], t])).clip(min=1e-6))
    for x in (t, t[:1], t[:2], t[:3]):
        for block in (1, 999, 1 << 16):
            assert _same(gap_breaks(x, block), gap_breaks_plain(x))
    x = rng.normal(size=300_000)
    splits = np.sort(rng.choice(np.arange(1, 300_000), 900, replace=False))
    splits = np.concatenate([splits, [splits[0] + 3]])  # a piece shorter than the filter
    splits = np.unique(splits)
    for chunk in (1, 500, 1 << 16):
        y = x.copy()
        smooth_pieces_in_place(y, splits, chunk)
        assert _same(y, smooth_pieces(x, splits))


def test_scan_pieces_by_chunks_are_the_whole_ones() -> None:
    from impact.identify.latency import _GroupBlocks, _run_sums_of_squares, kept_samples
    from impact.identify.projection import along

    rng = np.random.default_rng(13)
    k = 150_000
    group = np.sort(rng.integers(0, 300, k)).astype(np.int32)
    f = rng.normal(size=k)
    starts = np.flatnonzero(np.concatenate([[True], group[1:] != group[:-1]]))
    for chunk in (1, 100, 1 << 16):
        assert _same(_run_sums_of_squares(f, starts, chunk), np.add.reduceat(f * f, starts))
    plain = _GroupBlocks.of(group, f, 300)
    own = f.copy()
    lean = _GroupBlocks.of(group, own, 300, overwrite=True)
    assert plain is not None and lean is not None and lean.fd is own
    assert _same(lean.fd, plain.fd) and _same(lean.c, plain.c)
    t = np.sort(rng.uniform(0, 100, k))
    block = np.minimum((t // 10).astype(np.int32), 9)
    s0, s1 = np.arange(10) * 10.0, np.arange(10) * 10.0 + 9.99
    keep = kept_samples(t, block, s0, s1, 0.02, rows=1000)
    want = (t - 0.02 >= s0[block]) & (t + 0.02 <= s1[block])
    assert keep is not None and _same(keep, want)
    assert kept_samples(t, block, s0 - 1, s1 + 1, 0.02) is None  # all inside: none dropped
    force, n = rng.normal(size=(70_001, 3)), np.array([0.0, 0.6, -0.8])
    assert _same(along(force, n), force @ n)
