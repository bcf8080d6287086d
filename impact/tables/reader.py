"""Runtime reader of safe-velocity tables: verified once at open, vectorised lookups.

The lookup arithmetic is specified in ``docs/table-format.md`` ("Lookup") and
is done in float32 in exactly the same order as the C++ reader
``runtime/include/impact/table.hpp``, so both give the same bits.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from impact.errors import TableError
from impact.tables.axis import Axis, AxisKind
from impact.tables.cells import cell_status, corner_offsets, reduce_many, reduce_one, strides
from impact.tables.decode import decode_table
from impact.tables.layout import Channel, DType, Status, TableContents
from impact.tables.posture_check import posture_channels

_CHUNK = 32768  # points per vectorised block: keeps the (chunk, 2**d) gathers in cache


@dataclass(frozen=True)
class LookupResult:
    """Vectorised lookup answer: ``value`` (float32, 0 where ``status != OK``) and ``status`` (uint8 codes)."""

    value: np.ndarray
    status: np.ndarray


@dataclass(frozen=True)
class PointResult:
    """Answer to a single query."""

    value: float
    status: Status

    @property
    def ok(self) -> bool:
        return self.status == Status.OK


class Table:
    """A table file held in memory, checked once when opened."""

    def __init__(self, contents: TableContents, source: str = "table") -> None:
        self._c = contents
        self.source = source
        self._strides = strides(contents.shape)
        # Interpolated axes: regular with >= 2 nodes. Discrete and single-node axes only select a slice.
        self._interp = [a for a, ax in enumerate(contents.axes) if ax.kind == AxisKind.REGULAR and ax.count >= 2]
        self._corner_offsets = corner_offsets(self._strides, self._interp)
        self._flat = {name: np.ascontiguousarray(v).reshape(-1) for name, v in contents.data.items()}
        self._cell_status = cell_status(contents.data["status"], self._interp)
        self._margin32 = np.float32(contents.margin)
        self._posture = posture_channels(contents, self._flat, source)

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, path: Path | str) -> Table:
        """Read and verify a table file (magic, version, size, checksum, layout)."""
        path = Path(path)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise TableError(f"table file {path} does not exist") from None
        except IsADirectoryError:
            raise TableError(f"{path} is a folder, not a table file") from None
        except OSError as exc:
            raise TableError(f"cannot read table file {path}: {exc.strerror}") from None
        return cls(decode_table(data, str(path)), str(path))

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "table") -> Table:
        return cls(decode_table(data, source), source)

    # ------------------------------------------------------------------ description
    @property
    def axes(self) -> tuple[Axis, ...]:
        return self._c.axes

    @property
    def channels(self) -> tuple[Channel, ...]:
        return self._c.channels

    @property
    def metadata(self) -> dict[str, Any]:
        return self._c.metadata

    @property
    def margin(self) -> float:
        """Certified margin (m/s) subtracted from interpolated ``v_safe``."""
        return self._c.margin

    @property
    def shape(self) -> tuple[int, ...]:
        return self._c.shape

    @property
    def version(self) -> int:
        return self._c.version

    @property
    def size_bytes(self) -> int:
        return self._c.size

    @property
    def checksum(self) -> int:
        return self._c.checksum

    def with_margin(self, margin: float) -> Table:
        """The same table with another margin (m/s), e.g. 0 to measure the raw interpolant."""
        if not (np.isfinite(margin) and margin >= 0.0):
            raise TableError(f"margin {margin} m/s must be finite and >= 0")
        return Table(replace(self._c, margin=float(margin)), self.source)

    def channel(self, name: str) -> np.ndarray:
        """The channel's values shaped by the axis counts (read-only view)."""
        try:
            return self._c.data[name]
        except KeyError:
            raise TableError(f"{self.source}: no channel {name!r}; channels: "
                             f"{[c.name for c in self.channels]}") from None

    def axis_index(self, name: str) -> int:
        for i, a in enumerate(self.axes):
            if a.name == name:
                return i
        raise TableError(f"{self.source}: no axis {name!r}; axes: {[a.name for a in self.axes]}")

    def label_index(self, axis: str | int, label: str) -> int:
        """Index of ``label`` on a discrete axis (e.g. a material name)."""
        a = self.axes[axis if isinstance(axis, int) else self.axis_index(axis)]
        if a.kind != AxisKind.DISCRETE:
            raise TableError(f"{self.source}: axis {a.name!r} is not discrete; give a number")
        try:
            return a.labels.index(label)
        except ValueError:
            raise TableError(f"{self.source}: {label!r} is not on axis {a.name!r}; labels: {list(a.labels)}") from None

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary (for ``inspect``)."""
        return {
            "source": self.source,
            "version": self.version,
            "size_bytes": self.size_bytes,
            "checksum_crc32": f"{self.checksum:08x}",
            "margin_m_per_s": self.margin,
            "shape": list(self.shape),
            "axes": [a.to_dict() for a in self.axes],
            "channels": [c.to_dict() for c in self.channels],
            "metadata": self.metadata,
        }

    # ------------------------------------------------------------------ lookup
    def lookup(self, points: Any, channel: str = "v_safe") -> LookupResult:
        """Look up ``points`` (N, d) in the table's axis order.

        Discrete axes take the integer node index. ``v_safe`` lookups return
        ``max(0, min(multilinear, corner max) - margin)``; other float32
        channels return the plain multilinear value. Points outside the grid,
        NaN/inf and bad indices, and cells touching a node that is not ok give
        0 and a status code (see :class:`Status`).
        """
        spec = self._float_channel(channel)
        x = np.asarray(points, dtype=np.float64)
        d = len(self.axes)
        if x.ndim == 1 and x.shape[0] == d:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != d:
            raise TableError(f"{self.source}: lookup points must have shape (N, {d}) "
                             f"(axes {[a.name for a in self.axes]}), got {np.shape(points)}")
        n = x.shape[0]
        value = np.empty(n, dtype=np.float32)
        status = np.empty(n, dtype=np.uint8)
        for start in range(0, n, _CHUNK):
            stop = min(n, start + _CHUNK)
            value[start:stop], status[start:stop] = self._lookup_chunk(x[start:stop], spec)
        return LookupResult(value, status)

    def lookup_one(self, point: Sequence[float] | np.ndarray, channel: str = "v_safe") -> PointResult:
        """One query (the 1 kHz runtime's call): the same arithmetic as :meth:`lookup`, bit for bit.

        A scalar path without the vectorised overhead: the cell index and the
        weights in float64 Python floats (rounded to float32 as the arrays are),
        the multilinear reduction on float32 scalars in the same order as
        :meth:`_lookup_chunk` (IEEE single operations either way).
        """
        spec = self._float_channel(channel)
        qstatus, base, ts = self._locate_one(point)
        return self._answer_one(spec, qstatus, base, ts)

    def _answer_one(self, spec: Channel, qstatus: int, base: int, ts: list[float]) -> PointResult:
        corners = self._flat[spec.name][base + self._corner_offsets]  # (2**m,) float32
        value = reduce_one(corners, ts)
        if spec.name == "v_safe" and value == value:  # (a NaN corner makes the whole value NaN either way)
            top = max(corners.tolist())
            value = value if value < top else np.minimum(value, corners.max())
            value = value - self._margin32
            if not value > 0.0:
                value = np.maximum(np.float32(0.0), value)
        status = qstatus if qstatus != int(Status.OK) else int(self._cell_status[base])
        return PointResult(float(value) if status == int(Status.OK) else 0.0, Status(status))

    def _locate_one(self, point: Sequence[float] | np.ndarray) -> tuple[int, int, list[float]]:
        """Query status, flat index of the cell's lower corner, weights of the interpolated axes (float64)."""
        plan = self.__dict__.get("_one_plan")
        if plan is None:  # per-axis constants as plain Python numbers, built on the first call
            plan = tuple((0 if ax.kind == AxisKind.DISCRETE else 1 if ax.count == 1 else 2, float(ax.min),
                          float(ax.max), int(ax.count), int(self._strides[a])) for a, ax in enumerate(self.axes))
            self.__dict__["_one_plan"] = plan
        if len(point) != len(plan):
            raise TableError(f"{self.source}: a lookup point needs {len(plan)} coordinates "
                             f"(axes {[a.name for a in self.axes]}), got {len(point)}")
        ok, out_of_range, not_finite, bad_index = (int(Status.OK), int(Status.OUT_OF_RANGE),
                                                   int(Status.NOT_FINITE), int(Status.BAD_INDEX))
        qstatus = ok
        base = 0
        ts: list[float] = []  # weights of the interpolated axes, in axis order (float64, cast below)
        for (kind, lo, hi, count, stride), x in zip(plan, point):
            xa = float(x)
            finite = math.isfinite(xa)
            if kind == 0:  # discrete: an integer node index
                valid = finite and 0.0 <= xa <= count - 1 and xa == math.floor(xa)
                code = (ok if valid else bad_index) if finite else not_finite
                i0 = xa if valid else 0.0
            elif kind == 1:  # a single node
                valid = xa == lo
                code = (ok if valid else out_of_range) if finite else not_finite
                i0 = 0.0
            else:
                valid = lo <= xa <= hi
                code = (ok if valid else out_of_range) if finite else not_finite
                u = ((xa if valid else lo) - lo) / (hi - lo) * float(count - 1)
                i0 = min(max(float(math.floor(u)), 0.0), float(count - 2))
                ts.append(u - i0)
            if code > qstatus:
                qstatus = code
            base += int(i0) * stride
        return qstatus, base, ts

    # ------------------------------------------------------------------ posture-checked lookup
    @property
    def posture_checked(self) -> bool:
        """Whether the table holds the posture data that posture-checked lookups need (newer builds)."""
        return self._posture is not None

    @property
    def posture_joints(self) -> tuple[int, ...]:
        """Joint indices (robot order, 0-based) that posture-checked lookups compare; () without posture data."""
        return () if self._posture is None else self._posture.joints

    def lookup_checked_one(self, point: Sequence[float] | np.ndarray, q: Sequence[float] | np.ndarray,
                           channel: str = "v_safe") -> PointResult:
        """:meth:`lookup_one` that also checks the measured joint angles ``q`` (rad, robot order).

        The answer is ok only when the coordinate query is ok and, for every joint the table records a node
        posture for (channels ``q_node_<i>``), ``|q_i - qhat_i| <= tol`` where ``qhat_i`` is that channel
        interpolated at the point (float32, as ``v_safe``) and ``tol`` the smallest ``posture_tolerance`` over
        the cell's corners. Otherwise the value is 0 with ``POSTURE_MISMATCH`` (a joint outside the certified
        tolerance), ``NOT_FINITE`` (a NaN/inf angle) or ``POSTURE_UNAVAILABLE`` (a table without posture data,
        written before posture certification). The coordinate and node statuses come first. Same decisions,
        bit for bit, as ``Table::lookup_checked`` in C++.
        """
        spec = self._float_channel(channel)
        qstatus, base, ts = self._locate_one(point)
        result = self._answer_one(spec, qstatus, base, ts)  # lookup_one(point, channel)
        if not result.ok:
            return result
        if self._posture is None:
            return PointResult(0.0, Status.POSTURE_UNAVAILABLE)
        code = self._posture.check_one(base + self._corner_offsets, ts, q)
        return result if code == Status.OK else PointResult(0.0, code)

    def lookup_checked(self, points: Any, q: Any, channel: str = "v_safe") -> LookupResult:
        """Vectorised :meth:`lookup_checked_one`: ``points`` (N, d) and measured angles ``q`` (N, nq), rad."""
        looked = self.lookup(points, channel)
        x = np.asarray(points, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        qs = np.asarray(q, dtype=np.float64)
        if qs.ndim == 1:
            qs = qs[None, :]
        if qs.ndim != 2 or qs.shape[0] != x.shape[0]:
            raise TableError(f"{self.source}: give one row of joint angles per lookup point "
                             f"({x.shape[0]} points, q of shape {np.shape(q)})")
        value, status = looked.value.copy(), looked.status.copy()
        ok = status == Status.OK
        if self._posture is None:
            status[ok] = Status.POSTURE_UNAVAILABLE
            value[ok] = 0.0
            return LookupResult(value, status)
        self._posture.require(qs.shape[1])
        rows = np.flatnonzero(ok)
        if rows.size:
            _qs, base, weights = self._locate(x[rows])
            corners = base[:, None] + self._corner_offsets[None, :]
            code = self._posture.check_many(corners, weights, self._interp, qs[rows])
            status[rows] = code
            value[rows] = np.where(code == 0, value[rows], np.float32(0.0))
        return LookupResult(value, status)

    def _float_channel(self, name: str) -> Channel:
        for c in self.channels:
            if c.name == name:
                if c.dtype != DType.FLOAT32:
                    raise TableError(f"{self.source}: channel {name!r} holds codes and is not interpolated; "
                                     "read it with table.channel(name)")
                return c
        raise TableError(f"{self.source}: no channel {name!r}; channels: {[c.name for c in self.channels]}")

    def _lookup_chunk(self, x: np.ndarray, channel: Channel) -> tuple[np.ndarray, np.ndarray]:
        qstatus, base, weights = self._locate(x)
        idx = base[:, None] + self._corner_offsets[None, :]
        corners = self._flat[channel.name][idx]  # (n, 2**m) float32
        node_status = self._cell_status[base]
        value = reduce_many(corners, weights, self._interp)
        if channel.name == "v_safe":
            value = np.maximum(np.float32(0.0), np.minimum(value, corners.max(axis=1)) - self._margin32)
        status = np.where(qstatus != Status.OK, qstatus, node_status).astype(np.uint8)
        value = np.where(status == Status.OK, value, np.float32(0.0)).astype(np.float32)
        return value, status

    def _locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """Per point: query status, flat index of the cell's lower corner, float32 weights per interpolated axis."""
        n = x.shape[0]
        qstatus = np.zeros(n, dtype=np.uint8)
        base = np.zeros(n, dtype=np.int64)
        weights: dict[int, np.ndarray] = {}  # float32 t of each interpolated axis
        with np.errstate(invalid="ignore"):
            for a, axis in enumerate(self.axes):
                xa = x[:, a]
                finite = np.isfinite(xa)
                if axis.kind == AxisKind.DISCRETE:
                    valid = finite & (xa >= 0.0) & (xa <= axis.count - 1) & (xa == np.floor(xa))
                    code = np.where(finite, np.where(valid, Status.OK, Status.BAD_INDEX), Status.NOT_FINITE)
                    i0 = np.where(valid, xa, 0.0)
                elif axis.count == 1:
                    valid = xa == axis.min
                    code = np.where(finite, np.where(valid, Status.OK, Status.OUT_OF_RANGE), Status.NOT_FINITE)
                    i0 = np.zeros(n)
                else:
                    valid = (xa >= axis.min) & (xa <= axis.max)
                    code = np.where(finite, np.where(valid, Status.OK, Status.OUT_OF_RANGE), Status.NOT_FINITE)
                    u = (np.where(valid, xa, axis.min) - axis.min) / (axis.max - axis.min) * float(axis.count - 1)
                    i0 = np.minimum(np.maximum(np.floor(u), 0.0), float(axis.count - 2))
                    weights[a] = (u - i0).astype(np.float32)
                np.maximum(qstatus, code.astype(np.uint8), out=qstatus)
                base += i0.astype(np.int64) * self._strides[a]
        return qstatus, base, weights


def open_table(path: Path | str) -> Table:
    """Shorthand for :meth:`Table.open`."""
    return Table.open(path)
