"""Every number option of every command is finite: NaN and infinities are refused before a command runs.

A NaN compares false with every bound, so ``min=``/``max=`` on an option do not stop it, and a value such as
``--clock-offset inf`` or ``--baseline-speed nan`` used to reach the computation (an internal error, or a run
at a NaN speed that ended with exit 0). :func:`refuse_non_finite` wraps a command's callback: before it runs,
each float option given as NaN or +-inf is an :class:`InputError` naming the option (exit 2). No option of
``impact`` means "no limit" by infinity: an option without a limit is left out.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from typing import Any

from impact.errors import InputError


def option_flags(params: Iterable[Any]) -> dict[str, str]:
    """Each option's Python name -> the flag a user types (its first, e.g. ``clock_offset`` -> ``--clock-offset``)."""
    return {p.name: p.opts[0] for p in params if getattr(p, "param_type_name", "") == "option" and p.opts}


def non_finite_option(values: dict[str, Any], flags: dict[str, str]) -> str | None:
    """The message for the first float option (or float in a list option) that is NaN or infinite, else None."""
    for name, value in values.items():
        items = value if isinstance(value, (list, tuple)) else [value]
        for item in items:
            if isinstance(item, float) and not math.isfinite(item):
                flag = flags.get(name, "--" + name.replace("_", "-"))
                return f"{flag} {item}: give a finite number (NaN and infinities are not values here)"
    return None


def refuse_non_finite(callback: Callable[..., Any], params: Iterable[Any]) -> Callable[..., Any]:
    """``callback`` that first refuses a NaN or infinite float option (InputError naming the flag)."""
    flags = option_flags(params)

    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        message = non_finite_option(kwargs, flags)
        if message is not None:
            raise InputError(message)
        return callback(*args, **kwargs)

    return run
