"""Upper bounds on the numeric options that set how long a command runs.

Without them a typo (``plan --horizon 1e8``, ``simulate logs --duration 1e9``)
runs for minutes or forever instead of failing at once. Each maximum is far
above any real use and is stated in the option's help; a larger value is an
:class:`InputError` (one line, exit code 2) naming the option, its maximum and
what to do. Measured on the 2-core build machine: ``plan --horizon 1000``
about 26 s; ``--horizon 100 --substeps 200 --between-samples fine`` about 5 s;
``simulate logs --duration 10`` about 2 s.
"""
from __future__ import annotations

import math

from impact.errors import InputError

MAX_HORIZON = 1000  # plan --horizon, steps (the grid spec's planner.horizon has the same bound)
MAX_SUBSTEPS = 200  # plan --substeps, points per step
MAX_CONSTRAINED_POINTS = 20_000  # plan: --horizon x --substeps with --between-samples fine/tighten
MAX_LOG_DURATION = 3600.0  # simulate logs --duration, s (one hour of 1 kHz log)
MAX_REPETITIONS = 1000  # simulate logs --repetitions
MAX_SIM_DURATION = 600.0  # simulate impact --duration and --settle, s of simulated time
MAX_CAMPAIGN_RUNS = 10_000  # simulate campaign --n
MAX_VERIFY_SAMPLES = 100_000  # tables verify --samples (one exact MPC solve each)
MAX_WORKERS = 1024  # --workers of tables build/verify and simulate campaign (processes)


def at_most(option: str, value: float | int | None, maximum: float | int, unit: str = "", what: str = "") -> None:
    """InputError unless ``value`` (when given) is finite and at most ``maximum``."""
    if value is None:
        return
    suffix = f" {unit}" if unit else ""
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{option} {value}: give a finite value (at most {maximum:g}{suffix})")
    if value > maximum:
        shown = str(value) if isinstance(value, int) else f"{value:g}"
        raise InputError(f"{option} {shown}{suffix} is more than the maximum {maximum:g}{suffix}"
                         + (f" ({what})" if what else "") + "; give a smaller value")
