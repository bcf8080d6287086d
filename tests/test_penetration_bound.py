"""A penetration limit past 0.5 m is refused everywhere a material enters (impact.bounds.MAX_PENETRATION).

The danger it closes: a depth in millimetres read as metres. Past a few decimetres the penetration limit
binds nothing and the plan runs at the speed the joint limits alone allow, status ok. The first test
measures that with the real planner (the exact LP of eq. 15), so the bound's reason is a figure, not a claim.
"""
from __future__ import annotations

import json
import tomllib

import pytest

from conftest import DICE_GRID, run_cli
from impact.bounds import MAX_PENETRATION
from impact.errors import ImpactError, InputError
from impact.identify.options import IdentifyOptions
from impact.material import Material
from impact.tables.grid import parse_grid

PLAN = ["plan", "--stiffness", "1000", "--damping", "20", "--position", "0.45,0,0.3", "--json"]


def _v_max(z_max: str) -> float:
    r = run_cli(*PLAN, "--max-penetration", z_max)
    assert r.exit_code == 0, r.stderr
    return float(json.loads(r.stdout)["v_max"])


def test_a_depth_in_millimetres_would_plan_about_three_times_too_fast_and_is_refused():
    metres, at_bound = _v_max("0.02"), _v_max(str(MAX_PENETRATION))
    assert at_bound > 2.5 * metres  # 20 mm: 0.52 m/s; past the bound the penetration binds nothing (1.59 m/s)
    r = run_cli(*PLAN, "--max-penetration", "20")
    assert r.exit_code == 2 and "max_penetration = 20 m is past 0.5 m" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("z_max", [0.5000001, 20.0, 1e308])
def test_a_material_past_the_bound_is_refused(z_max):
    with pytest.raises(InputError, match="max_penetration = .* m is past 0.5 m"):
        Material("foam", 1000.0, 20.0, z_max)
    with pytest.raises(InputError, match="max_penetration"):
        IdentifyOptions(max_penetration=z_max)
    Material("foam", 1000.0, 20.0, MAX_PENETRATION)  # the bound itself is a value
    IdentifyOptions(max_penetration=MAX_PENETRATION)


def test_a_material_file_past_the_bound_is_refused(tmp_path):
    (tmp_path / "mm.toml").write_text("[material]\nname = 'mm'\nstiffness = 1000.0\ndamping = 20.0\n"
                                      "max_penetration = 20.0\n")
    r = run_cli(*PLAN[:1], "--material", str(tmp_path / "mm.toml"), "--position", "0.45,0,0.3")
    assert r.exit_code == 2 and "past 0.5 m" in r.stderr and r.stdout == ""


@pytest.mark.parametrize("value", ["20.0", "{ min = 0.01, max = 0.6, count = 2 }"])
def test_a_grid_spec_past_the_bound_is_refused(value):
    data = tomllib.loads(DICE_GRID)
    data["material"] = tomllib.loads(f"stiffness = {{ min = 500.0, max = 1500.0, count = 2 }}\ndamping = 20.0\n"
                                      f"max_penetration = {value}\n")
    with pytest.raises(ImpactError, match="material.max_penetration"):
        parse_grid(data)
    data["material"]["max_penetration"] = 0.05
    assert parse_grid(data).material_axes[0].name == "stiffness"
