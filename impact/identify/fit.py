"""Least-squares identification of the Kelvin-Voigt parameters, batch and recursive.

Model: ``f = k z + d zd`` (spec: ``k, d`` positive; the paper's ``alpha = -k``,
``beta = -d``). With ``S = [s_1 .. s_K]``, ``s_i = [z_i, zd_i]`` and ``F = [f_1 .. f_K]``:

- batch, regularised (eq. 18): ``[k, d] = F S^T (S S^T + lambda I)^-1``;
- recursive (eqs. 20-22): ``(S S^T)_i = (S S^T)_{i-1} + s_i s_i^T``,
  ``(F S^T)_i = (F S^T)_{i-1} + f_i s_i^T``, ``E_i = (F S^T)_i ((S S^T)_i + lambda I)^-1``;
  the same ``lambda`` makes ``E_i`` equal the batch fit of the first ``i`` samples.

Statistics treat each contact segment's onset as estimated too (one intercept
per segment, removed by demeaning within segments: Frisch-Waugh-Lovell), and
use the larger of the ordinary and the Newey-West (autocorrelation-robust)
standard errors for the 95 % intervals.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import stdtrit

from impact.identify.blocked import group_sums, sorted_groups

DEFAULT_REGULARIZATION = 1e-9  # lambda, in the units of S S^T (m^2, m^2/s, m^2/s^2): negligible bias


def batch_fit(z: np.ndarray, zd: np.ndarray, f: np.ndarray, regularization: float = DEFAULT_REGULARIZATION) -> np.ndarray:
    """``[k, d]`` from eq. 18: ``F S^T (S S^T + lambda I)^-1``."""
    S = np.vstack([z, zd])  # 2 x K
    F = np.asarray(f, dtype=float)[None, :]  # 1 x K
    gram = S @ S.T + regularization * np.eye(2)
    return np.linalg.solve(gram.T, (F @ S.T).ravel())  # gram is symmetric: E = FS^T gram^-1


_Sums = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # running a, b, c, p, q of eqs. 20, 21


class RecursiveLeastSquares:
    """Eqs. 20-22: constant memory (two 2x2/1x2 sums), the batch estimate at every step."""

    def __init__(self, regularization: float = DEFAULT_REGULARIZATION) -> None:
        self.regularization = float(regularization)
        self.SS = np.zeros((2, 2))  # (S S^T)_i
        self.FS = np.zeros(2)  # (F S^T)_i
        self.count = 0

    def update(self, z: float, zd: float, f: float) -> np.ndarray:
        """Add one sample (eqs. 20, 21) and return ``[k, d]`` (eq. 22)."""
        s = np.array([z, zd], dtype=float)
        self.SS += np.outer(s, s)  # eq. 20
        self.FS += f * s  # eq. 21
        self.count += 1
        return self.estimate

    def _running_sums(self, z: np.ndarray, zd: np.ndarray, f: np.ndarray, chunk: int
                      ) -> Iterator[tuple[slice, _Sums]]:
        """Eqs. 20, 21 chunk by chunk: each chunk's slice and its running sums (a, b, c, p, q), the
        sums of the samples so far carried into ``SS`` and ``FS`` after each chunk."""
        z, zd, f = (np.asarray(v, dtype=float) for v in (z, zd, f))
        for start in range(0, len(z), chunk):
            sl = slice(start, start + chunk)
            a = self.SS[0, 0] + np.cumsum(z[sl] * z[sl])
            b = self.SS[0, 1] + np.cumsum(z[sl] * zd[sl])
            c = self.SS[1, 1] + np.cumsum(zd[sl] * zd[sl])
            p = self.FS[0] + np.cumsum(f[sl] * z[sl])
            q = self.FS[1] + np.cumsum(f[sl] * zd[sl])
            yield sl, (a, b, c, p, q)
            self.SS = np.array([[a[-1], b[-1]], [b[-1], c[-1]]])
            self.FS = np.array([p[-1], q[-1]])
            self.count += len(a)

    def update_many(self, z: np.ndarray, zd: np.ndarray, f: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Add samples in order; ``(K, 2)`` estimates after each one (vectorised eqs. 20-22)."""
        out = np.empty((len(z), 2))
        for sl, sums in self._running_sums(z, zd, f, chunk):
            a, b, c, p, q = sums
            out[sl] = _solve2(a, b, c, p, q, self.regularization)
        return out

    def update_last(self, z: np.ndarray, zd: np.ndarray, f: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """``update_many(z, zd, f, chunk)[-1]``: the same sums chunk by chunk, without the (K, 2) trace
        (eq. 22 is elementwise: solved for the last sample alone, the same bits)."""
        last = self.estimate
        for _, sums in self._running_sums(z, zd, f, chunk):
            a, b, c, p, q = (x[-1:] for x in sums)
            last = _solve2(a, b, c, p, q, self.regularization)[-1]
        return np.asarray(last)

    @property
    def estimate(self) -> np.ndarray:
        """``[k, d]`` from the sums so far (eq. 22)."""
        SS, FS, lam = self.SS, self.FS, self.regularization
        return _solve2(SS[0, 0], SS[0, 1], SS[1, 1], FS[0], FS[1], lam)


def _solve2(a: np.ndarray, b: np.ndarray, c: np.ndarray, p: np.ndarray, q: np.ndarray, lam: float) -> np.ndarray:
    """``[p, q] [[a, b], [b, c]] + lam I)^-1`` for arrays of symmetric 2x2 systems."""
    a = np.asarray(a, dtype=float) + lam
    c = np.asarray(c, dtype=float) + lam
    det = a * c - np.asarray(b) * b
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (c * p - b * q) / det
        d = (a * q - b * p) / det
    return np.stack([k, d], axis=-1)


@dataclass
class FitStatistics:
    """Fit quality and uncertainty of ``k`` and ``d``."""

    samples: int
    segments: int
    rmse: float  # N
    r2: float
    stiffness_se: float  # N/m
    damping_se: float  # N s/m
    stiffness_ci95: tuple[float, float]
    damping_ci95: tuple[float, float]
    condition_number: float  # of the column-scaled S S^T (dimensionless)
    condition_number_raw: float  # of S S^T as is (mixed units)
    correlation_z_zd: float
    se_method: str
    warnings: list[str] = field(default_factory=list)


def _newey_west(X: np.ndarray, u: np.ndarray, lags: int, overwrite: bool = False) -> np.ndarray:
    """HAC estimate of ``sum_t sum_s x_t u_t u_s x_s^T`` with Bartlett weights (``overwrite``: ``X``, the
    caller's own and not read again, holds the products ``x_t u_t``: the same values, no (K, 2) beside it)."""
    g = np.multiply(X, u[:, None], out=X if overwrite else None)
    S = g.T @ g
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        G = g[lag:].T @ g[:-lag]
        S += w * (G + G.T)
    return np.asarray(S)


def demean_by_group(values: np.ndarray, groups: np.ndarray, n_groups: int, in_place: bool = False,
                    block: int = 1 << 14) -> tuple[np.ndarray, np.ndarray]:
    """Values minus their group means, and the group means (``values`` may be 2-D, rows = samples;
    ``in_place``: ``values``, a C-ordered float array the caller owns, is overwritten and returned;
    the means gathered ``block`` rows at a time)."""
    v2 = values.reshape(len(values), -1)
    if sorted_groups(groups):  # (as the fit's samples come) by ranges of whole groups: the same sums
        counts = group_sums(groups, n_groups, None, block)[0].astype(float)
        means: np.ndarray = np.stack(group_sums(groups, n_groups, [v2[:, j] for j in range(v2.shape[1])], block), axis=1)
    else:
        counts = np.bincount(groups, minlength=n_groups).astype(float)
        means = np.stack([np.bincount(groups, weights=v2[:, j], minlength=n_groups) for j in range(v2.shape[1])], axis=1)
    means /= np.maximum(counts, 1.0)[:, None]
    # column by column, one block of gathered means at a time (elementwise: the same bits as
    # demean_by_group_plain's v2 - means[groups]); the means are all taken before any value changes
    out = v2 if in_place and values.flags.c_contiguous and values.dtype == np.float64 else np.empty(v2.shape)
    for j in range(v2.shape[1]):
        for i in range(0, len(v2), block):
            rows = slice(i, i + block)
            np.subtract(v2[rows, j], means[groups[rows], j], out=out[rows, j])
    return out.reshape(values.shape), means.reshape((n_groups, *values.shape[1:]))


def demean_by_group_plain(values: np.ndarray, groups: np.ndarray, n_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`demean_by_group` with the means gathered for every column at once (the reference, for the tests)."""
    counts = np.bincount(groups, minlength=n_groups).astype(float)
    v2 = values.reshape(len(values), -1)
    means: np.ndarray = np.stack([np.bincount(groups, weights=v2[:, j], minlength=n_groups) for j in range(v2.shape[1])], axis=1)
    means /= np.maximum(counts, 1.0)[:, None]
    return (v2 - means[groups]).reshape(values.shape), means.reshape((n_groups, *values.shape[1:]))


def onset_corrections(z: np.ndarray, zd: np.ndarray, f: np.ndarray, groups: np.ndarray,
                      n_groups: int, stacked: np.ndarray | None = None, own_f: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``[k, d]`` with one intercept per segment, and each segment's intercept ``c_j`` (N).

    ``f = k z + d zd + c_j``: the force at ``z = 0`` of segment ``j``; shifting that
    segment's ``z`` by ``c_j / k`` moves its reference onto the true contact onset.
    ``stacked``: a C-ordered (K, 2) float array whose columns are ``z`` and ``zd`` (the caller's,
    overwritten): used as the stack, not copied (the same values as ``np.stack([z, zd], axis=1)``).
    ``own_f``: ``f`` (a C-ordered float array the caller does not read again) is demeaned in place.
    """
    X = stacked if stacked is not None else np.stack([z, zd], axis=1)
    Xd, Xm = demean_by_group(X, groups, n_groups, in_place=True)  # X is not read again
    del X
    fd, fm = demean_by_group(f, groups, n_groups, in_place=own_f)
    theta = np.linalg.lstsq(Xd, fd, rcond=None)[0]
    c = fm.ravel() - Xm @ theta
    return theta, c


def fit_statistics(z: np.ndarray, zd: np.ndarray, f: np.ndarray, theta: np.ndarray, groups: np.ndarray,
                   n_groups: int, onset_estimated: bool = True) -> FitStatistics:
    """Quality and 95 % intervals of ``theta = [k, d]`` fitted to ``f = k z + d zd``."""
    K = len(f)
    # the squared deviations in their own array (= ((f - f.mean()) ** 2).sum(): a square is x * x), before the
    # regressors; the residual written into the fitted force (= f - X @ theta, elementwise)
    dev = f - f.mean()
    tss = float(np.multiply(dev, dev, out=dev).sum())
    del dev
    X = np.stack([z, zd], axis=1)
    resid = _minus_product(np.array(f, dtype=float), X, theta)  # = f - X @ theta
    rss = float(resid @ resid)
    n_params = 2 + (n_groups if onset_estimated else 0)
    dof = max(K - n_params, 1)
    sigma2 = rss / dof
    raw = X.T @ X
    # demeaned in place (the raw arrays are not read again): the same values as fresh copies
    Xd = demean_by_group(X, groups, n_groups, in_place=True)[0] if onset_estimated else X
    rd = demean_by_group(resid, groups, n_groups, in_place=True)[0] if onset_estimated else resid
    del X, resid
    XtX = Xd.T @ Xd
    XtX_inv = np.linalg.pinv(XtX)
    cov_ols = sigma2 * XtX_inv
    lags = int(np.ceil(4.0 * (K / 100.0) ** (2.0 / 9.0)))
    cov_hac = XtX_inv @ _newey_west(Xd, rd, lags, overwrite=True) @ XtX_inv * (K / dof)  # Xd not read again
    del Xd, rd
    se_ols = np.sqrt(np.maximum(np.diag(cov_ols), 0.0))
    se_hac = np.sqrt(np.maximum(np.diag(cov_hac), 0.0))
    se = np.maximum(se_ols, se_hac)
    method = "newey-west" if np.any(se_hac > se_ols) else "ols"
    tq = float(stdtrit(dof, 0.975))  # Student t quantile
    scale = np.sqrt(np.diag(raw))
    scaled = raw / np.outer(scale, scale) if np.all(scale > 0) else raw
    ev = np.linalg.eigvalsh(scaled)
    ev_raw = np.linalg.eigvalsh(raw)
    cond = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    cond_raw = float(ev_raw[-1] / ev_raw[0]) if ev_raw[0] > 0 else float("inf")
    corr = correlation(z, zd) if K > 2 and np.std(z) > 0 and np.std(zd) > 0 else float("nan")
    k, d = float(theta[0]), float(theta[1])
    out = FitStatistics(
        samples=K, segments=n_groups, rmse=float(np.sqrt(rss / K)), r2=1.0 - rss / tss if tss > 0 else float("nan"),
        stiffness_se=float(se[0]), damping_se=float(se[1]),
        stiffness_ci95=(k - tq * float(se[0]), k + tq * float(se[0])),
        damping_ci95=(d - tq * float(se[1]), d + tq * float(se[1])),
        condition_number=cond, condition_number_raw=cond_raw, correlation_z_zd=corr, se_method=method,
    )
    out.warnings.extend(identifiability_warnings(out, k, d, zd))
    return out


def _minus_product(y: np.ndarray, X: np.ndarray, theta: np.ndarray, block: int = 1 << 14) -> np.ndarray:
    """``y - X @ theta`` written into ``y`` (the caller's own), one block of rows at a time."""
    for i in range(0, len(y), block):
        np.subtract(y[i:i + block], X[i:i + block] @ theta, out=y[i:i + block])
    return y


def correlation(z: np.ndarray, zd: np.ndarray) -> float:
    """``np.corrcoef(z, zd)[0, 1]`` by numpy's own steps (np.cov's: row means, deviations, their products,
    scaled; then corrcoef's division by the deviations, clipped) on one (2, K) array: np.cov works on a stack of
    copies of both made beside their own copies."""
    X = np.empty((2, len(z)))
    X[0], X[1] = z, zd
    avg = X.mean(axis=1)
    X -= avg[:, None]
    c = np.dot(X, X.T.conj())
    del X
    c *= np.true_divide(1, len(z) - 1)
    stddev = np.sqrt(np.diag(c).real)
    c /= stddev[:, None]
    c /= stddev[None, :]
    np.clip(c.real, -1, 1, out=c.real)
    return float(c[0, 1])


def identifiability_warnings(s: FitStatistics, k: float, d: float, zd: np.ndarray) -> list[str]:
    """Say when the data cannot pin a parameter down, or the model explains them poorly."""
    warnings = []
    if not np.isfinite(s.condition_number) or s.condition_number > 1e4:
        warnings.append(
            f"z and zd are nearly collinear (scaled condition number {s.condition_number:.3g}): "
            "k and d cannot be told apart; excite the contact with varied depths and speeds"
        )
    if float(np.std(zd)) < 1e-3 or not np.isfinite(s.damping_se) or s.damping_se > max(0.25 * abs(d), 0.5):
        warnings.append(
            f"damping is poorly identified (d = {d:.4g} +- {s.damping_se:.3g} N s/m, zd spread {np.std(zd):.3g} m/s): "
            "the data hold little velocity excitation; add impacts or faster penetrations"
        )
    if np.isfinite(s.stiffness_se) and s.stiffness_se > 0.1 * max(abs(k), 1e-9):
        warnings.append(f"stiffness is poorly identified (k = {k:.4g} +- {s.stiffness_se:.3g} N/m)")
    if np.isfinite(s.r2) and s.r2 < 0.9:
        warnings.append(
            f"the linear model f = k z + d zd explains only {100 * s.r2:.1f} % of the force variance "
            f"(RMSE {s.rmse:.3g} N): the material may be nonlinear, or the normal, sign or timing is off"
        )
    return warnings


@dataclass
class SegmentFit:
    index: int
    start_s: float
    samples: int
    stiffness: float
    damping: float
    peak_penetration: float
    peak_force: float
    onset_correction_m: float


def per_segment(z: np.ndarray, zd: np.ndarray, f: np.ndarray, groups: np.ndarray, n_groups: int,
                regularization: float) -> list[tuple[int, float, float]]:
    """``(samples, k, d)`` of each segment fitted alone (eq. 18)."""
    out = []
    order = np.argsort(groups, kind="stable")
    bounds = np.searchsorted(groups[order], np.arange(n_groups + 1))
    for j in range(n_groups):
        idx = order[bounds[j]:bounds[j + 1]]
        if len(idx) < 3:
            out.append((len(idx), float("nan"), float("nan")))
            continue
        k, d = batch_fit(z[idx], zd[idx], f[idx], regularization)
        out.append((len(idx), float(k), float(d)))
    return out


def widen(s: FitStatistics, k: float, d: float, extra_se: np.ndarray) -> FitStatistics:
    """``s`` with ``extra_se`` (N/m, N s/m) added in quadrature to the standard errors of ``k`` and ``d``
    (an independent source of uncertainty, e.g. an estimated delay), intervals recomputed."""
    tq = float(stdtrit(max(s.samples - 2 - s.segments, 1), 0.975))
    se_k = float(np.hypot(s.stiffness_se, extra_se[0]))
    se_d = float(np.hypot(s.damping_se, extra_se[1]))
    return replace(s, stiffness_se=se_k, damping_se=se_d, stiffness_ci95=(k - tq * se_k, k + tq * se_k),
                   damping_ci95=(d - tq * se_d, d + tq * se_d), se_method=s.se_method + "+latency",
                   warnings=list(s.warnings))


@dataclass(frozen=True)
class DepthTrend:
    """How the stiffness changes with depth: ``f = k1 z + k2 z^2 + d zd + c_j``, tangent ``k1 + 2 k2 z``."""

    z_shallow: float  # m
    z_deep: float  # m
    k_shallow: float  # N/m, tangent stiffness at z_shallow
    k_deep: float  # N/m, at z_deep
    t_statistic: float  # of k2 (ordinary least squares)
    significant: bool  # |t| > 3


def depth_trend(z: np.ndarray, zd: np.ndarray, f: np.ndarray, groups: np.ndarray, n_groups: int,
                shift: np.ndarray | None = None) -> DepthTrend | None:
    """Tangent stiffness at a quarter and at nine tenths of the deepest penetration, from a quadratic fit.
    ``shift``: the penetrations are ``z - shift[groups]``, made in the regressors' first column (the same
    values as given as ``z``); the regressors are written column by column, the residual into the demeaned
    force (each element its own: the same bits as the stacked expressions, tests/test_identify_lean.py)."""
    X = np.empty((len(z), 3))
    depth = X[:, 0]
    if shift is None:
        depth[:] = z
    else:
        for i in range(0, len(z), 1 << 16):  # = z - shift[groups], one block of gathered shifts at a time
            np.subtract(z[i:i + (1 << 16)], shift[groups[i:i + (1 << 16)]], out=depth[i:i + (1 << 16)])
    if len(z) < 20 or not np.isfinite(depth).all() or depth.max() <= 0:
        return None
    zmax = float(depth.max())
    np.multiply(depth, depth, out=X[:, 1])
    X[:, 2] = zd  # = np.stack([z, z * z, zd], axis=1)
    del depth
    Xd = demean_by_group(X, groups, n_groups, in_place=True)[0]
    fd = demean_by_group(f, groups, n_groups)[0]
    theta, *_ = np.linalg.lstsq(Xd, fd, rcond=None)
    r = _minus_product(fd, Xd, theta)  # = fd - Xd @ theta, into fd
    dof = max(len(f) - 3 - n_groups, 1)
    cov = (r @ r / dof) * np.linalg.pinv(Xd.T @ Xd)
    se2 = float(np.sqrt(max(cov[1, 1], 0.0)))
    t2 = float(theta[1] / se2) if se2 > 0 else 0.0
    zs, zdp = 0.25 * zmax, 0.9 * zmax
    return DepthTrend(zs, zdp, float(theta[0] + 2 * theta[1] * zs), float(theta[0] + 2 * theta[1] * zdp), t2,
                      abs(t2) > 3.0)


@dataclass(frozen=True)
class UpperBound:
    """A stiffness whose force ``k_up z + d zd`` bounds the observed force from above (over the observed depths)."""

    stiffness: float  # N/m
    damping: float  # N s/m (the fit's)
    quantile: float  # share of the samples (z >= min_depth) below the bound
    min_depth: float  # m, samples shallower than this do not set the bound
    max_depth: float  # m, the deepest observed


def upper_bound(z: np.ndarray, zd: np.ndarray, f: np.ndarray, k: float, d: float, noise: float,
                quantile: float = 0.99) -> UpperBound | None:
    """``k_up``: the ``quantile`` of ``(f - d zd - 2 noise) / z`` over the samples deeper than a fifth of the
    deepest (shallower ones divide the noise by a small ``z``), at least ``k``."""
    if len(z) < 10 or z.max() <= 0:
        return None
    zmin = 0.2 * float(z.max())
    sel = z >= zmin
    if sel.sum() < 5:
        return None
    ratio = (f[sel] - d * zd[sel] - 2.0 * noise) / z[sel]
    k_up = max(float(np.quantile(ratio, quantile, method="higher")), float(k))
    return UpperBound(k_up, float(d), quantile, zmin, float(z.max()))


@dataclass(frozen=True)
class PhaseFit:
    """The fit of the loading (zd > 0) or the unloading (zd < 0) samples alone."""

    phase: str  # "loading" | "unloading"
    samples: int
    stiffness: float  # N/m
    damping: float  # N s/m


def phase_fits(z: np.ndarray, zd: np.ndarray, f: np.ndarray, regularization: float = DEFAULT_REGULARIZATION,
               dead_band: float = 0.1) -> list[PhaseFit]:
    """Loading and unloading fitted apart (eq. 18 on each): a hysteresis shows as two stiffnesses.
    Samples with ``|zd|`` under ``dead_band`` x the largest ``|zd|`` (holds) belong to neither."""
    if len(zd) == 0:
        return []
    top = float(np.max(np.abs(zd)))
    out = []
    for name, sel in (("loading", zd > dead_band * top), ("unloading", zd < -dead_band * top)):
        if sel.sum() >= 20:
            k, d = batch_fit(z[sel], zd[sel], f[sel], regularization)
            out.append(PhaseFit(name, int(sel.sum()), float(k), float(d)))
    return out
