"""The build's two planner paths give the same table: the reference path (plain Python/numpy, DAQP) and the
compiled fast path (impact.plan.fast, its own certified LP), byte for byte in the table file, on a joint table
with continuous stiffness and damping axes and on a position table with a discrete material axis, both with
the posture certificate (2 x 7 perturbed solves per sample).

The fast path must be built (``pip install -e .`` compiles it): without it this test fails and says so."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impact.material import Material, MaterialDocument, write_material
from impact.plan import fast
from impact.tables.build import build_table
from impact.tables.evaluate import Evaluator
from impact.tables.grid import load_grid
from impact.tables.reader import Table

JOINT = """
[configuration]
mode = "joint"
joints = { panda_joint2 = { min = -0.6, max = 0.6, count = 2 }, panda_joint4 = { min = -2.6, max = -1.6, count = 3 } }
[material]
stiffness = { min = 300.0, max = 3000.0, count = 2 }
damping = { min = 5.0, max = 40.0, count = 2 }
max_penetration = 0.03
[build]
chunk_size = 3
"""

POSITION = """
[configuration]
x = { min = 0.45, max = 0.55, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.20, max = 0.30, count = 2 }
[material]
files = ["dice.toml", "rubber.toml"]
[build]
chunk_size = 4
"""


POSITION_ROBUST = POSITION.replace("chunk_size = 4", "chunk_size = 4\nrobust = true")


@pytest.fixture(scope="module")
def compiled() -> None:
    assert fast.available(), "the compiled planner core is not built: run `pip install -e .` (make install)"


@pytest.mark.parametrize("grid", [JOINT, POSITION, POSITION_ROBUST], ids=["joint", "position", "position-robust"])
def test_same_table_bytes_from_both_paths(grid: str, tmp_path: Path, compiled: None) -> None:
    write_material(tmp_path / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05, (960.0, 1040.0),
                                                                      (18.0, 22.0))), force=True)
    write_material(tmp_path / "rubber.toml", MaterialDocument(Material("rubber", 5000.0, 50.0, 0.01, (4800.0, 5200.0),
                                                                          (45.0, 55.0))), force=True)
    (tmp_path / "g.toml").write_text(grid)
    spec = load_grid(tmp_path / "g.toml")
    out = {}
    for core in ("reference", "fast"):
        report = build_table(spec, tmp_path / f"{core}.tbl", workers=1, core=core)
        assert report.complete
        out[core] = (tmp_path / f"{core}.tbl").read_bytes()
    assert out["reference"] == out["fast"]
    table = Table.open(tmp_path / "fast.tbl")
    v = table.channel("v_safe")
    assert np.all(np.isfinite(v)) and float(v.max()) > 0.05  # a real table, not an empty or all-zero one


def test_fast_path_answers_the_samples_of_a_build(tmp_path: Path, compiled: None) -> None:
    """The fast path is really used (it certifies its own answers, so it may decline): on the joint table it
    answers every sample itself, and each value agrees with the reference solve to 1e-9 relative."""
    (tmp_path / "g.toml").write_text(JOINT)
    spec = load_grid(tmp_path / "g.toml")
    ref, quick = Evaluator(spec, core="reference"), Evaluator(spec, core="fast")
    q = np.array(spec.q_ref)
    for k, d in ((300.0, 5.0), (3000.0, 40.0), (1200.0, 12.0)):
        m = Material("grid", k, d, 0.03)
        a = ref.planner.solve(q, m, normal=ref.normal)
        assert quick.sampler is not None and ref.sampler is None
        b = quick.sampler.sample(q, m, quick.normal)
        assert b is not None  # certified by the core itself
        assert b.v_max == pytest.approx(a.v_max, rel=1e-9, abs=1e-12)
        assert b.effective_mass == pytest.approx(a.effective_mass, rel=1e-12)
        assert b.binding == a.binding and a.solver == "daqp"


def test_sample_agrees_with_solve_at_every_posture_in_any_order(tmp_path: Path, compiled: None) -> None:
    """FastPath.sample (a build's value-only entry, which keeps the last posture's model terms) gives exactly
    FastPath.solve's v_max, effective mass and binding, at the postures of a certificate visited in a shuffled
    order with the materials interleaved, and declines exactly where solve declines."""
    (tmp_path / "g.toml").write_text(JOINT)
    spec = load_grid(tmp_path / "g.toml")
    ev = Evaluator(spec, core="fast")
    assert ev.sampler is not None
    rng = np.random.default_rng(3)
    q0 = np.array(spec.q_ref)
    postures = [q0 + rng.uniform(-0.3, 0.3, q0.shape) for _ in range(6)]
    materials = [Material("m", float(k), float(d), 0.03) for k, d in zip(rng.uniform(300, 3000, 5),
                                                                          rng.uniform(5, 40, 5), strict=True)]
    visits = [(p, m) for p in postures for m in materials] * 2
    order = rng.permutation(len(visits))
    answered = 0
    for i in order:
        q, m = visits[i]
        s = ev.sampler.sample(q, m, ev.normal)
        full = ev.sampler.solve(q, m, ev.normal)
        assert (s is None) == (full is None)
        if s is not None:
            answered += 1
            assert (s.v_max, s.effective_mass, s.binding) == (full.v_max, full.effective_mass, full.binding)
    assert answered >= len(visits) // 2
