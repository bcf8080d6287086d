"""Contact detection on a force signal: bias, segments, onset, normal and sign.

Conventions (spec): ``n`` points into the material; ``f >= 0`` is the normal
force magnitude; ``z = n^T (p - p_c)`` with ``p_c`` the tool position at the
onset of the contact segment, ``zd = n^T pdot``.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from impact.errors import FitError
from impact.identify.blocked import BLOCK_ROWS, masked_mean, masked_std, row_norms
from impact.identify.force_rows import ForceRows, column, column_steps

DEFAULT_THRESHOLD = 2.0  # N, as in the paper


@dataclass
class Bias:
    """Force offset of the sensor, estimated from free-motion samples (sensor frame)."""

    force: np.ndarray  # (3,) N
    noise_std: np.ndarray  # (3,) N, per axis, in free motion
    samples: int
    given: bool = False


def _dilate(mask: np.ndarray, width: int) -> np.ndarray:
    """``mask`` grown by ``width`` samples each way (True within ``width`` of a True)."""
    if width <= 0 or not mask.any():
        return mask
    if len(mask) < 2 * width + 1:  # shorter than the window: np.convolve's "same" length is the window's
        return np.convolve(mask.astype(float), np.ones(2 * width + 1), mode="same") > 0
    # each run of Trues [a, b) grown to [a - width, b + width): +1 where a grown run starts, -1 where it
    # stops, summed (the same Trues as counting the Trues in [i - width, i + width], with two small arrays)
    n = len(mask)
    edges = np.diff(mask.view(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    step = np.zeros(n + 1, dtype=np.int32)
    np.add.at(step, np.maximum(starts - width, 0), 1)
    np.add.at(step, np.minimum(stops + width, n), -1)
    return np.asarray(np.cumsum(step[:n], dtype=np.int32) > 0)


def _dilate_plain(mask: np.ndarray, width: int) -> np.ndarray:
    """:func:`_dilate` by counting the Trues in each window (the reference, for the tests)."""
    if width <= 0 or not mask.any():
        return mask
    if len(mask) < 2 * width + 1:
        return np.convolve(mask.astype(float), np.ones(2 * width + 1), mode="same") > 0
    counts = np.concatenate([[0], np.cumsum(mask, dtype=np.int64)])  # Trues in [i - width, i + width] > 0
    idx = np.arange(len(mask))
    return np.asarray(counts[np.minimum(idx + width + 1, len(mask))] - counts[np.maximum(idx - width, 0)] > 0)


def noise_std(signal: ForceRows) -> np.ndarray:
    """Robust per-column noise level from first differences (median absolute deviation)."""
    if isinstance(signal, np.ndarray) and signal.ndim == 1:
        return _noise_of_steps(np.diff(signal))
    # column by column, each column's steps made by blocks: the temporaries are one column long (the same
    # medians as along axis 0; a ResampledForce's columns are made as they are read)
    return np.array([_noise_of_steps(column_steps(signal, j)) for j in range(signal.shape[1])])


def _noise_of_steps(diff: np.ndarray) -> np.ndarray:
    """:func:`noise_std` of a signal from its steps ``diff`` (worked in place: a median is an order statistic,
    the same value whatever the order it leaves; |diff - m| is elementwise: the same bits as
    :func:`noise_std_plain`)."""
    m = np.median(diff, overwrite_input=True)
    np.abs(np.subtract(diff, m, out=diff), out=diff)
    mad = np.median(diff, overwrite_input=True)
    return np.asarray(1.4826 * mad / np.sqrt(2.0))


def noise_std_plain(signal: np.ndarray) -> np.ndarray:
    """:func:`noise_std` by whole-array expressions (the reference, for the tests)."""
    diff = np.diff(signal, axis=0)
    mad = np.median(np.abs(diff - np.median(diff, axis=0)), axis=0)
    return np.asarray(1.4826 * mad / np.sqrt(2.0))


def smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples (edges use the samples there).

    The sums divided in place by the count of samples each window holds: ``width`` everywhere but
    within ``width`` of either end, where the counts are those of a short array's ends (the counts
    of ``np.convolve(ones, ones(width), "same")`` near one end do not depend on how far the other
    is, once it is ``2 width`` long): the same bits as :func:`smooth_plain`, one array instead of four."""
    if width <= 1:
        return x
    n = len(x)
    if n < 2 * width:
        return smooth_plain(x, width)
    kernel = np.ones(width)
    out = np.convolve(x, kernel, mode="same")
    ends = np.convolve(np.ones(2 * width), kernel, mode="same")  # the counts at the first and last width
    np.divide(out[:width], ends[:width], out=out[:width])
    np.divide(out[width:n - width], float(width), out=out[width:n - width])
    np.divide(out[n - width:], ends[width:], out=out[n - width:])
    return out


def smoothed_blocks(signal: Callable[[int, int], np.ndarray], n: int, width: int, block: int = BLOCK_ROWS
                    ) -> Iterator[tuple[int, int, np.ndarray]]:
    """``(a, c, smooth(x, width)[a:c])`` over blocks of rows of a signal ``x`` of length ``n >= 2 width``
    that is never whole: ``signal(lo, hi)`` makes ``x[lo:hi]``. Each block is smoothed with the
    samples its windows reach on either side, so every sum adds the same samples in the same order
    as the whole array's convolution, and is divided by the same count: the same bits as
    :func:`smooth` (tests/test_identify_lean.py), with temporaries one block long."""
    kernel = np.ones(width)
    right = (width - 1) // 2  # np.convolve's "same" window of sample i: i - left .. i + right
    left = width - 1 - right
    ends = np.convolve(np.ones(2 * width), kernel, mode="same")
    block = max(block, 2 * width)  # every block's samples at least as many as the kernel's
    a = 0
    while a < n:
        c = n if n - (a + block) < 2 * width else a + block  # no block too short for "same" mode
        lo, hi = max(0, a - left), min(n, c + right)
        out = np.convolve(signal(lo, hi), kernel, mode="same")[a - lo:a - lo + (c - a)]
        idx = np.arange(a, c)
        head, tail = idx < width, idx >= n - width
        out[head] /= ends[idx[head]]
        out[tail] /= ends[idx[tail] - (n - 2 * width)]
        middle = ~(head | tail)
        out[middle] /= float(width)
        yield a, c, out
        a = c


def smoothed_above(signals: Sequence[Callable[[int, int], np.ndarray]], n: int, width: int, level: float) -> np.ndarray:
    """Where ``smooth(x, width) > level`` for one signal, ``sqrt(sum_i smooth(x_i, width)^2) > level`` for
    several (``signals``: each ``x_i`` as ``signal(lo, hi)``), block by block: per element the same
    operations as :func:`smoothed_above_plain`, so the same mask, without stream-long temporaries."""
    if width <= 1 or n < 2 * width:
        return smoothed_above_plain([sig(0, n) for sig in signals], width, level)
    mask = np.empty(n, dtype=bool)
    for parts in zip(*(smoothed_blocks(sig, n, width) for sig in signals)):
        a, c = parts[0][0], parts[0][1]
        mask[a:c] = _above([x for _, _, x in parts], level)
    return mask


def _above(smoothed: list[np.ndarray], level: float) -> np.ndarray:
    if len(smoothed) == 1:
        return np.asarray(smoothed[0] > level)
    sq = np.zeros(len(smoothed[0]))
    for axis in smoothed:  # sqrt((x^2 + y^2) + z^2): the sum np.linalg.norm makes of a row
        sq += np.multiply(axis, axis, out=axis)
    return np.asarray(np.sqrt(sq, out=sq) > level)


def offset_norms(x: ForceRows, offset: np.ndarray) -> Callable[[int, int], np.ndarray]:
    """The signal ``row_norms(x, offset)`` as :func:`smoothed_above` reads it, block by block."""
    def signal(lo: int, hi: int) -> np.ndarray:
        return row_norms(x[lo:hi], offset)
    return signal


def offset_column(x: ForceRows, offset: np.ndarray, column: int) -> Callable[[int, int], np.ndarray]:
    """The signal ``x[:, column] - offset[column]`` as :func:`smoothed_above` reads it, block by block."""
    def signal(lo: int, hi: int) -> np.ndarray:
        return np.asarray(x[lo:hi, column] - offset[column])
    return signal


def smoothed_above_plain(xs: list[np.ndarray], width: int, level: float) -> np.ndarray:
    """:func:`smoothed_above` over whole arrays (the reference, for the tests)."""
    return _above([smooth(x, width) for x in xs], level)


def smooth_plain(x: np.ndarray, width: int) -> np.ndarray:
    """:func:`smooth` with the counts as a whole array (the reference, for the tests)."""
    if width <= 1:
        return x
    kernel = np.ones(width)
    num = np.convolve(x, kernel, mode="same")
    den = np.convolve(np.ones_like(x), kernel, mode="same")
    return np.asarray(num / den)


def estimate_bias(force: ForceRows, threshold: float, margin: int = 20) -> Bias:
    """Mean force over samples away from any contact (iterated: contact -> free set -> bias).

    The first estimate is the median of the first 5 % of the log (robots start
    in free motion), or of the whole log when that start is not quiet. ``force`` is read by slices
    of rows (a :class:`~impact.identify.force_rows.ResampledForce` is made as it is read).
    """
    n = len(force)
    sigma = float(np.linalg.norm(noise_std(force)))
    quiet = max(0.5 * threshold, 4.0 * sigma)
    head = force[: max(20, n // 20)]
    b = np.median(head, axis=0)
    if np.median(np.linalg.norm(head - b, axis=1)) > quiet:
        b = whole_median(force)  # = np.median(force, axis=0)
    free = np.ones(n, dtype=bool)
    free_mean: np.ndarray | None = None  # the mean of the rows `free` holds (the last masked_mean taken)
    for _ in range(4):
        # = smooth(row_norms(force, b), 5) > quiet, block by block
        contact = smoothed_above([offset_norms(force, b)], n, 5, quiet)
        free = ~_dilate(contact, margin)
        if free.sum() < 10:
            break
        b_new = free_mean = masked_mean(force, free)  # = force[free].mean(axis=0), by blocks
        if np.allclose(b_new, b, atol=1e-9):
            break
        b = b_new
    if free.sum() < 10:
        raise FitError(
            "cannot estimate the force bias: the force never rests at a free-motion level "
            f"(|F| varies by more than {quiet:.3g} N everywhere); record some free motion, "
            "or give the bias with --force-bias"
        )
    # = force[free].std(axis=0), by blocks, its mean the one taken of the same rows last (one pass fewer)
    return Bias(b, masked_std(force, free, free_mean), int(free.sum()))


def whole_median(force: ForceRows) -> np.ndarray:
    """``np.median(force, axis=0)``; of a ResampledForce column by column (each column's median is its own:
    the same values, one column made at a time)."""
    if isinstance(force, np.ndarray):
        return np.asarray(np.median(force, axis=0))
    return np.array([np.median(column(force, j), overwrite_input=True) for j in range(force.shape[1])])


def run_edges(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and stops of the runs of Trues in ``mask``; the steps taken in one byte per sample
    (-1, 0, 1: the same indices as :func:`run_edges_plain`'s int64 steps, an eighth of the memory)."""
    edges = np.diff(mask.view(np.int8) if mask.dtype == bool else mask.astype(np.int8),
                    prepend=np.int8(0), append=np.int8(0))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def run_edges_plain(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`run_edges` with the steps as int64 (the reference, for the tests)."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def segments(mask: np.ndarray, breaks: np.ndarray, merge: int) -> list[tuple[int, int]]:
    """Runs ``[start, stop)`` where ``mask`` holds, joining runs closer than ``merge`` samples,
    never across a time gap (``breaks``: indices where a gap ends)."""
    starts, stops = run_edges(mask)
    if not len(starts):
        return []
    gaps = np.sort(np.asarray(breaks))
    # a run joins the one before when close enough and no gap ends in (its stop - 1, this start]
    crossed = np.searchsorted(gaps, starts[1:], "right") - np.searchsorted(gaps, stops[:-1] - 1, "right")
    join = (starts[1:] - stops[:-1] <= merge) & (crossed == 0)
    first = np.flatnonzero(np.concatenate([[True], ~join]))
    last = np.concatenate([first[1:] - 1, [len(starts) - 1]])
    run_a, run_b = starts[first], stops[last]
    # split runs that span a gap: the gaps strictly inside each run
    lo, hi = np.searchsorted(gaps, run_a, "right"), np.searchsorted(gaps, run_b, "left")
    out: list[tuple[int, int]] = []
    for a, b, i, k in zip(run_a.tolist(), run_b.tolist(), lo.tolist(), hi.tolist()):
        if i == k:
            out.append((a, b))
            continue
        edges_ = [a, *(int(g) for g in gaps[i:k]), b]
        out.extend((edges_[j], edges_[j + 1]) for j in range(len(edges_) - 1))
    return out


def extend_to_level(f: np.ndarray, start: int, stop: int, level: float, lo: int, hi: int) -> tuple[int, int]:
    """Grow ``[start, stop)`` while the force stays above ``level`` (within ``[lo, hi)``).

    The first sample above the detection threshold is already about ``threshold / k``
    deep; going back to where the force leaves its free-motion level removes that bias.
    """
    while start > lo and f[start - 1] > level:
        start -= 1
    while stop < hi and f[stop] > level:
        stop += 1
    return start, stop


def onset_fraction(f_before: float, f_first: float, level: float) -> float:
    """Where between two samples the force crosses ``level`` (0: at the earlier one)."""
    if f_first <= f_before:
        return 1.0
    return float(np.clip((level - f_before) / (f_first - f_before), 0.0, 1.0))


def estimate_normal(displacements: np.ndarray, force_magnitude: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit normal from the motion during contact: the principal axis of the displacements
    from each onset, pointing where the force grows. Also the share of motion along it."""
    cov = displacements.T @ displacements
    w, v = np.linalg.eigh(cov)
    if w[-1] <= 0 or np.sqrt(w[-1] / len(displacements)) < 1e-5:
        raise FitError(
            "cannot estimate the contact normal: the tool barely moves during contact "
            f"(rms {np.sqrt(max(w[-1], 0) / max(len(displacements), 1)) * 1e3:.3f} mm); give it with --normal"
        )
    n = v[:, -1]
    if _centred_dot(displacements @ n, force_magnitude.copy()) < 0:
        n = -n
    return n / np.linalg.norm(n), float(w[-1] / w.sum())


def _centred_dot(a: np.ndarray, b: np.ndarray) -> float:
    """``np.dot(a - a.mean(), b - b.mean())``, each centred in place (``a`` and ``b`` are overwritten)."""
    np.subtract(a, a.mean(), out=a)
    np.subtract(b, b.mean(), out=b)
    return float(np.dot(a, b))


def normal_from_force(force: np.ndarray, displacements: np.ndarray) -> np.ndarray:
    """Unit normal along the mean contact force (frictionless contact), pointing into the
    material: the way the tool moves as the force grows."""
    return normal_from_mean_force(force.mean(axis=0), row_norms(force), displacements)


def normal_from_mean_force(mean: np.ndarray, magnitude: np.ndarray, displacements: np.ndarray) -> np.ndarray:
    """:func:`normal_from_force` from the contact force's mean and its rows' norms (``magnitude``, read only)."""
    norm = float(np.linalg.norm(mean))
    if norm <= 0:
        raise FitError("cannot estimate the contact normal: the mean contact force is zero; give it with --normal")
    n = mean / norm
    if _centred_dot(displacements @ n, magnitude.copy()) < 0:
        n = -n
    return np.asarray(n)


def detect_sign(normal_component: np.ndarray) -> int:
    """+1 when the logged force along n is positive in contact (force of the robot on the
    material), -1 when negative (force of the material on the robot)."""
    return 1 if float(np.sum(normal_component)) >= 0 else -1
