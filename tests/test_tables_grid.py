"""Grid spec validation: every mistake is refused before any work, naming the key."""
from __future__ import annotations

from pathlib import Path

import pytest

from impact.errors import TableError
from impact.material import Material, MaterialDocument, write_material
from impact.tables.grid import GridSpec, load_grid

GOOD = """
[configuration]
x = { min = 0.35, max = 0.55, count = 3 }
y = { min = -0.1, max = 0.1, count = 3 }
z = { min = 0.15, max = 0.3, count = 2 }
[material]
files = ["dice.toml"]
"""


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    write_material(tmp_path / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    write_material(tmp_path / "cup.toml", MaterialDocument(
        Material("cup", 3000.0, 10.0, 0.01, stiffness_ci95=(2800.0, 3200.0), damping_ci95=(9.0, 11.0))))
    return tmp_path


def spec_error(folder: Path, text: str) -> str:
    path = folder / "grid.toml"
    path.write_text(text)
    with pytest.raises(TableError) as info:
        load_grid(path)
    return str(info.value)


def test_good_spec_round_trips_through_json(folder):
    (folder / "grid.toml").write_text(GOOD)
    spec = load_grid(folder / "grid.toml")
    assert spec.node_count() == 3 * 3 * 2 * 1
    assert spec.materials[0].stiffness == 1000.0 and spec.normal == (0.0, 0.0, -1.0)
    again = GridSpec.from_json(spec.to_json())
    assert again == spec and again.digest() == spec.digest()
    # defaults are the paper's parameters
    assert (spec.horizon, spec.dt, spec.force, spec.solver) == (20, 0.025, 60.0, "daqp")


@pytest.mark.parametrize("text, key", [
    (GOOD + "\n[planer]\nhorizon = 10\n", "planer"),
    (GOOD + "\n[planner]\nhorizont = 10\n", "planner.horizont"),
    (GOOD.replace("count = 2 }", "count = 2, step = 0.1 }"), "configuration.z.step"),
    (GOOD.replace("min = 0.15, max = 0.3", "min = 0.3, max = 0.15"), "configuration.z.min"),
    (GOOD.replace("count = 2 }", "count = 1 }"), "configuration.z.count"),
    (GOOD.replace("z = { min = 0.15, max = 0.3, count = 2 }\n", ""), "configuration.z"),
    (GOOD.replace("max = 0.1, count = 3", "max = 0.1"), "configuration.y.count"),
    (GOOD.replace('files = ["dice.toml"]', 'files = ["nothere.toml"]'), "material.files[0]"),
    (GOOD + "\n[planner]\ndt = -0.01\n", "planner.dt"),
    (GOOD + "\n[planner]\nhorizon = 0\n", "planner.horizon"),
    (GOOD + "\n[contact]\nnormal = [0, 0, 0]\n", "contact.normal"),
    (GOOD + "\n[build]\ninterior = 'some'\n", "build.interior"),
    (GOOD.replace("[configuration]", "[configuration]\nik_posture_gain = 1.5"), "configuration.ik_posture_gain"),
    (GOOD + "\n[planner]\nsolver = 'osqp-fast'\n", "osqp-fast"),
    (GOOD + "\n[planner]\nbetween_samples = 'sometimes'\n", "between_samples"),
    (GOOD + "\n[build]\nrobust = true\n", "95 %"),  # dice has no intervals
    (GOOD.replace('files = ["dice.toml"]', 'files = ["dice.toml", "dice.toml"]'), "appears twice"),
    (GOOD.replace('files = ["dice.toml"]',
                  'stiffness = { min = -5.0, max = 100.0, count = 3 }\ndamping = 2.0\nmax_penetration = 0.01'),
     "material.stiffness"),
    (GOOD.replace('files = ["dice.toml"]', 'stiffness = 1000.0\ndamping = 2.0'), "material.max_penetration"),
    (GOOD.replace('files = ["dice.toml"]', 'stiffness = 1000.0\ndamping = 2.0\nmax_penetration = 0.01'),
     "every material parameter is fixed"),
    ("[material]\nfiles = ['dice.toml']\n", "[configuration]"),
    ("[configuration]\nmode = 'joint'\njoints = { panda_joint2 = { min = -2.0, max = 0.0, count = 3 } }\n"
     "[material]\nfiles = ['dice.toml']\n", "configuration.joints.panda_joint2"),  # -2.0 below -1.7628
    ("[configuration]\nmode = 'joint'\njoints = { elbow = { min = -1.0, max = 0.0, count = 3 } }\n"
     "[material]\nfiles = ['dice.toml']\n", "configuration.joints.elbow"),
    (GOOD.replace("count = 2 }", "count = 2000 }").replace("count = 3 }", "count = 300 }"), "lower some axis counts"),
    ("[configuration]\nmode = 'joint'\njoints = { " + ", ".join(
        f"panda_joint{i} = {{ min = 1.0, max = 1.1, count = 2 }}" for i in (1, 2, 3, 5, 6, 7)) + " }\n"
     "[material]\nstiffness = { min = 100.0, max = 200.0, count = 2 }\n"
     "damping = { min = 1.0, max = 2.0, count = 2 }\nmax_penetration = { min = 0.01, max = 0.02, count = 2 }\n",
     "at most 8"),
])
def test_bad_specs_are_refused_naming_the_key(folder, text, key):
    assert key in spec_error(folder, text)


def test_robust_needs_intervals_and_accepts_them(folder):
    text = GOOD.replace('"dice.toml"', '"cup.toml"') + "\n[build]\nrobust = true\n"
    (folder / "grid.toml").write_text(text)
    assert load_grid(folder / "grid.toml").robust
    (folder / "g2.toml").write_text(GOOD)
    with pytest.raises(TableError, match="95 %"):
        load_grid(folder / "g2.toml").with_robust(True)  # the --robust switch is checked as well


def test_cli_refuses_a_bad_spec_before_any_work(folder, cli):
    bad = folder / "bad.toml"
    bad.write_text(GOOD + "\n[planner]\nsolvr = 'daqp'\n")
    out = folder / "t.tbl"
    result = cli("tables", "build", str(bad), "-o", str(out))
    assert result.exit_code == 2
    assert "planner.solvr" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists() and not Path(str(out) + ".parts").exists()


def test_the_documented_example_is_a_valid_spec():
    spec = load_grid(Path(__file__).resolve().parents[1] / "docs" / "grid-example.toml")
    assert [a.name for a in spec.continuous_axes] == ["x", "y", "z", "stiffness", "damping"]
    assert spec.material_fixed == {"max_penetration": 0.03}
    assert spec.node_count() == 20 * 20 * 10 * 6 * 4
