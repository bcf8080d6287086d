"""The build's parts on their own: the planner's shared limits, the one limits rule of the robot package,
the BLAS thread setter and the progress a caller passes in."""
from __future__ import annotations

import ctypes
import io
from pathlib import Path

import numpy as np
from rich.console import Console

from impact.material import Material
from impact.plan import Planner
from impact.robot import READY_POSE, load_limits, preset_limits
from impact.robot.presets import is_limits_file, resolve_limits
from impact.tables.blas_threads import loaded_blas_libraries, single_threaded_blas
from impact.tables.build import RichProgress, build_table, lattice
from impact.tables.evaluate import SharedLimitsPlanner, planner_options
from impact.tables.grid import load_grid

GRID = """
[configuration]
mode = "joint"
posture_tolerance = 0.0
joints = { panda_joint4 = { min = -2.6, max = -1.6, count = 3 } }
[material]
stiffness = { min = 300.0, max = 3000.0, count = 3 }
damping = { min = 5.0, max = 40.0, count = 2 }
max_penetration = 0.03
[build]
interior = "all"
chunk_size = 2
"""
MATERIALS = [Material("a", 300.0, 5.0, 0.03), Material("b", 3000.0, 40.0, 0.03), Material("c", 1200.0, 12.0, 0.02)]


def test_shared_limits_planner_answers_as_the_plain_planner(robot, tmp_path):
    """Same v_max, mass and binding bit for bit as a plain Planner over materials and two postures; the limits
    at one posture are computed once (the same object comes back) and recomputed at another."""
    (tmp_path / "g.toml").write_text(GRID)
    options = planner_options(load_grid(tmp_path / "g.toml"))
    shared, plain = SharedLimitsPlanner(robot, options), Planner(robot, options)
    normal = np.array([0.0, 0.0, -1.0])
    q1 = np.asarray(READY_POSE, dtype=float)
    q2 = q1.copy()
    q2[3] -= 0.3
    for q in (q1, q2, q1):
        for m in MATERIALS:
            a, b = shared.solve(q, m, normal=normal), plain.solve(q, m, normal=normal)
            assert (a.v_max, a.effective_mass, a.binding, a.status) == (b.v_max, b.effective_mass, b.binding, b.status)
    first = shared.limits(q1, normal)
    assert shared.limits(q1.copy(), normal) is first
    other = shared.limits(q2, normal)
    assert other is not first
    assert np.array_equal(other.velocity_bounds, plain.limits(q2, normal).velocity_bounds)
    moving = shared.limits(q2, normal, np.full(7, 0.01))  # a velocity reference is never taken from the cache
    assert moving is not other


def _same_limits(a, b) -> bool:
    return a.name == b.name and a.joint_names == b.joint_names and a.tau_rate_max == b.tau_rate_max and all(
        np.array_equal(getattr(a, k), getattr(b, k)) for k in ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max",
                                                               "tau_max"))


def test_limits_rule_is_one_function(tmp_path):
    """A preset name gives the preset; a .toml name gives the file's limits (docs/limits.md layout)."""
    assert is_limits_file("my.toml") and is_limits_file("/a/b/lim.toml")
    assert not is_limits_file("panda") and not is_limits_file("fr3")
    for name in ("panda", "fr3"):
        assert _same_limits(resolve_limits(name), preset_limits(name))
    path = tmp_path / "lim.toml"
    path.write_text(
        'name = "slow"\njoint_names = ["j1", "j2"]\nq_min = [-1.0, -2.0]\nq_max = [1.0, 2.0]\nqd_max = [0.5, 0.5]\n'
        "qdd_max = [5.0, 5.0]\njerk_max = [100.0, 100.0]\ntau_max = [10.0, 10.0]\ntau_rate_max = 1000.0\n")
    got = resolve_limits(str(path))
    assert _same_limits(got, load_limits(path))
    assert got.joint_names == ("j1", "j2") and got.qd_max.tolist() == [0.5, 0.5]


def _openblas_threads() -> list[int]:
    counts = []
    for lib_path in loaded_blas_libraries():
        lib = ctypes.CDLL(lib_path)
        for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads"):
            getter = getattr(lib, name, None)
            if getter is not None:
                counts.append(int(getter()))
                break
    return counts


def test_single_threaded_blas_sets_the_loaded_openblas_to_one_thread():
    """numpy's OpenBLAS is loaded in this process; after the call its own getter reports one thread."""
    np.linalg.solve(np.eye(3), np.ones(3))  # numpy's BLAS is mapped
    assert loaded_blas_libraries(), "numpy's BLAS library not found in /proc/self/maps"
    assert single_threaded_blas() >= 1
    counts = _openblas_threads()
    assert counts and all(c == 1 for c in counts)


class _Recorder:
    def __init__(self) -> None:
        self.events: list[tuple] = []

    def start(self, description: str, total: int, done: int) -> None:
        self.events.append(("start", description, total, done))

    def advance(self, samples: int) -> None:
        self.events.append(("advance", samples))

    def stop(self) -> None:
        self.events.append(("stop",))


def test_progress_goes_to_the_callers_object(tmp_path):
    """The samples reported add up to the lattice's MPC solves; a resumed build starts at the kept samples;
    the rich bar writes to the console it is given."""
    (tmp_path / "g.toml").write_text(GRID)
    spec = load_grid(tmp_path / "g.toml")
    total = lattice(spec).sample_count()
    first = _Recorder()
    report = build_table(spec, tmp_path / "t.table", workers=1, progress=first, max_chunks=1)
    assert not report.complete
    assert first.events[0] == ("start", "18 nodes (serial)", total, 0)
    assert first.events[-1] == ("stop",)
    kept = sum(e[1] for e in first.events if e[0] == "advance")
    assert 0 < kept < total
    second = _Recorder()
    build_table(spec, tmp_path / "t.table", workers=1, progress=second)
    assert second.events[0][2:] == (total, kept)
    assert kept + sum(e[1] for e in second.events if e[0] == "advance") == total
    out = io.StringIO()
    build_table(spec, tmp_path / "u.table", workers=1, progress=RichProgress(Console(file=out, width=120)))
    assert f"{total}/{total}" in out.getvalue()
    assert Path(tmp_path / "u.table").read_bytes() == Path(tmp_path / "t.table").read_bytes()
