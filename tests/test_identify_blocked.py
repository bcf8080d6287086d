"""The memory-lean forms of identify's whole-stream steps give the same bits as the whole-array
expressions they replace (impact.identify.blocked; contact._dilate, contact.noise_std,
onsets._collect, projection._displacements, timebase.resample's gap mask)."""
from __future__ import annotations

import numpy as np
import pytest

from impact.identify import blocked, contact, onsets, projection, timebase
from impact.identify.projection import Projection


def _force(n: int, seed: int) -> np.ndarray:
    """A force stream with free motion, contacts and a few exact zeros, large enough for several blocks."""
    rng = np.random.default_rng(seed)
    f = rng.normal(0.0, 0.3, (n, 3)) + np.array([0.4, -0.2, 0.8])
    for start in rng.integers(0, n - 3000, 12):
        f[start:start + 2500] += rng.normal(0, 1, 3) * 20 * np.sin(np.linspace(0, np.pi, 2500))[:, None]
    f[rng.integers(0, n, 50)] = 0.0
    return f


def _same(a: np.ndarray, b: np.ndarray) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [1, 7, blocked.BLOCK_ROWS, blocked.BLOCK_ROWS + 1, 3 * blocked.BLOCK_ROWS + 123])
def test_reductions_by_blocks_are_the_whole_array_ones(n):
    f = _force(max(n, 3001), n)[:n]
    b = np.array([0.41, -0.19, 0.83])
    _same(blocked.row_norms(f), np.linalg.norm(f, axis=1))
    _same(blocked.row_norms(f, b), np.linalg.norm(f - b, axis=1))
    rng = np.random.default_rng(n)
    for mask in (np.ones(n, bool), rng.random(n) < 0.7, np.arange(n) >= n - 1):
        _same(blocked.masked_mean(f, mask), f[mask].mean(axis=0))
        _same(blocked.masked_std(f, mask), f[mask].std(axis=0))
    g = f.copy()
    g[rng.integers(0, n, max(1, n // 100))] = np.nan
    g[0, 1] = -np.inf if n > 1 else g[0, 1]
    finite = np.isfinite(g)
    _same(np.float64(blocked.largest_finite_abs(g)), np.float64(np.abs(np.where(finite, g, 0.0)).max()))
    assert blocked.largest_finite_abs(np.full((5, 7), np.nan)) == 0.0


def test_noise_std_by_columns_is_the_median_along_axis_0():
    f = _force(200_001, 3)
    diff = np.diff(f, axis=0)
    whole = 1.4826 * np.median(np.abs(diff - np.median(diff, axis=0)), axis=0) / np.sqrt(2.0)
    _same(contact.noise_std(f), whole)


@pytest.mark.parametrize("seed", range(6))
def test_dilation_by_runs_is_the_window_count(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 300_000))
    mask = rng.random(n) < rng.choice([0.001, 0.05, 0.5, 0.99])
    mask[:3] = seed % 2 == 0
    mask[-3:] = seed % 3 == 0
    for width in (0, 1, 20, 1000):
        _same(contact._dilate(mask, width), contact._dilate_plain(mask, width))
    short = mask[:301]  # shorter than the window: both take np.convolve's way
    for width in (150, 151, 400):
        _same(contact._dilate(short, width), contact._dilate_plain(short, width))
    _same(contact._dilate(np.zeros(n, bool), 20), contact._dilate_plain(np.zeros(n, bool), 20))


def test_outside_mask_by_blocks_is_the_whole_one():
    rng = np.random.default_rng(5)
    t_src = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 300_000))
    t_src[100_000:] += 0.2  # a gap
    t_dst = np.concatenate([[t_src[0] - 1e-3], np.sort(rng.uniform(t_src[0] - 0.01, t_src[-1] + 0.01, 200_000)),
                            t_src[99_990:100_010]])
    idx = np.searchsorted(t_src, t_dst, side="right")
    lo, hi = np.clip(idx - 1, 0, len(t_src) - 1), np.clip(idx, 0, len(t_src) - 1)
    exact = t_src[lo] == t_dst
    whole = (t_dst < t_src[0]) | (t_dst > t_src[-1]) | ((t_src[hi] - t_src[lo] > 5e-3) & ~exact)
    _same(timebase._outside(t_src, t_dst, 5e-3), whole)
    _same(timebase._outside(t_src, t_dst, 5e-3, block=977), whole)


def test_collected_samples_and_displacements_are_the_concatenations():
    rng = np.random.default_rng(2)
    w = 50_000
    pos, vel = rng.normal(size=(w, 3)), rng.normal(size=(w, 3))
    n = np.array([0.0, 0.6, -0.8])
    proj = Projection(pos @ n, vel @ n, n, "", float("nan"), 1, "", rng.normal(size=w))
    spans = [(10, 900), (1000, 1001), (2000, 30_000), (30_500, 49_999)]
    segs = [onsets.Segment(a, b, 0, float(rng.normal())) for a, b in spans]
    shift = rng.normal(size=len(spans)) * 1e-3
    t_w = np.cumsum(np.full(w, 1e-3))
    got, want = onsets._collect(segs, spans, shift, proj, t_w), onsets.collect_plain(segs, spans, shift, proj, t_w)
    for name in ("z", "zd", "f", "t", "group", "local"):
        _same(getattr(got, name), getattr(want, name))
    _same(projection._displacements(pos, spans), np.concatenate([pos[a:b] - pos[a] for a, b in spans]))
