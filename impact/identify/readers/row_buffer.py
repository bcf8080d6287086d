"""The arrays of one stream, preallocated for the topic's message count and grown by doubling."""
from __future__ import annotations

import numpy as np

from impact.identify.readers import ros_types as ros


class RowBuffer:
    """Arrays of one stream, preallocated and grown by doubling."""

    def __init__(self, capacity: int, shapes: dict[str, tuple[int, ...]], dtypes: dict[str, type] | None = None) -> None:
        self.n = 0
        self.cap = max(int(capacity), 16)
        dtypes = dtypes or {}
        self.arrays: dict[str, np.ndarray] = {
            name: np.full((self.cap, *shape), np.nan if dtypes.get(name, float) is float else 0, dtype=dtypes.get(name, float))
            for name, shape in shapes.items()
        }

    def grow(self) -> None:
        new_cap = self.cap * 2
        for name, a in self.arrays.items():
            b = np.full((new_cap, *a.shape[1:]), np.nan if a.dtype.kind == "f" else 0, dtype=a.dtype)
            b[: self.cap] = a
            self.arrays[name] = b
        self.cap = new_cap

    def trimmed(self) -> dict[str, np.ndarray]:
        return {k: v[: self.n] for k, v in self.arrays.items()}

    def reserve(self, k: int, stamp_ns: np.ndarray, log_ns: np.ndarray) -> int:
        """Room for ``k`` more rows (grown as needed) with their stamps and log times set; the first's index."""
        while self.n + k > self.cap:
            self.grow()
        i = self.n
        self.arrays["stamp"][i:i + k], self.arrays["log"][i:i + k] = stamp_ns, log_ns
        self.n = i + k
        return i

    def next_row(self, header: ros.Header, log_ns: int) -> int:
        """A new row (grown when full) with the header's stamp and the log time set; its index."""
        if self.n == self.cap:
            self.grow()
        i = self.n
        self.arrays["stamp"][i] = header_stamp_ns(header)
        self.arrays["log"][i] = log_ns
        self.n = i + 1
        return i


def header_stamp_ns(header: ros.Header) -> int:
    st = header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)
