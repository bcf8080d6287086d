"""Table builds with the real planner: node values, schedulers, resume, verify, unreachable nodes."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from impact.errors import TableError
from impact.material import Material, MaterialDocument, write_material
from impact.plan import Planner, PlanOptions
from impact.robot import READY_POSE
from impact.tables import Status, Table
from impact.tables.build import build_table, lattice
from impact.tables.conservative import round_down_float32
from impact.tables.grid import load_grid
from impact.tables.verify import certify, random_points, verify_table

GRID = """
[configuration]
x = {{ min = 0.40, max = 0.55, count = 3 }}
y = {{ min = -0.08, max = 0.08, count = 2 }}
z = {{ min = 0.15, max = 0.30, count = 2 }}
[material]
files = ["dice.toml", "cup.toml"]
[build]
chunk_size = 3
interior = "{interior}"
"""
DICE = Material("dice", 1000.0, 20.0, 0.05)
CUP = Material("cup", 4000.0, 40.0, 0.01, stiffness_ci95=(3600.0, 4400.0), damping_ci95=(35.0, 45.0))


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("tables")
    write_material(tmp / "dice.toml", MaterialDocument(DICE))
    write_material(tmp / "cup.toml", MaterialDocument(CUP))
    (tmp / "grid.toml").write_text(GRID.format(interior="faces"))
    return tmp


@pytest.fixture(scope="module")
def serial(folder) -> Path:
    out = folder / "serial.tbl"
    report = build_table(load_grid(folder / "grid.toml"), out, workers=1, progress=False)
    assert report.complete and not Path(str(out) + ".parts").exists()
    return out


@pytest.fixture(scope="module")
def planner(robot) -> Planner:
    return Planner(robot, PlanOptions(secondary="none"))


def exact(robot, planner, position, material) -> tuple[float, np.ndarray]:
    # the grid spec's IK settings: tolerance 1e-6, null-space gain 0.5 toward the ready pose
    q = robot.inverse_kinematics(np.asarray(position), np.array([0.0, 0.0, -1.0]), q_ref=READY_POSE, tol=1e-6,
                                 posture_gain=0.5)
    return planner.solve(q, material, normal=np.array([0.0, 0.0, -1.0])).v_max, q


def test_node_values_equal_direct_planner_solves(serial, robot, planner):
    table = Table.open(serial)
    x, y, z = (a.nodes() for a in table.axes[:3])
    v_max, v_safe = table.channel("v_max"), table.channel("v_safe")
    mass = table.channel("effective_mass")
    for (i, xi), (j, yj), (k, zk) in itertools.product(enumerate(x), enumerate(y), enumerate(z)):
        for m, material in enumerate((DICE, CUP)):
            v, q = exact(robot, planner, (xi, yj, zk), material)
            got = float(v_max[i, j, k, m])
            assert got <= v and v - got < 1e-6  # float32, rounded down ...
            assert got == float(round_down_float32(np.array([v]))[0])  # ... and bit for bit that value
            assert v_safe[i, j, k, m] <= v_max[i, j, k, m]
            # the mass channel against the robot model's own closed form
            assert mass[i, j, k, m] == pytest.approx(robot.effective_mass(q, [0, 0, -1.0]), rel=1e-6)
    assert np.all(table.channel("status") == Status.OK)
    assert 0.1 < float(np.min(v_safe)) and float(np.max(v_max)) < 2.0  # the paper's order of magnitude


def posture_certified(robot, planner, position, material, r: float = 0.02) -> float:
    """The optimum lowered over the posture tolerance box: f0 + 2 sum_j min(0, f(q +- r e_j) - f0), direct solves
    (the factor: impact.tables.posture.DROP_ALLOWANCE, checked in test_posture_certificate.py)."""
    f0, q = exact(robot, planner, position, material)
    drop = 0.0
    for j in range(7):
        pair = []
        for sign in (1.0, -1.0):
            qj = q.copy()
            qj[j] = np.clip(q[j] + sign * r, robot.limits.q_min[j], robot.limits.q_max[j])
            pair.append(planner.solve(qj, material, normal=np.array([0.0, 0.0, -1.0])).v_max - f0)
        drop += min(0.0, *pair)
    return max(0.0, f0 + 2.0 * drop)


def test_v_safe_is_the_minimum_over_touching_cells_of_direct_solves(serial, robot, planner):
    """Brute force: solve every corner, cell centre and face centre directly, each lowered over the default
    posture tolerance (0.02 rad, every joint +-); v_safe is their cell-wise minimum."""
    table = Table.open(serial)
    axes = table.axes[:3]
    refined = [np.linspace(a.min, a.max, 2 * a.count - 1) for a in axes]
    values: dict[tuple[int, ...], float] = {}
    for idx in itertools.product(*[range(len(r)) for r in refined]):
        if sum(i % 2 for i in idx) in (0, 2, 3):  # nodes, face centres, cell centres of 3-D cells
            values[idx] = posture_certified(robot, planner, [r[i] for r, i in zip(refined, idx)], DICE)
    v_safe = table.channel("v_safe")[..., 0]
    for node in itertools.product(*[range(a.count) for a in axes]):
        best = np.inf
        cells = [[c for c in (n - 1, n) if 0 <= c < a.count - 1] for n, a in zip(node, axes)]
        for cell in itertools.product(*cells):
            for off in itertools.product(range(3), repeat=3):
                key = tuple(2 * c + o for c, o in zip(cell, off))
                if key in values:
                    best = min(best, values[key])
        assert float(v_safe[node]) <= best and best - float(v_safe[node]) < 1e-6


def test_process_pool_gives_the_same_bytes(folder, serial):
    out = folder / "pool.tbl"
    report = build_table(load_grid(folder / "grid.toml"), out, workers=2, progress=False)
    assert report.scheduler.startswith("process pool")
    assert out.read_bytes() == serial.read_bytes()


def test_interrupted_build_resumes_to_the_same_bytes(folder, serial):
    spec = load_grid(folder / "grid.toml")
    out = folder / "resumed.tbl"
    first = build_table(spec, out, workers=1, progress=False, max_chunks=2)
    assert not first.complete and not out.exists()
    parts = Path(str(out) + ".parts")
    chunks = sorted(parts.glob("chunk-*.npz"))
    assert len(chunks) == 2
    chunks[1].write_bytes(chunks[1].read_bytes()[:100])  # a damaged chunk is recomputed, not trusted
    second = build_table(spec, out, workers=2, progress=False)
    assert second.complete and second.chunks_resumed == 1
    assert second.chunks_computed == lattice(spec).chunk_count - 1
    assert out.read_bytes() == serial.read_bytes()
    assert not parts.exists()


def test_sidecar_of_another_spec_is_refused(folder):
    spec = load_grid(folder / "grid.toml")
    out = folder / "other.tbl"
    build_table(spec, out, workers=1, progress=False, max_chunks=1)
    (folder / "grid2.toml").write_text(GRID.format(interior="centres"))
    with pytest.raises(TableError, match="another grid spec"):
        build_table(load_grid(folder / "grid2.toml"), out, workers=1, progress=False)


@pytest.mark.slow  # about 5-10 s: two worker processes start and import the planner
def test_dask_local_cluster_gives_the_same_bytes(folder, serial):
    from distributed import LocalCluster

    out = folder / "dask.tbl"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        report = build_table(load_grid(folder / "grid.toml"), out, scheduler=cluster.scheduler_address,
                             progress=False)
    assert report.scheduler.startswith("dask")
    assert out.read_bytes() == serial.read_bytes()


def test_table_never_promises_more_than_the_exact_optimum(serial, robot, planner):
    table = Table.open(serial)
    points = random_points(table, 24, seed=11)
    looked = table.lookup(points)
    optima = []
    for p, value, status in zip(points, looked.value, looked.status):
        assert status == Status.OK
        v, _ = exact(robot, planner, p[:3], (DICE, CUP)[int(p[3])])
        optima.append(v)
        assert value <= v + 1e-9
    over = looked.value - np.array(optima)
    # the check discriminates: plain interpolation of the node optima does overshoot at some of these points
    naive = table.lookup(points, channel="v_max").value
    assert np.sum(naive > np.array(optima) + 1e-7) > 0
    report, _ = verify_table(serial, 24, seed=11)
    assert report.violations == 0 and report.solved == 24
    assert report.worst_overshoot == pytest.approx(max(over), abs=1e-9)
    assert 0.0 < report.conservatism_median <= 1.0


def test_lookup_outside_the_grid_is_zero_with_a_status(serial):
    table = Table.open(serial)
    res = table.lookup(np.array([[0.6, 0.0, 0.2, 0.0], [0.45, 0.0, 0.2, 2.0], [np.nan, 0.0, 0.2, 0.0]]))
    assert res.value.tolist() == [0.0, 0.0, 0.0]
    assert res.status.tolist() == [Status.OUT_OF_RANGE, Status.BAD_INDEX, Status.NOT_FINITE]


def test_certify_records_the_margin_that_lookups_subtract(folder, serial):
    from dataclasses import replace

    out = folder / "certified.tbl"
    out.write_bytes(serial.read_bytes())
    report, _ = verify_table(out, 8, seed=3)
    margin = certify(out, report)  # no overshoot found: the margin stays 0, the file says it was certified
    assert margin == 0.0 and Table.open(out).metadata["certification"]["samples"] == 8
    pretend = replace(report, raw_worst_overshoot=0.01)
    assert certify(out, pretend, safety_factor=2.0) == pytest.approx(0.02)
    table, raw = Table.open(out), Table.open(serial)
    assert table.margin == pytest.approx(0.02)
    pts = random_points(table, 50, seed=4)
    expect = np.maximum(0.0, raw.lookup(pts).value - np.float32(0.02))
    np.testing.assert_allclose(table.lookup(pts).value, expect, atol=1e-7)


def test_unreachable_nodes_are_marked_not_fatal(folder):
    (folder / "far.toml").write_text(
        "[configuration]\nx = { min = 0.5, max = 1.2, count = 2 }\ny = { min = -0.05, max = 0.05, count = 2 }\n"
        "z = { min = 0.2, max = 0.3, count = 2 }\n[material]\nfiles = ['dice.toml']\n[build]\ninterior = 'none'\n")
    out = folder / "far.tbl"
    report = build_table(load_grid(folder / "far.toml"), out, workers=1, progress=False)
    table = Table.open(out)
    status = table.channel("status")[..., 0]
    assert np.all(status[1] == Status.UNREACHABLE) and np.all(status[0] == Status.OK)
    assert np.all(table.channel("v_safe") == 0.0)  # every cell touches an unreachable corner
    assert report.status_counts == {"ok": 4, "unreachable": 4}
    r = table.lookup_one([0.6, 0.0, 0.25, 0.0])
    assert r.value == 0.0 and r.status == Status.UNREACHABLE


def test_robust_build_uses_the_interval_box(folder, robot, planner):
    from impact.plan import plan_robust

    (folder / "cup_grid.toml").write_text(
        "[configuration]\nx = { min = 0.45, max = 0.5, count = 2 }\ny = { min = -0.02, max = 0.02, count = 2 }\n"
        "z = { min = 0.2, max = 0.25, count = 2 }\n[material]\nfiles = ['cup.toml']\n[build]\ninterior = 'none'\n")
    spec = load_grid(folder / "cup_grid.toml").with_robust(True)
    out = folder / "robust.tbl"
    build_table(spec, out, workers=1, progress=False)
    table = Table.open(out)
    assert table.metadata["robust"] is True
    nominal_q = robot.inverse_kinematics(np.array([0.45, -0.02, 0.2]), np.array([0, 0, -1.0]), q_ref=READY_POSE,
                                         posture_gain=0.5)
    robust, _ = plan_robust(planner, nominal_q, CUP, normal=np.array([0, 0, -1.0]))
    nominal = planner.solve(nominal_q, CUP, normal=np.array([0, 0, -1.0])).v_max
    got = float(table.channel("v_max")[0, 0, 0, 0])
    assert got <= robust.v_max and robust.v_max - got < 1e-6
    assert robust.v_max <= nominal


def test_continuous_material_axes_and_lookup_by_parameters(folder, robot, planner, cli):
    (folder / "cont.toml").write_text(
        "[configuration]\nx = { min = 0.45, max = 0.5, count = 2 }\ny = { min = -0.02, max = 0.02, count = 2 }\n"
        "z = { min = 0.2, max = 0.25, count = 2 }\n"
        "[material]\nstiffness = { min = 500.0, max = 2000.0, count = 2 }\ndamping = 15.0\nmax_penetration = 0.02\n"
        "[build]\ninterior = 'centres'\n")
    out = folder / "cont.tbl"
    build_table(load_grid(folder / "cont.toml"), out, workers=1, progress=False)
    table = Table.open(out)
    assert [a.name for a in table.axes] == ["x", "y", "z", "stiffness"]
    v, _ = exact(robot, planner, (0.5, 0.02, 0.25), Material("m", 2000.0, 15.0, 0.02))
    assert 0 <= v - float(table.channel("v_max")[1, 1, 1, 1]) < 1e-6
    r = cli("tables", "lookup", str(out), "--position", "0.47,0,0.22", "--stiffness", "1200", "--damping", "15",
            "--max-penetration", "0.02", "--json")
    import json

    answer = json.loads(r.stdout)
    assert answer["status"] == "ok"
    assert answer["v_safe"] == float(table.lookup(np.array([[0.47, 0.0, 0.22, 1200.0]])).value[0])
    off = json.loads(cli("tables", "lookup", str(out), "--position", "0.47,0,0.22", "--stiffness", "1200",
                         "--damping", "30", "--max-penetration", "0.02", "--json").stdout)
    assert off["v_safe"] == 0.0 and off["status"] == "out_of_range"  # damping outside the table
    soft = json.loads(cli("tables", "lookup", str(out), "--position", "0.47,0,0.22", "--stiffness", "100",
                          "--damping", "15", "--max-penetration", "0.02", "--json").stdout)
    assert soft["v_safe"] == 0.0 and soft["status"] == "out_of_range"
    report, _ = verify_table(out, 12, seed=2)  # the exact MPC at random stiffnesses as well as positions
    assert report.violations == 0 and report.solved == 12 and 0 < report.conservatism_median <= 1


def test_joint_space_axes(folder, robot, planner, cli):
    (folder / "joints.toml").write_text(
        "[configuration]\nmode = 'joint'\n"
        "joints = { panda_joint4 = { min = -2.6, max = -2.2, count = 2 }, panda_joint1 = { min = -0.2, max = 0.2, count = 2 } }\n"
        "[material]\nfiles = ['dice.toml']\n[build]\ninterior = 'none'\n")
    out = folder / "joints.tbl"
    build_table(load_grid(folder / "joints.toml"), out, workers=1, progress=False)
    table = Table.open(out)
    assert [a.name for a in table.axes] == ["panda_joint1", "panda_joint4", "material"]  # joint order
    q = READY_POSE.copy()
    q[0], q[3] = 0.2, -2.6
    v = planner.solve(q, DICE, normal=np.array([0.0, 0.0, -1.0])).v_max
    assert 0 <= v - float(table.channel("v_max")[1, 0, 0]) < 1e-6
    # lookup by a full configuration: only the table's joints are used
    import json

    q_text = ",".join(str(a) for a in [0.1, -0.785398, 0.0, -2.4, 0.0, 1.570796, 0.785398])
    r = cli("tables", "lookup", str(out), "--q", q_text, "--material", "dice", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["v_safe"] == float(table.lookup(np.array([[0.1, -2.4, 0.0]])).value[0]) > 0
    assert cli("tables", "lookup", str(out), "--position", "0.5,0,0.2", "--material", "dice").exit_code == 2
    png = folder / "joints.png"
    assert cli("tables", "plot", str(out), "-o", str(png), "--material", "dice").exit_code == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_ctrl_c_keeps_finished_chunks_and_the_rerun_resumes(folder):
    """A real interrupt: SIGINT to `impact tables build` once chunks exist; the rerun gives the same bytes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    # 45 one-point chunks with a longer horizon: a window of a second or two to interrupt in
    (folder / "long.toml").write_text(GRID.format(interior="all").replace("chunk_size = 3", "chunk_size = 1")
                                      + "[planner]\nhorizon = 80\n")
    spec = load_grid(folder / "long.toml")
    reference = folder / "long_ref.tbl"
    build_table(spec, reference, workers=1, progress=False)
    out = folder / "long.tbl"
    parts = Path(str(out) + ".parts")
    impact = Path(sys.executable).with_name("impact")
    # Ctrl-C as a terminal delivers it: a test run started in the background of a non-interactive shell (`cmd &`)
    # inherits SIGINT ignored, and a Python started with it ignored never raises KeyboardInterrupt
    proc = subprocess.Popen([str(impact), "tables", "build", str(folder / "long.toml"), "-o", str(out),
                             "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and len(list(parts.glob("chunk-*.npz"))) < 2:
        time.sleep(0.005)
    assert proc.poll() is None, "the build finished before it could be interrupted"
    os.kill(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in stderr
    assert not out.exists()
    kept = len(list(parts.glob("chunk-*.npz")))
    assert 2 <= kept < lattice(spec).chunk_count
    report = build_table(spec, out, workers=1, progress=False)
    assert report.chunks_resumed == kept
    assert out.read_bytes() == reference.read_bytes()


def test_verify_in_a_pool_gives_the_same_report(serial):
    one, _ = verify_table(serial, 40, seed=5, workers=1)
    two, _ = verify_table(serial, 40, seed=5, workers=2)
    assert one == two and one.violations == 0
