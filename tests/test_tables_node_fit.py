"""The node programmes (build.node_rule = "lp" / "lp_subcell") against the exact planner and the plain rule."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from impact.errors import TableError
from impact.material import Material
from impact.plan import Planner, PlanOptions
from impact.robot import READY_POSE
from impact.tables import Status, Table
from impact.tables.build import build_table
from impact.tables.grid import load_grid
from impact.tables.node_fit import fit_nodes, interpolation_matrix, subcell_bound
from impact.tables.verify import certify, random_points, verify_table

Q_REF = np.asarray(READY_POSE, dtype=float)  # the grid spec's default q_ref
NORMAL = np.array([0.0, 0.0, -1.0])
# a joint table with continuous stiffness and damping axes; every refined point solved (interior = "all")
GRID = """
[configuration]
mode = "joint"
posture_tolerance = 0.0
joints = {{ panda_joint4 = {{ min = -2.6, max = -1.6, count = 3 }} }}
[material]
stiffness = {{ min = 300.0, max = 3000.0, count = 3 }}
damping = {{ min = 5.0, max = 40.0, count = 2 }}
max_penetration = 0.03
[build]
interior = "all"
node_rule = "{rule}"
"""
SOLVE_ROUNDING = 1e-9  # m/s: the reader's float64 weights against the exact midpoint weights of the programme


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Table]:
    folder: Path = tmp_path_factory.mktemp("node_fit")
    out = {}
    for rule in ("min", "lp", "lp_subcell"):
        (folder / f"{rule}.toml").write_text(GRID.format(rule=rule))
        build_table(load_grid(folder / f"{rule}.toml"), folder / f"{rule}.table", workers=1, progress=False)
        out[rule] = folder / f"{rule}.table"
    return out


@pytest.fixture(scope="module")
def planner(robot) -> Planner:
    return Planner(robot, PlanOptions(secondary="none"))


def optimum(planner: Planner, q4: float, k: float, d: float) -> float:
    q = Q_REF.copy()
    q[3] = q4
    return float(planner.solve(q, Material("m", k, d, 0.03), normal=NORMAL).v_max)


@pytest.fixture(scope="module")
def refined_optima(built, planner) -> tuple[list[np.ndarray], np.ndarray]:
    """The planner's optimum at every point of the refined lattice (solved here, not read from the build)."""
    axes = Table.open(built["min"]).axes
    refined = [np.linspace(a.min, a.max, 2 * a.count - 1) for a in axes]
    values = np.empty(tuple(len(r) for r in refined))
    for idx in itertools.product(*[range(len(r)) for r in refined]):
        values[idx] = optimum(planner, *(r[i] for r, i in zip(refined, idx)))
    return refined, values


def grid_points(refined: list[np.ndarray]) -> np.ndarray:
    return np.array(list(itertools.product(*refined)))


def test_lookup_at_every_sample_is_below_the_planner(built, refined_optima):
    refined, values = refined_optima
    points = grid_points(refined)
    exact = values.ravel()
    for rule in ("min", "lp", "lp_subcell"):
        looked = Table.open(built[rule]).lookup(points)
        assert np.all(looked.status == Status.OK)
        assert np.all(looked.value <= exact + SOLVE_ROUNDING), rule
    # the programme uses the room it has: at the samples it comes much closer to the optimum than the plain rule
    ratio = {r: np.median(Table.open(built[r]).lookup(points).value / exact) for r in ("min", "lp")}
    assert ratio["lp"] > ratio["min"] + 0.05 and ratio["lp"] > 0.97


def test_subcell_rule_bounds_every_point_of_a_subcell_by_its_smallest_sample(built, refined_optima):
    """lp_subcell: at random points of every sub-cell (half a cell per axis), lookup <= the sub-cell's smallest
    planner optimum; the brute-force minimum over the 2^d corners of each sub-cell is computed here."""
    refined, values = refined_optima
    table = Table.open(built["lp_subcell"])
    rng = np.random.default_rng(5)
    for low in itertools.product(*[range(len(r) - 1) for r in refined]):
        box = tuple(slice(i, i + 2) for i in low)
        smallest = values[box].min()
        lo = np.array([r[i] for r, i in zip(refined, low)])
        hi = np.array([r[i + 1] for r, i in zip(refined, low)])
        pts = lo + rng.uniform(size=(6, len(lo))) * (hi - lo)
        assert np.all(table.lookup(pts).value <= smallest + SOLVE_ROUNDING)


def test_programme_nodes_are_at_least_the_plain_rule(built):
    plain = np.asarray(Table.open(built["min"]).channel("v_safe"))
    for rule, gain in (("lp", 0.02), ("lp_subcell", 0.001)):
        nodes = np.asarray(Table.open(built[rule]).channel("v_safe"))
        assert np.all(nodes >= plain), rule
        assert np.mean(nodes - plain) > gain  # m/s: and above it on average (measured 0.031 and 0.0018)
        # the stored rule is recorded
        assert Table.open(built[rule]).metadata["conservative"]["node_rule"] == rule


def test_off_grid_lookups_below_the_planner_after_the_certified_margin(built, planner, tmp_path):
    """Certify the lp table at 40 random points, then check 40 other random points against the planner."""
    path = tmp_path / "lp.table"
    path.write_bytes(built["lp"].read_bytes())
    report, _ = verify_table(path, 40, seed=21)
    margin = certify(path, report)
    assert margin == 2.0 * max(0.0, report.raw_worst_overshoot)
    table = Table.open(path)
    points = random_points(table, 40, seed=22)
    looked = table.lookup(points)
    exact = np.array([optimum(planner, *p) for p in points])
    assert np.all(looked.status == Status.OK)
    assert np.all(looked.value <= exact + SOLVE_ROUNDING), (looked.value - exact).max()
    assert np.median(looked.value / exact) > 0.95  # the speed given back survives the margin


def test_interpolation_matrix_matches_scipy_multilinear():
    rng = np.random.default_rng(0)
    shape, continuous = (3, 4, 2), [True, True, False]
    nodes = rng.uniform(size=shape)
    refined = [np.arange(2 * n - 1) / 2 for n in shape[:2]]
    points = np.array([(i, j, m) for i in range(5) for j in range(7) for m in range(2)])
    W = interpolation_matrix(points, shape, continuous)
    grids = [np.arange(n, dtype=float) for n in shape[:2]]
    for m in range(2):
        rgi = RegularGridInterpolator(grids, nodes[..., m])
        sel = points[:, 2] == m
        coords = np.column_stack([refined[0][points[sel, 0]], refined[1][points[sel, 1]]])
        np.testing.assert_allclose((W @ nodes.ravel())[sel], rgi(coords), rtol=0, atol=1e-14)


def test_programme_on_a_bumpy_function_stays_below_every_sample_and_above_the_plain_rule():
    """A synthetic sampled function with dips between nodes (+inf = not sampled), two labels."""
    from impact.tables.conservative import conservative_nodes

    g = np.meshgrid(*[np.linspace(0.0, 1.0, 2 * n - 1) for n in (5, 4, 3)], indexing="ij")
    f = 1.0 + 0.4 * np.sin(7 * g[0]) * np.cos(5 * g[1]) + 0.3 * g[2] ** 2
    values = np.stack([f, 0.5 * f], axis=-1)
    values[1::2, 1::2, 0::2, :] = np.inf  # some face points not sampled
    values[2, 2, 2, 0] = 0.0  # a failed sample
    continuous = [True, True, True, False]
    plain = conservative_nodes(values, continuous)
    for subcells in (False, True):
        nodes = fit_nodes(values, continuous, subcells=subcells)
        assert np.all(nodes >= plain)
        grids = [np.linspace(0.0, 1.0, n) for n in (5, 4, 3)]
        for m in range(2):
            rgi = RegularGridInterpolator(grids, nodes[..., m])
            solved = np.argwhere(np.isfinite(values[..., m]))
            coords = np.column_stack([g[a][tuple(solved.T)] for a in range(3)])
            bound = (subcell_bound(values, continuous) if subcells else values)[..., m][tuple(solved.T)]
            assert np.all(rgi(coords) <= bound + 1e-12)
        assert nodes.mean() > plain.mean()


def test_grid_spec_node_rule(tmp_path):
    (tmp_path / "g.toml").write_text(GRID.format(rule="lp").replace('interior = "all"', 'interior = "none"'))
    with pytest.raises(TableError, match="needs samples inside the cells"):
        load_grid(tmp_path / "g.toml")
    (tmp_path / "g.toml").write_text(GRID.format(rule="max"))
    with pytest.raises(TableError, match="node_rule"):
        load_grid(tmp_path / "g.toml")
    (tmp_path / "g.toml").write_text(GRID.replace('node_rule = "{rule}"\n', "").format())
    assert load_grid(tmp_path / "g.toml").node_rule == "min"  # the plain rule stays the default
    big = GRID.format(rule="lp").replace("min = -2.6, max = -1.6, count = 3", "min = -2.6, max = -1.6, count = 101").replace(
        "min = 300.0, max = 3000.0, count = 3", "min = 300.0, max = 3000.0, count = 101")
    (tmp_path / "g.toml").write_text(big)  # 101 x 101 x 2 = 20 402 nodes in one programme
    with pytest.raises(TableError, match="20402 nodes"):
        load_grid(tmp_path / "g.toml")
    (tmp_path / "g.toml").write_text(big.replace('node_rule = "lp"', 'node_rule = "min"'))
    assert load_grid(tmp_path / "g.toml").node_count() == 20402


def test_programme_build_is_deterministic(built, tmp_path):
    """The same spec gives the same bytes (HiGHS is deterministic; no time or host in the file)."""
    (tmp_path / "lp.toml").write_text(GRID.format(rule="lp"))
    build_table(load_grid(tmp_path / "lp.toml"), tmp_path / "again.table", workers=1, progress=False)
    assert (tmp_path / "again.table").read_bytes() == built["lp"].read_bytes()


def test_verify_prints_median_and_5th_percentile_before_and_after_the_margin(built, planner, cli, tmp_path):
    import re

    path = tmp_path / "lp.table"
    path.write_bytes(built["lp"].read_bytes())
    r = cli("tables", "verify", str(path), "--samples", "12", "--seed", "3", "--workers", "1", "--certify")
    assert r.exit_code == 0, r.stderr
    found = re.findall(r"median (\d\.\d{3}), 5th percentile (\d\.\d{3})", r.stdout)
    assert len(found) == 2, r.stdout  # before and after the margin
    # the figures against the planner's optima at the same points (random_points with the same seed)
    table = Table.open(path)
    points = random_points(table, 12, seed=3)
    exact = np.array([optimum(planner, *p) for p in points])
    raw = table.with_margin(0.0).lookup(points).value / exact
    after = table.lookup(points).value / exact
    for (median, p05), ratio in zip(found, (raw, after)):
        assert float(median) == pytest.approx(np.median(ratio), abs=6e-4)
        assert float(p05) == pytest.approx(np.percentile(ratio, 5), abs=6e-4)


def test_lp_with_posture_tolerance_stays_below_the_planner_inside_the_tolerance_box(tmp_path, robot, planner):
    """With the default posture tolerance, the lp table's checked lookup at every sample of the refined lattice
    stays below the planner at postures anywhere in the recorded tolerance box (corners and random points)."""
    (tmp_path / "p.toml").write_text(GRID.format(rule="lp").replace("posture_tolerance = 0.0",
                                                                     "posture_tolerance = 0.02"))
    build_table(load_grid(tmp_path / "p.toml"), tmp_path / "p.table", workers=1, progress=False)
    table = Table.open(tmp_path / "p.table")
    tol = float(table.metadata["posture"]["tolerance_rad"]) - 1e-5  # float32 postures
    assert tol > 0.015
    refined = [np.linspace(a.min, a.max, 2 * a.count - 1) for a in table.axes]
    rng = np.random.default_rng(9)
    worst, checked = -np.inf, 0
    for p in grid_points(refined):
        for draw in range(3):
            q = Q_REF.copy()
            q[3] = p[0]
            step = rng.choice([-1.0, 1.0], size=7) if draw < 2 else rng.uniform(-1.0, 1.0, size=7)
            q = q + tol * step
            if np.any(q < robot.limits.q_min) or np.any(q > robot.limits.q_max):
                continue
            answer = table.lookup_checked_one(p, q)
            assert answer.status == Status.OK
            exact = float(planner.solve(q, Material("m", p[1], p[2], 0.03), normal=NORMAL).v_max)
            worst = max(worst, answer.value - exact)
            checked += 1
    assert checked > 150 and worst <= SOLVE_ROUNDING, (checked, worst)
