"""A short safety campaign on a small robust table: zero violations, and the report's fields."""
from __future__ import annotations

import json

import numpy as np
import pytest

from impact.material import Material, MaterialDocument, write_material

DICE = Material("dice", 1000.0, 20.0, 0.05, stiffness_ci95=(960.0, 1040.0), damping_ci95=(18.0, 22.0))

GRID = """
[configuration]
x = { min = 0.4, max = 0.56, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.2, max = 0.42, count = 2 }
[material]
files = ["dice.toml"]
[build]
interior = "none"
robust = true
"""


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    from impact.tables.build import build_table
    from impact.tables.grid import load_grid

    folder = tmp_path_factory.mktemp("campaign")
    write_material(folder / "dice.toml", MaterialDocument(DICE))
    (folder / "grid.toml").write_text(GRID)
    out = folder / "dice.table"
    build_table(load_grid(folder / "grid.toml"), out, workers=1, progress=False)
    return out


def test_short_campaign_inside_the_intervals_has_no_violation(table_path):
    from impact.sim.campaign import CampaignConfig, run_campaign
    from impact.tables import Table

    cfg = CampaignConfig(runs=3, seed=4, height_range=(0.06, 0.1), forces=(20.0, 40.0), settle_after_contact=0.3,
                         duration=1.5)
    report = run_campaign({}, table_path, DICE, cfg, workers=1)
    d = report.to_dict()
    assert d["runs"] == 3 and d["violations"] == 0, d["violating_runs"]
    assert d["runs_without_contact"] == 0
    box = [(a.min, a.max) for a in Table.open(table_path).axes[:3]]
    for o in report.outcomes:
        k_lo, k_hi = DICE.stiffness_ci95
        assert k_lo <= o.case.stiffness <= k_hi  # true materials drawn inside the 95 % interval
        assert all(lo <= p <= hi for p, (lo, hi) in zip(o.case.contact_position, box))
        # every run hit at (not above) the table's speed there, and stayed within every limit
        assert o.pre_impact_velocity <= o.v_limit_at_contact * 1.005
        assert max(o.report.largest()[k] for k in ("qd", "qdd", "tau", "tau_rate", "penetration")) <= 1.0 + 1e-9
        # it touched in the table node's configuration at the touch point, moving along J+ (N qd ~ 0)
        assert o.posture_gap_rad < 1e-2 and o.self_motion_rad_s < 0.05
    # the campaign's largest ratios are the maxima over its runs
    for key in ("qd", "tau", "penetration"):
        assert d[key] == pytest.approx(max(o.report.largest()[key] for o in report.outcomes))


def test_campaign_cli_json_top_level(table_path, cli):
    res = cli("simulate", "campaign", "--table", str(table_path), "--n", "2", "--shift", "0.2", "--height-min",
              "0.06", "--height-max", "0.08", "--workers", "1", "--seed", "2", "--json")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    for key in ("runs", "violations", "qd", "qdd", "tau", "tau_rate", "penetration"):
        assert key in d
    assert d["runs"] == 2 and d["shifted"]["runs"] == 2
    assert d["shifted"]["materials"] == "shifted" and d["shifted"]["shift"] == pytest.approx(0.2)
    assert np.isfinite(d["largest"]["tau"])


def test_campaign_cli_refuses_a_table_without_position_axes(tmp_path, cli):
    bad = tmp_path / "not-a-table.bin"
    bad.write_bytes(b"nonsense")
    res = cli("simulate", "campaign", "--table", str(bad), "--n", "1")
    assert res.exit_code == 2
    assert "Traceback" not in res.stderr


def test_node_posture_and_planner_settings_come_from_the_table(table_path, robot):
    from impact.plan import plan_robust
    from impact.plan import Planner
    from impact.sim.experiment import NodePosture, table_plan_options
    from impact.tables import Table

    table = Table.open(table_path)
    spec = table.metadata["spec"]
    posture = NodePosture.of_table(table)
    assert posture.q_ref == pytest.approx(spec["q_ref"]) and posture.posture_gain == spec["ik_posture_gain"]
    options = table_plan_options(table)
    assert (options.horizon, options.dt, options.f_des, options.solver) == \
        (spec["horizon"], spec["dt"], spec["force"], spec["solver"])
    # a node of the table, recomputed: the same configuration and (robust) optimum as its stored v_max
    ix, iy, iz = 1, 0, 1
    axes = table.axes
    p = np.array([axes[0].min + ix * (axes[0].max - axes[0].min), axes[1].min, axes[2].max])
    q = posture.configuration(robot, p, np.array(spec["normal"]))
    v = plan_robust(Planner(robot, options), q, DICE, normal=np.array(spec["normal"]))[0].v_max
    assert float(table.channel("v_max")[ix, iy, iz, 0]) == pytest.approx(v, rel=1e-5)


def test_impact_cli_table_mode_reports_the_posture_at_contact(table_path, cli):
    res = cli("simulate", "impact", "--table", str(table_path), "--label", "dice", "--contact", "0.48,0,0.26",
              "--height", "0.1", "--settle", "0.1", "--no-baseline", "--json")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    run = d["run"]
    assert run["contact_time_s"] is not None and not run["violated"]
    assert run["pre_impact_velocity_m_s"] <= run["v_limit_at_contact_m_s"]  # never above the table's value
    gap = d["posture_at_contact"]
    assert gap["joint_distance_rad"] < 1e-2  # touched in the table node's configuration
    assert gap["effective_mass_kg"] == pytest.approx(gap["node_effective_mass_kg"], rel=0.02)
    assert d["self_motion_at_contact_rad_s"] < 0.05
    # a robust table: the pre-impact speed is compared with the robust optimum too (never above it)
    assert d["robust_optimum_at_contact_m_s"] <= d["planner_optimum_at_contact_m_s"] + 1e-9
    assert run["pre_impact_velocity_m_s"] <= d["robust_optimum_at_contact_m_s"]


# -- the closed loop's table speed limit (impact.sim.speed_limits.table_speed_limit) against the planner:
# a refused posture is answered by the planner there, exactly (not capped by the table's value: the cap cost
# the Fig. 4 run the table's posture certificate, docs/closed-loop.md); once the planner has answered, an
# accepted posture gets the larger of the table's value and the planner's (never more than the planner at that
# posture); reset hands it back to the table alone; a query outside the grid is never handed to the planner.
NORMAL = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def table(table_path):
    from impact.tables import Table

    return Table.open(table_path)


@pytest.fixture(scope="module")
def robust_at(robot, table_path):
    from impact.plan import Planner, plan_robust
    from impact.sim.experiment import table_plan_options
    from impact.tables import Table

    planner = Planner(robot, table_plan_options(Table.open(table_path)))
    return lambda q: float(plan_robust(planner, q, DICE, normal=NORMAL)[0].v_max)


@pytest.fixture(scope="module")
def postures(table):
    """(position, the table's node postures interpolated there, a posture 0.05 rad away in joint 3)."""
    from impact.tables.query import table_point

    out = []
    for p in ([0.45, 0.0, 0.3], [0.52, 0.02, 0.25], [0.42, -0.03, 0.38]):
        p = np.array(p)
        point = table_point(table, p, DICE)
        q = np.array([table.lookup_one(point, channel=f"q_node_{j}").value for j in range(7)])
        off = q.copy()
        off[2] += 0.05  # outside the certified tolerance (< 0.02 rad)
        out.append((p, q, off))
    return out


def test_a_refused_posture_is_answered_by_the_planner_there_uncapped(robot, table, robust_at, postures):
    from impact.sim.speed_limits import table_speed_limit
    from impact.tables.format import Status
    from impact.tables.query import table_point

    limit = table_speed_limit(table, robot, DICE, NORMAL)
    zero = np.zeros(7)
    for p, _, off in postures:
        point = table_point(table, p, DICE)
        assert table.lookup_checked_one(point, off).status == Status.POSTURE_MISMATCH
        answer = limit(off, zero, p)
        assert answer.ok and "POSTURE_MISMATCH" in answer.status
        assert answer.value == pytest.approx(robust_at(off), abs=1e-12)  # the planner, never the table alone
    assert limit.fallbacks == limit.lookups == len(postures)


def test_the_kept_planner_answers_with_the_larger_safe_value(robot, table, robust_at, postures):
    from impact.sim.speed_limits import table_speed_limit
    from impact.tables.format import Status
    from impact.tables.query import table_point

    limit = table_speed_limit(table, robot, DICE, NORMAL)
    zero = np.zeros(7)
    p0, _, off0 = postures[0]
    limit(off0, zero, p0)  # refused: the planner has answered
    for p, q, _ in postures:
        checked = table.lookup_checked_one(table_point(table, p, DICE), q)
        assert checked.status == Status.OK
        exact = robust_at(q)
        assert checked.value <= exact + 1e-9  # the table's promise at an accepted posture
        answer = limit(q, zero, p)
        assert answer.ok and answer.value == pytest.approx(max(exact, float(checked.value)), abs=1e-12)
        assert float(checked.value) <= answer.value <= exact + 1e-9
    assert limit.kept == len(postures) and limit.fallbacks == 1
    limit.reset()  # a new approach: the table alone again, without a solve
    for p, q, _ in postures:
        checked = table.lookup_checked_one(table_point(table, p, DICE), q)
        answer = limit(q, zero, p)
        assert answer.ok and answer.status == "ok" and answer.value == float(checked.value)
    assert limit.kept == limit.fallbacks == 0 and limit.lookups == len(postures)


def test_a_query_outside_the_grid_is_not_handed_to_the_planner(robot, table, postures):
    from impact.sim.speed_limits import table_speed_limit

    limit = table_speed_limit(table, robot, DICE, NORMAL)
    zero = np.zeros(7)
    p0, _, off0 = postures[0]
    limit(off0, zero, p0)
    outside = np.array([0.45, 0.0, 0.5])  # above the box
    for q in (postures[0][1], off0):
        answer = limit(q, zero, outside)
        assert not answer.ok and answer.value == 0.0 and answer.status == "OUT_OF_RANGE"
    assert limit.fallbacks == 1 and limit.kept == 0


def test_table_mode_run_hits_below_the_robust_optimum_at_the_touch(robot, table, robust_at):
    from impact.sim.impact_experiment import ImpactSetup, run_impact_experiment
    from impact.sim.planned import PlannedMaterial

    planned = PlannedMaterial(DICE, "dice", table)
    setup = ImpactSetup(contact=(0.48, 0.0, 0.26), height=0.1, settle=0.1, baseline=False, noise=False)
    result = run_impact_experiment(robot, planned, setup)
    run = result.run
    assert run.touch_index is not None and not run.limits.violated
    q_touch = run.q[run.touch_index]
    exact = robust_at(q_touch)
    assert run.pre_impact_velocity <= exact
    # the limit before the touch is the planner's at the measured posture, not the table's certified value
    last = int(np.flatnonzero(np.isfinite(run.v_limit[:run.detection_index]))[-1])
    assert run.v_limit[last] == pytest.approx(robust_at(run.q[last]), rel=1e-9)  # ideal sensors: q measured = q
    assert result.posture_fallback_fraction is not None and result.posture_fallback_fraction > 0.5


# -- MPC mode (`--mode mpc`): the same drawn cases, the nominal planner at the measured posture every cycle (the
# Fig. 4 MPC run's limit, impact.sim.impact_experiment) with the table's planner settings
MPC_CFG = dict(runs=2, seed=4, height_range=(0.06, 0.1), forces=(20.0, 40.0), settle_after_contact=0.3, duration=1.5,
               sensor_noise=False)


def test_mpc_mode_campaign_limits_are_the_planner_at_each_cycles_posture(robot, table, table_path):
    from impact.plan import Planner
    from impact.sim.campaign import CampaignConfig, SpeedMode, draw_cases, run_campaign, run_case
    from impact.sim.experiment import table_plan_options

    cfg = CampaignConfig(**MPC_CFG, mode=SpeedMode.MPC)
    report = run_campaign({}, table_path, DICE, cfg, workers=1)
    d = report.to_dict()
    assert d["mode"] == "mpc" and d["runs"] == 2 and d["violations"] == 0, d["violating_runs"]
    assert d["posture_fallback_fraction_mean"] is None  # no table lookups in MPC mode
    # the same draws (points, heights, true materials, seeds) as table mode
    table_cases, _ = draw_cases(robot, table, DICE, CampaignConfig(**MPC_CFG))
    assert [o.case for o in report.outcomes] == table_cases
    # the report's largest ratios are the maxima over the runs' own monitor records
    for key, value in d["largest"].items():
        assert value == max(o.report.largest()[key] for o in report.outcomes)
    # one run again: the same monitor record; the limit of sampled approach cycles is the nominal (not robust)
    # planner solved at that cycle's posture (ideal sensors: the measured q is q)
    run, limit = run_case(robot, table, DICE, report.outcomes[0].case, cfg)
    assert run.limits.largest() == report.outcomes[0].report.largest()
    assert run.pre_impact_velocity <= run.v_limit_at_contact
    planner = Planner(robot, table_plan_options(table))
    approach = np.flatnonzero(np.isfinite(run.v_limit[:run.detection_index]))
    assert limit.solves >= len(approach) > 100  # solved every cycle
    for i in approach[[0, len(approach) // 3, len(approach) // 2, -1]]:
        exact = float(planner.solve(run.q[i], DICE, NORMAL).v_max)
        assert run.v_limit[i] == pytest.approx(exact, rel=1e-9)


TABLE_MODE_KEYS = {  # table mode's report: the keys before `--mode` and `mode`, besides the largest ratios' keys
    # at its top level
    "mode", "runs", "violations", "largest", "per_joint",
    "saturation_samples", "runs_without_contact", "runs_failed", "runs_physical_acceleration_above_limit",
    "pre_impact_over_limit_max", "posture_gap_max_rad", "self_motion_max_rad_s", "posture_fallback_fraction_mean",
    "materials", "shift", "planned_material", "forces_n", "redraws", "strict_acceleration", "violating_runs"}


def test_campaign_cli_mode_option(table_path, cli):
    args = ("simulate", "campaign", "--table", str(table_path), "--n", "1", "--shift", "0.2", "--height-min", "0.06",
            "--height-max", "0.08", "--workers", "1", "--seed", "2", "--json")
    default, table, mpc = cli(*args), cli(*args, "--mode", "table"), cli(*args, "--mode", "mpc")
    for res in (default, table, mpc):
        assert res.exit_code == 0, res.stderr
    assert table.stdout == default.stdout  # the default is table mode, byte for byte
    d, m = json.loads(default.stdout), json.loads(mpc.stdout)
    assert set(d) - {"shifted"} == TABLE_MODE_KEYS | set(d["largest"])
    assert d["mode"] == d["shifted"]["mode"] == "table"
    assert m["mode"] == m["shifted"]["mode"] == "mpc"
    assert set(m) == set(d)
    assert m["posture_fallback_fraction_mean"] is None and d["posture_fallback_fraction_mean"] > 0
    for key in ("redraws", "materials", "forces_n", "planned_material"):  # the same draws
        assert m[key] == d[key] and m["shifted"][key] == d["shifted"][key]
    bad = cli(*args, "--mode", "fast")
    assert bad.exit_code == 2 and "mode 'fast'" in bad.stderr and "Traceback" not in bad.stderr
