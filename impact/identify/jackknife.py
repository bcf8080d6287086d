"""The leave-one-segment-out jackknife of the delay scan (:mod:`impact.identify.latency`), plain and batched.

For each segment ``j`` present, the residual sum of squares of the fit without it is evaluated at the
grid points near the estimate, and the vertex of the parabola through its lowest point is kept.

:func:`jackknife_plain` is the reference: one masked sum and one 2x2 solve per (segment, grid point),
about ten thousand Python-level calls on a 10-minute log. :func:`jackknife_batched` is its speed twin:
the masked sums of a block of segments at once (the same products and additions in the same order:
numpy sums over a leading axis row by row, and a trailing contiguous axis pairwise, in both), the 2x2 systems of the block in one batched ``solve`` (the same LAPACK call per system), and the
residual ``c - b . theta`` per system as in the plain version. ``tests/test_identify_latency.py``
checks the two agree bit for bit.
"""
from __future__ import annotations

import numpy as np

BLOCK_BYTES = 2 << 20  # masked sums of one block of segments (bounds the scratch memory; any size, same bits)


def rss_theta(A: np.ndarray, b: np.ndarray, c: float | np.ndarray) -> tuple[float, np.ndarray]:
    """RSS and [k, d] of summed sufficient statistics (eq. 18 with the onsets demeaned)."""
    try:
        theta = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        theta = np.linalg.lstsq(A, b, rcond=None)[0]
    return float(c - b @ theta), theta


def parabola_vertex(grid: np.ndarray, values: np.ndarray) -> float:
    """Vertex of the parabola through the lowest grid point and its neighbours."""
    i = int(np.argmin(values))
    if i == 0 or i == len(grid) - 1:
        return float(grid[i])
    y0, y1, y2 = values[i - 1], values[i], values[i + 1]
    den = y0 - 2.0 * y1 + y2
    h = grid[1] - grid[0]
    return float(grid[i] + (0.5 * h * (y0 - y2) / den if den > 0 else 0.0))


def jackknife_plain(grid: np.ndarray, A_g: np.ndarray, b_g: np.ndarray, c_g: np.ndarray,
                    segments: np.ndarray) -> list[float]:
    """The delay without each of ``segments``, from the per-segment sums at each of ``grid``
    (``A_g`` (P, G, 2, 2), ``b_g`` (P, G, 2), ``c_g`` (P, G))."""
    G = A_g.shape[1]
    out = []
    for j in segments:
        w = np.ones(G)
        w[j] = 0.0
        r_j = np.array([rss_theta((A_g[i] * w[:, None, None]).sum(0), (b_g[i] * w[:, None]).sum(0),
                                  float((c_g[i] * w).sum()))[0] for i in range(len(grid))])
        out.append(parabola_vertex(grid, r_j))
    return out


def jackknife_batched(grid: np.ndarray, A_g: np.ndarray, b_g: np.ndarray, c_g: np.ndarray,
                      segments: np.ndarray, block_bytes: int = BLOCK_BYTES) -> list[float]:
    """:func:`jackknife_plain`, a block of segments at a time (same bits)."""
    P, G = A_g.shape[:2]
    Ab = np.concatenate([A_g.reshape(P, G, 4), b_g], axis=2)  # (P, G, 6): A and b summed side by side
    block = max(1, block_bytes // max(P * G * 8 * 2, 1))  # the weighted copies of c for one left-out segment
    out: list[float] = []
    for lo in range(0, len(segments), block):
        js = segments[lo:lo + block]
        w = np.ones((len(js), G))
        w[np.arange(len(js)), js] = 0.0
        # A and b: a sum over the segment axis adds the rows in order (as .sum(0) does), one segment at a time
        acc = Ab[None, :, 0, :] * w[:, 0, None, None]
        for g in range(1, G):
            acc += Ab[None, :, g, :] * w[:, g, None, None]
        A, b = acc[..., :4].reshape(len(js), P, 2, 2), acc[..., 4:]
        c = (c_g[None] * w[:, None, :]).sum(axis=2)  # (J, P): a contiguous sum, pairwise as in the plain version
        theta = _solve_all(A.reshape(-1, 2, 2), b.reshape(-1, 2)).reshape(len(js), P, 2)
        for k in range(len(js)):
            r_j = np.array([float(c[k, i] - b[k, i] @ theta[k, i]) for i in range(P)])
            out.append(parabola_vertex(grid, r_j))
    return out


def _solve_all(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Each system as :func:`rss_theta` solves it (a singular one by least squares)."""
    try:
        return np.asarray(np.linalg.solve(A, b[..., None])[..., 0])
    except np.linalg.LinAlgError:
        return np.array([rss_theta(A[i], b[i], 0.0)[1] for i in range(len(A))])
