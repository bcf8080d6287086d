"""Inputs that used to give a too-high speed or run forever are refused (issue 9 items 4, 5, 6 and 17).

* limits files: every limit finite and positive, ``q_min < q_max`` (a NaN
  ``qdd_max`` used to drop the limit: 1.551 instead of 0.780 m/s);
* material files: ``stiffness = true`` (a bool is an int in Python), non-finite
  or negative values, and 95 % intervals that exclude their own nominal value;
* robust plans and robust tables are never above the nominal ones;
* ``verify --certify`` never lowers a margin;
* options that set how long a command runs have documented maxima.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from impact.errors import InputError, TableError
from impact.material import Material, read_material
from impact.plan import Planner, PlanOptions, plan_robust
from impact.plan.robust import interval_cases
from impact.robot import READY_POSE
from impact.robot.limits import PANDA_LIMITS, load_limits
from impact.tables import Table
from impact.tables.build import build_table
from impact.tables.grid import load_grid
from impact.tables.verify import VerifyReport, certify, random_points, verify_table

READY = ",".join(repr(float(v)) for v in READY_POSE)
PLAN_FOAM = ("plan", "--q", READY, "--stiffness", "1000", "--damping", "20", "--max-penetration", "0.05")
def fast(examples: int) -> settings:
    """Few, fixed examples: deterministic (derandomize) and quick."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def one_clean_line(result) -> str:
    """The CLI's error: exit code 2, one line on stderr, no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.stderr)
    text = result.stderr.strip()
    assert "\n" not in text and "Traceback" not in text, text
    return text


# ---------------------------------------------------------------------------
# limits files (item 4)
def limits_text(**override: object) -> str:
    """The Panda's limits as a limits file; ``key=(index, value)`` or ``key=value`` replaces one entry (TOML text)."""
    lim = PANDA_LIMITS
    rows = {k: [repr(float(v)) for v in getattr(lim, k)] for k in ("q_min", "q_max", "qd_max", "qdd_max",
                                                                    "jerk_max", "tau_max")}
    scalars = {"tau_rate_max": repr(lim.tau_rate_max)}
    for key, value in override.items():
        if key in rows:
            index, text = value  # type: ignore[misc]
            rows[key][index] = text
        else:
            scalars[key] = str(value)
    lines = ['name = "arm"', "joint_names = [" + ", ".join(f'"{n}"' for n in lim.joint_names) + "]"]
    lines += [f"{k} = [{', '.join(v)}]" for k, v in rows.items()]
    lines += [f"{k} = {v}" for k, v in scalars.items()]
    return "\n".join(lines) + "\n"


def test_a_limits_file_equal_to_the_preset_gives_the_preset_and_the_same_plan(tmp_path, cli):
    path = tmp_path / "limits.toml"
    path.write_text(limits_text())
    lim = load_limits(path)
    for key in ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max", "tau_max"):
        np.testing.assert_array_equal(getattr(lim, key), getattr(PANDA_LIMITS, key))
    from_file = cli(*PLAN_FOAM, "--limits", str(path), "--json")
    preset = cli(*PLAN_FOAM, "--limits", "panda", "--json")
    assert from_file.exit_code == 0 and preset.exit_code == 0
    assert json.loads(from_file.stdout)["v_max"] == json.loads(preset.stdout)["v_max"] == pytest.approx(0.892, abs=1e-3)


BAD_LIMIT = st.sampled_from(["nan", "inf", "-inf", "0.0", "-1.5", "true", '"fast"'])


@fast(40)
@given(key=st.sampled_from(["qd_max", "qdd_max", "jerk_max", "tau_max"]), index=st.integers(0, 6), bad=BAD_LIMIT)
def test_every_bad_maximum_is_refused_naming_key_and_joint(tmp_path, key, index, bad):
    path = tmp_path / "limits.toml"
    path.write_text(limits_text(**{key: (index, bad)}))
    with pytest.raises(InputError) as err:
        load_limits(path)
    assert f"{key}[{index}] (joint panda_joint{index + 1})" in str(err.value)


@pytest.mark.parametrize("override, words", [
    ({"q_min": (2, "nan")}, "q_min[2] (joint panda_joint3)"),
    ({"q_max": (0, "inf")}, "q_max[0] (joint panda_joint1)"),
    ({"q_min": (3, "-0.05")}, "q_min[3] = -0.05 rad must be below q_max[3] = -0.0698 rad (joint panda_joint4)"),
    ({"q_min": (1, "1.7628")}, "q_min[1] = 1.7628 rad must be below q_max[1]"),
    ({"tau_rate_max": "nan"}, "tau_rate_max = nan"),
    ({"tau_rate_max": "-1000.0"}, "tau_rate_max = -1000.0 N m/s must be positive"),
    ({"tau_rate_max": "true"}, "tau_rate_max = true must be a finite number"),
])
def test_bad_positions_and_rates_are_refused(tmp_path, override, words):
    path = tmp_path / "limits.toml"
    path.write_text(limits_text(**override))
    with pytest.raises(InputError) as err:
        load_limits(path)
    assert words in str(err.value)


def test_a_bad_cartesian_limit_is_refused(tmp_path):
    path = tmp_path / "limits.toml"
    cart = ("\n[cartesian]\nvelocity = inf\nacceleration = 13.0\njerk = 6500.0\nangular_velocity = 2.5\n"
            "angular_acceleration = 25.0\nangular_jerk = 12500.0\n")
    path.write_text(limits_text() + cart)
    with pytest.raises(InputError, match=r"cartesian\.velocity = inf"):
        load_limits(path)
    path.write_text(limits_text() + cart.replace("velocity = inf\n", "velocity = 1.7\nsped = 3.0\n", 1))
    with pytest.raises(InputError, match="unknown or missing: sped"):
        load_limits(path)


def test_plan_with_a_nan_acceleration_limit_is_refused_not_planned_without_it(tmp_path, cli):
    """The issue's case: qdd_max[0] = nan used to drop the limit and plan 1.551 m/s instead of 0.780."""
    path = tmp_path / "limits.toml"
    path.write_text(limits_text(qdd_max=(0, "nan")))
    text = one_clean_line(cli(*PLAN_FOAM, "--limits", str(path)))
    assert "qdd_max[0] (joint panda_joint1) = nan" in text


# ---------------------------------------------------------------------------
# material files (items 6 and 17)
def material_text(stiffness: str = "1000.0", damping: str = "20.0", max_penetration: str = "0.05",
                  fit: str = "") -> str:
    text = (f'[material]\nname = "foam"\nstiffness = {stiffness}\ndamping = {damping}\n'
            f"max_penetration = {max_penetration}\n")
    return text + (f"[fit]\n{fit}\n" if fit else "")


@pytest.mark.parametrize("kwargs, words", [
    ({"stiffness": "true"}, "stiffness = true is not a finite number (N/m)"),
    ({"damping": "false"}, "damping = false is not a finite number (N s/m)"),
    ({"max_penetration": "true"}, "max_penetration = true is not a finite number (m)"),
    ({"stiffness": '"1000"'}, "stiffness = '1000' is not a finite number"),
    ({"stiffness": "nan"}, "stiffness = nan is not a finite number"),
    ({"stiffness": "inf"}, "stiffness = inf is not a finite number"),
    ({"damping": "-inf"}, "damping = -inf is not a finite number"),
    ({"stiffness": "-1000.0"}, "stiffness must be positive"),
    ({"stiffness": "0"}, "stiffness must be positive"),
    ({"damping": "-0.5"}, "damping must be zero or positive"),
    ({"max_penetration": "-0.01"}, "max_penetration must be zero or positive"),
    ({"fit": "stiffness_ci95 = [100.0, 200.0]", "stiffness": "4000.0"},
     "stiffness_ci95 = [100.0, 200.0] N/m does not contain the nominal stiffness 4000.0 N/m"),
    ({"fit": "damping_ci95 = [30.0, 40.0]"}, "damping_ci95 = [30.0, 40.0] N s/m does not contain the nominal damping"),
    ({"fit": "stiffness_ci95 = [nan, 2000.0]"}, "stiffness_ci95 = [nan, 2000.0] must be a list of two finite numbers"),
    ({"fit": "stiffness_ci95 = [true, 2000.0]"}, "stiffness_ci95 = [True, 2000.0] must be a list of two finite"),
    ({"fit": "stiffness_ci95 = [1100.0, 900.0]"}, "has its bounds swapped"),
    ({"fit": "stiffness_ci95 = 5"}, "stiffness_ci95 = 5 must be a list of two finite numbers"),
])
def test_bad_material_files_are_refused_naming_the_key(tmp_path, kwargs, words):
    path = tmp_path / "foam.toml"
    path.write_text(material_text(**kwargs))
    with pytest.raises(InputError) as err:
        read_material(path)
    assert str(err.value).startswith(f"material file {path}: ") and words in str(err.value)


def test_stiffness_true_is_refused_by_plan_and_by_a_grid_spec(tmp_path, cli):
    path = tmp_path / "foam.toml"
    path.write_text(material_text(stiffness="true"))
    text = one_clean_line(cli("plan", "--q", READY, "--material", str(path)))
    assert "stiffness = true" in text
    (tmp_path / "grid.toml").write_text(
        "[configuration]\nx = { min = 0.4, max = 0.5, count = 2 }\ny = { min = 0.0, max = 0.1, count = 2 }\n"
        "z = { min = 0.2, max = 0.3, count = 2 }\n[material]\nfiles = ['foam.toml']\n")
    with pytest.raises(TableError, match=r"material\.files\[0\]: .*stiffness = true"):
        load_grid(tmp_path / "grid.toml")


def test_robust_plan_with_a_box_excluding_the_nominal_is_refused(tmp_path, cli):
    """The issue's file: stiffness_ci95 = [100, 200] with stiffness = 4000 gave robust 0.4870 > nominal 0.4770."""
    path = tmp_path / "cup.toml"
    path.write_text(material_text(stiffness="4000.0", damping="30.0", max_penetration="0.01",
                                  fit="stiffness_ci95 = [100.0, 200.0]\ndamping_ci95 = [25.0, 35.0]"))
    text = one_clean_line(cli("plan", "--q", READY, "--material", str(path), "--robust"))
    assert "stiffness_ci95 = [100.0, 200.0] N/m does not contain the nominal stiffness 4000.0 N/m" in text


# ---------------------------------------------------------------------------
# robust <= nominal (item 6, invariant)
@pytest.fixture(scope="module")
def planner(robot) -> Planner:
    return Planner(robot, PlanOptions(secondary="none"))


@fast(12)
@given(k=st.floats(300.0, 8000.0), d=st.floats(0.0, 60.0), z_max=st.floats(0.005, 0.06),
       widths=st.tuples(*[st.floats(0.0, 0.6)] * 4), dq=st.lists(st.floats(-0.3, 0.3), min_size=7, max_size=7))
def test_robust_is_never_above_nominal(planner, k, d, z_max, widths, dq):
    """Random materials with asymmetric boxes around the nominal point, random configurations near the ready pose."""
    kl, kh, dl, dh = widths
    material = Material("m", k, d, z_max, stiffness_ci95=(k * (1 - 0.9 * kl), k * (1 + kh)),
                        damping_ci95=(d - 40 * dl, d + 40 * dh))
    q = np.clip(READY_POSE + np.array(dq), PANDA_LIMITS.q_min + 1e-3, PANDA_LIMITS.q_max - 1e-3)
    normal = np.array([0.0, 0.0, -1.0])
    nominal = planner.solve(q, material, normal=normal)
    robust, label = plan_robust(planner, q, material, normal=normal)
    assert robust.v_max <= nominal.v_max
    # and it is the smallest of the cases, each solved on its own
    cases = [planner.solve(q, case, normal=normal).v_max for _, case in interval_cases(material)]
    assert robust.v_max == min(cases) and label


def test_a_robust_table_is_never_above_the_nominal_table(tmp_path):
    (tmp_path / "cup.toml").write_text(material_text(
        stiffness="4000.0", damping="30.0", max_penetration="0.02",
        fit="stiffness_ci95 = [3000.0, 4100.0]\ndamping_ci95 = [2.0, 31.0]"))
    (tmp_path / "grid.toml").write_text(
        "[configuration]\nx = { min = 0.40, max = 0.50, count = 2 }\ny = { min = -0.05, max = 0.05, count = 2 }\n"
        "z = { min = 0.20, max = 0.30, count = 2 }\nposture_tolerance = 0.0\n[material]\nfiles = ['cup.toml']\n"
        "[build]\ninterior = 'centres'\n")
    spec = load_grid(tmp_path / "grid.toml")
    build_table(spec, tmp_path / "nominal.table", workers=1, progress=False)
    build_table(spec.with_robust(True), tmp_path / "robust.table", workers=1, progress=False)
    nominal, robust = Table.open(tmp_path / "nominal.table"), Table.open(tmp_path / "robust.table")
    for channel in ("v_max", "v_safe"):
        assert np.all(np.asarray(robust.channel(channel)) <= np.asarray(nominal.channel(channel))), channel
    points = random_points(nominal, 50, seed=1)
    assert np.all(robust.lookup(points).value <= nominal.lookup(points).value)


# ---------------------------------------------------------------------------
# certify never lowers a margin (item 5, invariant)
SMALL_GRID = ("[configuration]\nx = { min = 0.40, max = 0.50, count = 2 }\ny = { min = -0.05, max = 0.05, count = 2 }\n"
              "z = { min = 0.20, max = 0.30, count = 2 }\nposture_tolerance = 0.0\n[material]\nfiles = ['dice.toml']\n"
              "[build]\ninterior = 'none'\n")


@dataclass(frozen=True)
class Small:
    grid: Path
    data: bytes  # the table's bytes (margin 0)
    report: VerifyReport  # a real one-sample verification of it


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Small:
    folder = tmp_path_factory.mktemp("certify")
    (folder / "dice.toml").write_text(material_text())
    (folder / "grid.toml").write_text(SMALL_GRID)
    build_table(load_grid(folder / "grid.toml"), folder / "t.table", workers=1, progress=False)
    report, _ = verify_table(folder / "t.table", 1, seed=0)
    return Small(folder / "grid.toml", (folder / "t.table").read_bytes(), report)


@pytest.fixture
def small_table(small) -> bytes:
    return small.data


def test_recertifying_with_one_sample_keeps_the_margin(tmp_path, small, cli):
    """The issue's case: a certified 0.04 m/s margin was replaced by 0 after `verify --samples 1 --certify`."""
    path = tmp_path / "t.table"
    path.write_bytes(small.data)
    assert certify(path, replace(small.report, raw_worst_overshoot=0.02), safety_factor=2.0) == pytest.approx(0.04)
    report1, _ = verify_table(path, 1, seed=5)
    assert report1.raw_worst_overshoot < 0.02  # this run alone would certify less
    assert certify(path, report1) == pytest.approx(0.04)
    table = Table.open(path)
    assert table.margin == pytest.approx(0.04)
    assert table.metadata["certification"]["previous_margin"] == pytest.approx(0.04)
    assert table.metadata["certification"]["measured_margin"] < 0.04
    assert len(table.metadata["certification_history"]) == 1
    # the CLI the same way
    result = cli("tables", "verify", str(path), "--samples", "1", "--certify", "--workers", "1", "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["certified_margin"] == pytest.approx(0.04)
    table = Table.open(path)
    assert table.margin == pytest.approx(0.04)
    raw = table.with_margin(0.0)
    points = random_points(raw, 20, seed=2)
    np.testing.assert_allclose(table.lookup(points).value, np.maximum(0.0, raw.lookup(points).value - 0.04),
                               atol=1e-7)


@fast(15)
@given(runs=st.lists(st.tuples(st.floats(-0.05, 0.05), st.floats(1.0, 3.0)), min_size=1, max_size=5))
def test_certify_never_lowers_the_margin(tmp_path, small, runs):
    """Any sequence of certifications: the margin after each is max(previous, factor x max(0, overshoot))."""
    path = tmp_path / "t.table"
    path.write_bytes(small.data)
    margin = Table.open(path).margin
    assert margin == 0.0
    for overshoot, factor in runs:
        expected = max(margin, factor * max(0.0, overshoot))
        got = certify(path, replace(small.report, raw_worst_overshoot=overshoot), safety_factor=factor)
        assert got == expected >= margin and Table.open(path).margin == expected
        margin = got
    assert margin == max([0.0] + [f * max(0.0, o) for o, f in runs])


def test_a_rebuild_starts_from_margin_zero(tmp_path, small):
    """Only a rebuild resets the margin: the build writes a fresh table, the same bytes as the first build."""
    path = tmp_path / "t.table"
    path.write_bytes(small.data)
    certify(path, replace(small.report, raw_worst_overshoot=0.01))
    assert Table.open(path).margin == pytest.approx(0.02)
    build_table(load_grid(small.grid), path, workers=1, progress=False, force=True)
    assert Table.open(path).margin == 0.0 and path.read_bytes() == small.data


# ---------------------------------------------------------------------------
# options that would run forever (item 17)
def test_at_most_accepts_the_maximum_and_refuses_above():
    from impact.cli.bounds import at_most

    at_most("--horizon", 1000, 1000, "steps")
    at_most("--duration", None, 3600.0, "s")
    with pytest.raises(InputError, match=r"--horizon 1001 steps is more than the maximum 1000 steps"):
        at_most("--horizon", 1001, 1000, "steps")
    with pytest.raises(InputError, match="give a finite value"):
        at_most("--duration", math.inf, 3600.0, "s")


@pytest.mark.parametrize("args, words", [
    ((*PLAN_FOAM, "--horizon", "100000000"), "--horizon 100000000 steps is more than the maximum 1000 steps"),
    ((*PLAN_FOAM, "--substeps", "5000"), "--substeps 5000 is more than the maximum 200"),
    ((*PLAN_FOAM, "--dt", "25"), "--dt 25 s is more than the maximum 1 s"),
    ((*PLAN_FOAM, "--between-samples", "fine", "--horizon", "1000", "--substeps", "200"),
     "--horizon x --substeps 200000 constrained points is more than the maximum 20000"),
    (("simulate", "logs", "-o", "{tmp}/log.csv", "--format", "csv", "--duration", "1e9"),
     "--duration 1e+09 s is more than the maximum 3600 s"),
    (("simulate", "logs", "-o", "{tmp}/log.csv", "--format", "csv", "--repetitions", "1000000"),
     "--repetitions 1000000 is more than the maximum 1000"),
    (("simulate", "impact", "--material", "{tmp}/foam.toml", "--duration", "1e6"),
     "--duration 1e+06 s is more than the maximum 600 s"),
    (("simulate", "impact", "--material", "{tmp}/foam.toml", "--settle", "1e6"),
     "--settle 1e+06 s is more than the maximum 600 s"),
    (("simulate", "campaign", "--table", "{tmp}/t.table", "--n", "100000000"),
     "--n 100000000 runs is more than the maximum 10000 runs"),
    (("tables", "verify", "{tmp}/t.table", "--samples", "10000000"),
     "--samples 10000000 is more than the maximum 100000"),
    (("tables", "build", "{tmp}/grid.toml", "-o", "{tmp}/out.table", "--workers", "100000"),
     "--workers 100000 processes is more than the maximum 1024 processes"),
])
def test_options_that_would_run_forever_are_refused_at_once(tmp_path, cli, small_table, args, words):
    import time

    (tmp_path / "foam.toml").write_text(material_text())
    (tmp_path / "t.table").write_bytes(small_table)
    (tmp_path / "grid.toml").write_text(
        "[configuration]\nx = { min = 0.40, max = 0.50, count = 2 }\ny = { min = -0.05, max = 0.05, count = 2 }\n"
        "z = { min = 0.20, max = 0.30, count = 2 }\n[material]\nfiles = ['foam.toml']\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    start = time.monotonic()
    text = one_clean_line(cli(*(a.replace("{tmp}", str(tmp_path)) for a in args)))
    assert time.monotonic() - start < 20.0  # refused before any work (the robot model may load)
    assert words in text
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
