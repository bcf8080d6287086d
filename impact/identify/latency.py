"""The delay between the force and the kinematic streams, estimated from the data.

A force stream that lags the motion by ``tau`` (a sensor's filter, a driver that
stamps on receipt: late in its header stamps *and* its log times, so no stamp
reveals it) makes the force seem to lag the motion: fitting ``f(t)`` against
``z(t), zd(t)`` then gives ``d`` low by about ``k tau`` (``f(t) ~ k z(t - tau) +
d zd(t - tau) ~ k z + (d - k tau) zd``). The delay that makes the Kelvin-Voigt
model fit best is found by evaluating the fit's residual with the kinematics
taken ``tau`` earlier, ``f(t) = k z(t - tau) + d zd(t - tau) + c_j`` (one onset
intercept ``c_j`` per contact segment, as in the fit), over a bounded grid
``|tau| <= max_latency``, then refined to sub-sample resolution by golden
section search (scipy's bounded Brent) around the best grid point.

The kinematics are shifted rather than the force: they are smooth, so a
fractional shift by linear interpolation barely filters them, while a shifted
force would be low-pass filtered by an amount that depends on the fraction of a
sample (its noise variance halves at half a sample), which would ripple the
residual curve with the sample period.

Uncertainty of ``tau``: the larger of (a) the curvature of the residual sum of
squares at its minimum, ``var(tau) = 2 sigma^2 / RSS''`` (the Gauss-Newton
variance of a one-parameter nonlinear least squares), and (b) a
leave-one-segment-out jackknife of the estimate (robust to residuals that are
correlated within a segment). It is carried into ``k`` and ``d`` through
``d theta / d tau`` (the fit's slope along the scan).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize_scalar

from impact.errors import FitError
from impact.identify.jackknife import jackknife_batched, rss_theta

DEFAULT_MAX_LATENCY_S = 0.02  # search range +- this (s)


@dataclass(frozen=True)
class ScanData:
    """What the latency scan needs from one fit: the fit's samples and the kinematics around them."""

    t_w: np.ndarray  # (M,) s, times of the window samples (increasing)
    zn_w: np.ndarray  # (M,) m, tool position along n at t_w
    vn_w: np.ndarray  # (M,) m/s, tool velocity along n at t_w
    block_start_s: np.ndarray  # (B,) s, start time of each contiguous block of window samples
    block_end_s: np.ndarray  # (B,) s, its end time
    t: np.ndarray  # (K,) s, times of the fit samples
    f: np.ndarray  # (K,) N, normal force of the fit samples
    group: np.ndarray  # (K,) int, segment of each fit sample
    n_groups: int
    step_s: float  # median sample step of the time base
    block: np.ndarray  # (K,) int, block of each fit sample


@dataclass(frozen=True)
class LatencyEstimate:
    """The delay of the force behind the kinematics that fits best, with its uncertainty."""

    latency_s: float  # s, positive: the force stream lags the motion
    se_s: float  # s, standard error
    se_curvature_s: float
    se_jackknife_s: float
    ci95: tuple[float, float]  # s
    max_latency_s: float  # the search range +- this
    grid_s: np.ndarray  # scanned delays, s
    rmse_grid: np.ndarray  # N, residual RMSE at each
    rmse_best: float  # N
    rmse_zero: float  # N, at no delay
    dtheta_dtau: np.ndarray  # (2,) d[k, d]/d tau, (N/m/s, N s/m/s)
    samples: int


def _segment_sums(zd_: np.ndarray, vd_: np.ndarray, f: np.ndarray, group: np.ndarray, n_groups: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-segment sufficient statistics of the demeaned regression: (G, 2, 2), (G, 2), (G,)."""
    X = np.stack([zd_, vd_], axis=1)
    counts = np.maximum(np.bincount(group, minlength=n_groups).astype(float), 1.0)
    means = np.stack([np.bincount(group, weights=X[:, i], minlength=n_groups) for i in range(2)], axis=1) / counts[:, None]
    fm = np.bincount(group, weights=f, minlength=n_groups) / counts
    Xd = X - means[group]
    fd = f - fm[group]
    A = np.zeros((n_groups, 2, 2))
    b = np.zeros((n_groups, 2))
    for i in range(2):
        b[:, i] = np.bincount(group, weights=Xd[:, i] * fd, minlength=n_groups)
        for j in range(i, 2):
            A[:, i, j] = A[:, j, i] = np.bincount(group, weights=Xd[:, i] * Xd[:, j], minlength=n_groups)
    c = np.bincount(group, weights=fd * fd, minlength=n_groups)
    return A, b, c


def kept_samples(t: np.ndarray, block: np.ndarray, block_start_s: np.ndarray, block_end_s: np.ndarray,
                 max_latency: float, rows: int = 1 << 16) -> np.ndarray | None:
    """The fit samples the scan keeps: at least ``max_latency`` inside their block (``(t - max_latency >=
    start[block]) & (t + max_latency <= end[block])``, one block of rows at a time: the same mask), or None
    for all of them (all inside, or fewer than ten: np.interp clamps at the ends)."""
    keep = np.empty(len(t), dtype=bool)
    for i in range(0, len(t), rows):
        ti, b = t[i:i + rows], block[i:i + rows]
        keep[i:i + rows] = (ti - max_latency >= block_start_s[b]) & (ti + max_latency <= block_end_s[b])
    return None if keep.sum() < 10 or keep.all() else keep


class _Scan:
    """Residual of the onset-corrected fit as a function of the delay ``tau``."""

    def __init__(self, data: ScanData, max_latency: float, consume: bool = False) -> None:
        keep = kept_samples(data.t, data.block, data.block_start_s, data.block_end_s, max_latency)
        self.d = data
        if keep is None:  # the fit's own arrays (read only), not copies of every one of their samples
            self.t, self.f, self.group = data.t, data.f, data.group
        else:
            self.t, self.f, self.group = data.t[keep], data.f[keep], data.group[keep]
        self.n_groups = data.n_groups
        self.present = np.bincount(self.group, minlength=self.n_groups) > 0  # segments with a sample
        # the force demeaned in place when it is a kept copy, or the data's own that the caller gives up
        self._blocks = _GroupBlocks.of(self.group, self.f, self.n_groups, overwrite=consume or keep is not None)
        if self._blocks is not None and keep is not None:
            # the runs' sums read only the blocks' own arrays and the times: the kept copies' memory back
            self.f, self.group = np.empty(0), np.empty(0, dtype=self.group.dtype)

    def sums(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._blocks is not None:
            return self._blocks.sums_by_chunks(lambda a, b: self._shifted(tau, a, b))
        ts = self.t - tau
        z = np.interp(ts, self.d.t_w, self.d.zn_w)
        v = np.interp(ts, self.d.t_w, self.d.vn_w)
        del ts
        return _segment_sums(z, v, self.f, self.group, self.n_groups)

    def _shifted(self, tau: float, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The kinematics along n ``tau`` earlier at the samples ``a .. b`` (every one its own interpolation)."""
        ts = self.t[a:b] - tau
        return np.interp(ts, self.d.t_w, self.d.zn_w), np.interp(ts, self.d.t_w, self.d.vn_w)

    def rss(self, tau: float, weights: np.ndarray | None = None) -> float:
        A, b, c = self.sums(tau)
        if weights is not None:
            A, b, c = A * weights[:, None, None], b * weights[:, None], c * weights
        return rss_theta(A.sum(axis=0), b.sum(axis=0), c.sum())[0]


@dataclass(frozen=True)
class _GroupBlocks:
    """:func:`_segment_sums` for samples whose segments come in contiguous runs (as the fit gives them):
    sums over runs by ``np.add.reduceat`` and the force's part, which the delay does not change, once.
    The scan calls it about fifty times per estimate; ``tests/test_identify_latency.py`` checks it
    equals the plain version."""

    starts: np.ndarray  # first sample of each run
    counts: np.ndarray  # samples per run
    ids: np.ndarray  # segment of each run
    n_groups: int
    fd: np.ndarray  # force less its segment mean
    c: np.ndarray  # (G,) sum of fd^2 per segment

    @staticmethod
    def of(group: np.ndarray, f: np.ndarray, n_groups: int, overwrite: bool = False) -> _GroupBlocks | None:
        """``overwrite``: ``f`` (the caller's own, not read again) holds ``fd``, demeaned in place by chunks
        of whole runs (elementwise: the same bits, no (K,) beside it)."""
        if len(group) == 0:
            return None
        starts = np.flatnonzero(np.concatenate([[True], group[1:] != group[:-1]]))
        ids = group[starts]
        if len(np.unique(ids)) != len(ids):
            return None  # a segment in several runs: the plain version
        counts = np.diff(np.concatenate([starts, [len(group)]]))
        means = np.add.reduceat(f, starts) / counts
        if overwrite:
            for r0, r1 in _run_chunks(starts, len(f)):
                s0, s1 = int(starts[r0]), int(starts[r1]) if r1 < len(starts) else len(f)
                np.subtract(f[s0:s1], np.repeat(means[r0:r1], counts[r0:r1]), out=f[s0:s1])
            fd = f
        else:
            fd = np.repeat(means, counts)
            np.subtract(f, fd, out=fd)  # = f - the repeated means, written into them (elementwise: the same bits)
        c = np.zeros(n_groups)
        c[ids] = _run_sums_of_squares(fd, starts)  # = np.add.reduceat(fd * fd, starts)
        return _GroupBlocks(starts, counts, ids, n_groups, fd, c)

    def sums(self, z: np.ndarray, v: np.ndarray, overwrite: bool = False
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``overwrite``: ``z`` and ``v`` may be demeaned in place (the caller's own temporaries)."""
        # column by column: np.add.reduceat sums each run in order, on one column as on a stacked array,
        # so these are the stacked version's sums (tests/test_identify_latency.py), without the copies;
        # one product at a time, so that at most one temporary as long as the samples is made
        counts, starts, fd = self.counts, self.starts, self.fd
        x0 = np.subtract(z, np.repeat(np.add.reduceat(z, starts) / counts, counts), out=z if overwrite else None)
        x1 = np.subtract(v, np.repeat(np.add.reduceat(v, starts) / counts, counts), out=v if overwrite else None)
        per_run = [np.add.reduceat(a * b, starts) for a, b in ((x0, x0), (x0, x1), (x1, x1), (x0, fd), (x1, fd))]
        return self._assemble(per_run)

    def sums_by_chunks(self, shifted: Callable[[int, int], tuple[np.ndarray, np.ndarray]], chunk: int = 1 << 14
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``sums(*shifted(0, K))``, over chunks of whole runs of about ``chunk`` samples (``shifted(a, b)``:
        z and v of the samples ``a .. b``, the caller's own arrays): each run's sums are its own
        ``np.add.reduceat`` over the same values, so these are the same bits, with temporaries one
        chunk long instead of the samples' length (tests/test_identify_lean.py)."""
        starts, counts, total = self.starts, self.counts, len(self.fd)
        edges = np.unique(np.concatenate([[0], np.searchsorted(starts, np.arange(chunk, total, chunk)), [len(starts)]]))
        parts: list[list[np.ndarray]] = [[] for _ in range(5)]
        for r0, r1 in zip(edges[:-1].tolist(), edges[1:].tolist()):
            s0, s1 = int(starts[r0]), int(starts[r1]) if r1 < len(starts) else total
            z, v = shifted(s0, s1)
            loc, cnt, fd = starts[r0:r1] - s0, counts[r0:r1], self.fd[s0:s1]
            x0 = np.subtract(z, np.repeat(np.add.reduceat(z, loc) / cnt, cnt), out=z)
            x1 = np.subtract(v, np.repeat(np.add.reduceat(v, loc) / cnt, cnt), out=v)
            for k, (a, b) in enumerate(((x0, x0), (x0, x1), (x1, x1), (x0, fd), (x1, fd))):
                parts[k].append(np.add.reduceat(a * b, loc))
        return self._assemble([np.concatenate(p) for p in parts])

    def _assemble(self, per_run: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The per-segment (G, 2, 2), (G, 2) sums from the runs' five sums, and the force's (G,)."""
        A = np.zeros((self.n_groups, 2, 2))
        b = np.zeros((self.n_groups, 2))
        A[self.ids, 0, 0], A[self.ids, 0, 1], A[self.ids, 1, 1] = per_run[0], per_run[1], per_run[2]
        A[self.ids, 1, 0] = per_run[1]
        b[self.ids, 0], b[self.ids, 1] = per_run[3], per_run[4]
        return A, b, self.c


def _run_chunks(starts: np.ndarray, total: int, chunk: int = 1 << 16) -> list[tuple[int, int]]:
    """Ranges of runs ``r0 .. r1`` (run ``i`` starts at ``starts[i]``) of about ``chunk`` samples each."""
    edges = np.unique(np.concatenate([[0], np.searchsorted(starts, np.arange(chunk, total, chunk)), [len(starts)]]))
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def _run_sums_of_squares(x: np.ndarray, starts: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
    """``np.add.reduceat(x * x, starts)`` over chunks of whole runs (each run's sum its own reduction over the
    same products: the same bits, the squares one chunk long)."""
    parts = []
    for r0, r1 in _run_chunks(starts, len(x), chunk):
        s0, s1 = int(starts[r0]), int(starts[r1]) if r1 < len(starts) else len(x)
        part = x[s0:s1]
        parts.append(np.add.reduceat(part * part, starts[r0:r1] - s0))
    return np.concatenate(parts) if parts else np.empty(0)


def _refine(fun: Callable[[float], float], grid: np.ndarray, values: np.ndarray) -> tuple[float, int]:
    """Sub-sample minimum of ``fun`` around the best grid point (golden section / Brent, bounded)."""
    i = int(np.argmin(values))
    lo = grid[max(i - 1, 0)]
    hi = grid[min(i + 1, len(grid) - 1)]
    if hi <= lo:
        return float(grid[i]), i
    r = minimize_scalar(fun, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    best = float(r.x) if r.fun <= values[i] else float(grid[i])
    return best, i


def estimate_latency(data: ScanData, max_latency: float = DEFAULT_MAX_LATENCY_S,
                     local: float | None = None, consume: bool = False) -> LatencyEstimate:
    """The delay in ``[-max_latency, max_latency]`` that minimises the fit residual (FitError at the edge);
    with ``local``, the best within ``+-local`` of zero only (a refinement after a delay was removed).
    ``consume``: ``data.f`` is not read again by the caller (the scan demeans it in place)."""
    scan = _Scan(data, max_latency, consume)
    step = min(max(data.step_s / 2.0, 1e-4), 1e-3, max_latency / 4.0)
    span = max_latency if local is None else min(local, max_latency)
    n_grid = int(np.ceil(span / step))
    grid = np.linspace(-span, span, 2 * n_grid + 1)
    # each grid point's sums written into the stacks the jackknife reads (no list of them beside the stacks;
    # a point's (G, 2, 2) slice is C-ordered like a fresh array: the same sums over it)
    A_g = np.empty((len(grid), scan.n_groups, 2, 2))  # (grid, G, 2, 2)
    b_g = np.empty((len(grid), scan.n_groups, 2))
    c_g = np.empty((len(grid), scan.n_groups))
    for i, tau in enumerate(grid):
        A_g[i], b_g[i], c_g[i] = scan.sums(float(tau))
    rss = np.array([rss_theta(A_g[i].sum(0), b_g[i].sum(0), c_g[i].sum())[0] for i in range(len(grid))])
    K = len(scan.t)
    i_best = int(np.argmin(rss))
    dof = max(K - 2 - scan.n_groups, 1)
    rmse_grid = np.sqrt(np.maximum(rss, 0.0) / K)
    if local is None and i_best in (0, len(grid) - 1):
        inner = rss[1:-1].min() if len(grid) > 2 else rss[i_best]
        # a minimum at the edge only counts when it is clearly lower than anything inside
        if inner - rss[i_best] > 4.0 * rss[i_best] / dof:
            side = "lags" if i_best else "leads"
            raise FitError(
                f"the force seems to lag the motion by more than the latency search range allows: the fit residual "
                f"keeps falling up to the edge of the range (+-{max_latency * 1e3:g} ms; RMSE {rmse_grid[i_best]:.3g} N "
                f"there, {rmse_grid[len(grid) // 2]:.3g} N at no delay; the force {side} the motion). Give the delay "
                "with --clock-offset SECONDS, or widen the search with --max-latency SECONDS"
            )
    best, _ = _refine(scan.rss, grid, rss)
    rss_best = scan.rss(best)
    sigma2 = rss_best / dof
    # curvature of RSS at the minimum (central second difference over about a sample)
    h = max(step, 1e-4)
    r_m, r_p = scan.rss(best - h), scan.rss(best + h)
    curv = (r_p - 2.0 * rss_best + r_m) / h**2
    se_curv = float(np.sqrt(2.0 * sigma2 / curv)) if curv > 0 else float("inf")
    # leave-one-segment-out jackknife on the grid (then refined the same way)
    present = scan.present
    jack: list[float] = []
    # the jackknife looks near the estimate only (a leave-one-out curve can be flat far from it)
    near = np.abs(grid - best) <= max(4.0 * step, 5.0 * se_curv if np.isfinite(se_curv) else 0.0, 1e-3)
    if present.sum() >= 3 and near.sum() >= 3:
        jack = jackknife_batched(grid[near], A_g[near], b_g[near], c_g[near], np.flatnonzero(present))
    if jack:
        m = len(jack)
        se_jack = float(np.sqrt((m - 1) / m * np.sum((np.array(jack) - np.mean(jack)) ** 2)))
    else:
        se_jack = 0.0
    se = max(se_curv, se_jack)
    # slope of [k, d] along the scan: the latency's effect on the parameters
    A_m, b_m, _ = scan.sums(best - h)
    A_p, b_p, _ = scan.sums(best + h)
    th_m = rss_theta(A_m.sum(0), b_m.sum(0), 0.0)[1]
    th_p = rss_theta(A_p.sum(0), b_p.sum(0), 0.0)[1]
    dtheta = (th_p - th_m) / (2.0 * h)
    i0 = len(grid) // 2
    return LatencyEstimate(
        latency_s=best, se_s=se, se_curvature_s=se_curv, se_jackknife_s=se_jack,
        ci95=(best - 1.96 * se, best + 1.96 * se), max_latency_s=max_latency, grid_s=grid, rmse_grid=rmse_grid,
        rmse_best=float(np.sqrt(max(rss_best, 0.0) / K)), rmse_zero=float(rmse_grid[i0]), dtheta_dtau=dtheta,
        samples=K,
    )


def replace_latency(est: LatencyEstimate, total_s: float) -> LatencyEstimate:
    """``est`` (a scan of what remained after removing an earlier estimate) as the total delay ``total_s``."""
    shift = total_s - est.latency_s
    return replace(est, latency_s=total_s, ci95=(est.ci95[0] + shift, est.ci95[1] + shift), grid_s=est.grid_s + shift)


def other_minima(est: LatencyEstimate, tolerance: float = 0.03) -> list[float]:
    """Other local minima of the residual curve whose RMSE is within ``tolerance`` of the best (s):
    a delay of a few samples can fit about as well as its mirror image when the contacts are short."""
    r = est.rmse_grid
    out = []
    for i in range(1, len(r) - 1):
        if r[i] <= r[i - 1] and r[i] <= r[i + 1] and r[i] <= (1 + tolerance) * est.rmse_best:
            if abs(est.grid_s[i] - est.latency_s) > 2.0 * (est.grid_s[1] - est.grid_s[0]):
                out.append(float(est.grid_s[i]))
    return out
