"""Strict JSON for table metadata: the rules both table readers apply (docs/table-format.md, "Text").

The metadata is empty or one JSON object (RFC 8259) with at most
:data:`MAX_DEPTH` nested arrays/objects, no ``NaN``/``Infinity`` and only
numbers that are finite once rounded to a double. Python's :func:`json.loads`
alone accepts ``NaN``, turns ``1e400`` into ``inf`` and raises
``RecursionError`` on deep nesting; this module refuses all three with a
:class:`ValueError` whose message the caller puts in its own error. The C++
reader (``runtime/include/impact/detail/text.hpp``) validates the same rules.
"""
from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np

MAX_DEPTH = 64
# A JSON string (the closing quote optional, so that an unterminated one is consumed at once: linear time).
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"?', re.DOTALL)


def nesting_depth(text: str) -> int:
    """Deepest nesting of arrays/objects outside strings (exact for valid JSON)."""
    code = _STRING.sub("", text).encode("utf-8", "surrogatepass")
    if not code:
        return 0
    raw = np.frombuffer(code, dtype=np.uint8)
    step = (np.isin(raw, (ord("["), ord("{"))).astype(np.int64) - np.isin(raw, (ord("]"), ord("}"))))
    return int(max(0, np.cumsum(step).max()))


def _constant(name: str) -> Any:
    raise ValueError(f"it holds {name}, which is not JSON")


def _finite_float(token: str) -> float:
    value = float(token)
    if not math.isfinite(value):
        raise ValueError(f"it holds the number {token[:40]}, too large for a double")
    return value


def _finite_int(token: str) -> int:
    _finite_float(token)  # more than ~309 digits overflow a double: refused like 1e400
    return int(token)


def loads_object(text: str) -> dict[str, Any]:
    """Parse ``text`` as a strict JSON object; ``ValueError`` says why it is not one."""
    depth = nesting_depth(text)
    if depth > MAX_DEPTH:
        raise ValueError(f"it is nested {depth} levels deep (at most {MAX_DEPTH} are allowed)")
    try:
        value = json.loads(text, parse_constant=_constant, parse_float=_finite_float, parse_int=_finite_int)
    except json.JSONDecodeError as exc:
        raise ValueError(f"it is not valid JSON: {exc}") from None
    except RecursionError:  # pragma: no cover - the depth bound comes first
        raise ValueError(f"it is nested more than {MAX_DEPTH} levels deep") from None
    if not isinstance(value, dict):
        raise ValueError(f"it is a JSON {type(value).__name__}, not an object")
    return value
