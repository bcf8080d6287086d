"""The force on the time base made one block of rows at a time, never whole (docs/identify.md, "Fifth pass").

A wrench stream interpolated onto a faster kinematic stream is as large as the kinematic stream's time
base times three; the contact detection reads it a few times (the bias estimate about ten), the projection
once on the windows. :class:`ResampledForce` interpolates, for each slice asked for, the rows it holds from
the force stream's own samples: the same values as the whole array :func:`~impact.identify.timebase.resample`
makes (np.interp finds each point's interval on its own, and a slice of the source holding the points'
intervals gives the same interval and the same ends), read the way an array is read, ``force[lo:hi]`` and
``force[lo:hi, j]``. :class:`WindowForce` is the force (bias removed) at the contact windows' samples, read
the same way. ``tests/test_identify_lean.py`` checks both against the whole arrays they replace.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from impact.identify.timebase import resample

BLOCK = 1 << 16  # rows per block when a whole pass is made (valid mask, a whole column)

Index = slice | tuple[slice, int]


def _bounds(key: Index, n: int) -> tuple[int, int, int | None]:
    """``lo, hi`` of a slice with step 1 (and the column of a ``[lo:hi, j]`` key)."""
    sl, col = (key[0], key[1]) if isinstance(key, tuple) else (key, None)
    if not isinstance(sl, slice) or sl.step not in (None, 1):
        raise TypeError("rows are read by slices lo:hi")
    lo, hi, _ = sl.indices(n)
    return lo, max(hi, lo), col


class _ThreeColumns(ABC):
    """What numpy-minded readers ask of an (N, 3) force read by slices: its shape and number of axes."""

    @abstractmethod
    def __len__(self) -> int:
        """The rows."""

    @property
    def shape(self) -> tuple[int, int]:
        return len(self), 3

    @property
    def ndim(self) -> int:
        return 2


@dataclass(frozen=True)
class ResampledForce(_ThreeColumns):
    """The force stream interpolated at the kinematic stream's times, made when a slice of it is read: at
    every row (before the valid rows are known: :meth:`finite_rows`), or at the valid rows only (a run from
    ``first``, or the rows ``index``), where the force is finite and no gap mask is needed. The times are
    taken from the stamps as they are read (the time base ``seconds_since(dst_ns, t0)``, row by row)."""

    dst_ns: np.ndarray  # (N,) int64, the kinematic stream's stamps on the chosen clock (the time base's rows)
    src_ns: np.ndarray  # (M,) int64, the force stream's stamps on the chosen clock
    t0: int  # ns, the time base's zero
    offset_ns: int  # the force stream's stamps are moved by this
    values: np.ndarray  # (M, 3) N, the force stream's samples
    max_step: float  # s, a longer source step is a gap (NaN inside it)
    first: int = 0  # the rows read: first, first + 1, ... (index None)
    count: int | None = None  # how many (None: to the end of the time base)
    index: np.ndarray | None = None  # or these rows of the time base

    @property
    def size(self) -> int:
        return 3 * len(self)

    def __len__(self) -> int:
        if self.index is not None:
            return len(self.index)
        return len(self.dst_ns) - self.first if self.count is None else self.count

    def _source_time(self, i: int) -> float:
        """The source sample ``i``'s time as the whole array's ``seconds_since`` makes it."""
        return float(((self.src_ns[i:i + 1] - self.t0 - self.offset_ns) * 1e-9)[0])

    def _source_span(self, td: np.ndarray) -> tuple[int, int]:
        """The source samples the points ``td`` fall between (as :func:`resample` chooses them)."""
        m = len(self.src_ns)
        return max(self._right(float(td.min())) - 1, 0), min(self._right(float(td.max())) + 1, m)

    def _right(self, x: float) -> int:
        """How many source times are <= ``x`` (``searchsorted(times, x, "right")`` of the whole array): the
        stamps' own search gives a guess, the source times next to it say where ``x`` falls."""
        m = len(self.src_ns)
        ns = min(max(int(np.floor(x * 1e9)) + self.t0 + self.offset_ns, -2**63), 2**63 - 1)
        guess = int(np.searchsorted(self.src_ns, np.int64(ns), side="right"))
        a, b = max(guess - 8, 0), min(guess + 8, m)
        near = (self.src_ns[a:b] - self.t0 - self.offset_ns) * 1e-9
        k = int(np.searchsorted(near, x, side="right"))
        if (k > 0 or a == 0) and (k < len(near) or b == m):
            return a + k  # every time before them is <= near[0] <= x, every one after them >= near[-1] > x
        return bisect_right(range(m), x, key=self._source_time)

    def _times(self, lo: int, hi: int, at: np.ndarray | None = None) -> np.ndarray:
        """The time base at the rows read ``lo .. hi`` (or at the rows read ``at``): = seconds_since(dst_ns,
        t0)[rows], each its own."""
        if at is not None:
            rows = self.index[at] if self.index is not None else at + self.first
            return np.asarray((self.dst_ns[rows] - self.t0) * 1e-9)
        ns = self.dst_ns[self.index[lo:hi]] if self.index is not None else self.dst_ns[self.first + lo:self.first + hi]
        return np.asarray((ns - self.t0) * 1e-9)

    def _interpolated(self, td: np.ndarray, columns: list[int], gaps: bool) -> np.ndarray:
        """The force at ``td``: linear interpolation of the source samples ``td`` fall between (``gaps``: NaN
        outside the source and across its gaps, as :func:`resample`; else the valid rows' own values)."""
        if not len(td):
            return np.empty((0, len(columns)))
        a, b = self._source_span(td)
        ts = (self.src_ns[a:b] - self.t0 - self.offset_ns) * 1e-9  # = seconds_since(src_ns, t0, offset)[a:b]
        if gaps:
            return resample(ts, self.values[a:b][:, columns], td, self.max_step)
        out = np.empty((len(td), len(columns)))
        source = self.values[a:b].T.copy() if len(columns) > 1 else self.values[a:b, columns].T  # columns contiguous
        for k in range(len(columns)):
            out[:, k] = np.interp(td, ts, source[k])
        return out

    def __getitem__(self, key: Index) -> np.ndarray:
        lo, hi, col = _bounds(key, len(self))
        # the rows read are valid (a finite force: resample's NaNs fall on other rows), so no gap mask
        part = self._interpolated(self._times(lo, hi), [0, 1, 2] if col is None else [col], False)
        return part if col is None else part[:, 0]

    def at(self, rows: np.ndarray) -> np.ndarray:
        """``self[rows]`` of increasing rows read (= force[rows] of the whole array), in one interpolation."""
        return self._interpolated(self._times(0, 0, rows), [0, 1, 2], False)

    def finite_rows(self) -> np.ndarray:
        """``np.isfinite(resample(...)).all(axis=1)`` over the whole time base, one block at a time."""
        assert self.index is None and self.first == 0 and self.count is None
        ok = np.empty(len(self.dst_ns), dtype=bool)
        for i in range(0, len(self.dst_ns), BLOCK):
            ok[i:i + BLOCK] = np.isfinite(self._interpolated(self._times(i, i + BLOCK), [0, 1, 2], True)).all(axis=1)
        return ok

    def run(self, first: int, count: int) -> ResampledForce:
        """The rows ``first .. first + count`` (valid: the values without the gap mask)."""
        return ResampledForce(self.dst_ns, self.src_ns, self.t0, self.offset_ns, self.values, self.max_step, first,
                              count)

    def rows(self, index: np.ndarray) -> ResampledForce:
        """The rows ``index`` (valid, increasing)."""
        return ResampledForce(self.dst_ns, self.src_ns, self.t0, self.offset_ns, self.values, self.max_step, 0, None,
                              index)


ForceRows = np.ndarray | ResampledForce  # the force at the valid samples, read by slices of rows


def column(x: "Rows", j: int, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """``x[lo:hi, j]`` as a contiguous array (a column of an array copied, of a lazy force made)."""
    return np.ascontiguousarray(x[lo:len(x) if hi is None else hi, j])


def column_steps(x: "Rows", j: int, block: int = BLOCK) -> np.ndarray:
    """``np.diff(x[:, j])``, one block of rows at a time (each step its own: the same bits)."""
    n = len(x)
    out = np.empty(max(n - 1, 0))
    for i in range(0, n - 1, block):
        part = x[i:min(i + block + 1, n), j]
        out[i:i + len(part) - 1] = np.diff(part)
    return out


@dataclass(frozen=True)
class WindowForce(_ThreeColumns):
    """``(raw - bias)[rows_of_windows(windows)]``, made when a slice of it is read (``raw``: the force at the
    valid samples, an array or a :class:`ResampledForce`)."""

    raw: ForceRows
    bias: np.ndarray  # (3,) N
    windows: list[tuple[int, int]]  # runs of valid samples
    starts: np.ndarray  # (len(windows) + 1,) each window's first row in this array, and the total

    @staticmethod
    def of(raw: ForceRows, bias: np.ndarray, windows: list[tuple[int, int]]) -> WindowForce:
        return WindowForce(raw, bias, windows, np.concatenate([[0], np.cumsum([b - a for a, b in windows])]).astype(int))

    def __len__(self) -> int:
        return int(self.starts[-1])

    def __getitem__(self, key: Index) -> np.ndarray:
        lo, hi, col = _bounds(key, len(self))
        # the valid samples of the rows lo .. hi: each window's part of them, in order
        w0 = int(np.searchsorted(self.starts, lo, side="right")) - 1
        w1 = int(np.searchsorted(self.starts, hi, side="left"))
        parts = []
        for w in range(w0, min(w1, len(self.windows))):
            a, b = self.windows[w]
            s0, s1 = max(lo, int(self.starts[w])), min(hi, int(self.starts[w + 1]))
            if s1 > s0:
                parts.append(np.arange(a + s0 - int(self.starts[w]), a + s1 - int(self.starts[w])))
        rows = np.concatenate(parts) if parts else np.empty(0, dtype=np.intp)
        raw = self.raw.at(rows) if isinstance(self.raw, ResampledForce) else self.raw[rows]
        out = np.subtract(raw, self.bias, out=raw)  # = (raw - b)[rows], elementwise
        return out if col is None else np.ascontiguousarray(out[:, col])

    def without_rows(self) -> WindowForce:
        """The same windows with nothing to read (the force's memory, or its stream's, not held by it)."""
        return WindowForce(np.empty((0, 3)), self.bias, [], np.zeros(1, dtype=int))

    def whole(self) -> np.ndarray:
        """The whole (W, 3) array (the reference form, and the forms that turn it by a rotation)."""
        return self[0:len(self)]

    def __array__(self, dtype: np.dtype | None = None, copy: bool | None = None) -> np.ndarray:
        """The whole array, for numpy functions given the force itself."""
        return self.whole() if dtype is None else self.whole().astype(dtype)


Rows = np.ndarray | ResampledForce | WindowForce  # read by slices ``[lo:hi]`` and ``[lo:hi, j]``
