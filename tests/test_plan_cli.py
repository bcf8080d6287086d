"""`impact plan` end to end: output, files, robust mode, and every kind of bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest
import tomli_w

from impact.material import Material, MaterialDocument, write_material
from impact.plan import PlanOptions, Planner
from impact.robot import READY_POSE

Q = ",".join(f"{v:.10f}" for v in READY_POSE)
DICE = ["--stiffness", "1000", "--damping", "20", "--max-penetration", "0.05"]


def test_json_output_matches_the_library(cli, robot):
    r = cli("plan", "--q", Q, *DICE, "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("v_max", "binding", "effective_mass", "polygon", "trajectory"):
        assert key in out
    ref = Planner(robot, PlanOptions()).solve(READY_POSE, Material("x", 1000.0, 20.0, 0.05))
    assert np.isclose(out["v_max"], ref.v_max, rtol=1e-6)
    assert np.isclose(out["effective_mass"], ref.effective_mass, rtol=1e-9)
    assert out["binding_detail"] == ref.binding_detail
    assert len(out["trajectory"]["z"]) == 21 and len(out["trajectory"]["f"]) == 20
    assert np.asarray(out["polygon"]["vertices"]).shape[1] == 2
    assert "between_samples" in out


def test_human_output_and_plot(cli, tmp_path):
    png = tmp_path / "plan.png"
    r = cli("plan", "--q", Q, *DICE, "--plot", str(png))
    assert r.exit_code == 0, r.stderr
    assert "v_max" in r.stdout and "binding limit" in r.stdout and "effective mass" in r.stdout
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = cli("plan", "--q", Q, *DICE, "--plot", str(png))
    assert again.exit_code == 2 and "exists" in again.stderr
    assert cli("plan", "--q", Q, *DICE, "--plot", str(png), "--force").exit_code == 0


def test_material_file_and_robust(cli, tmp_path):
    path = tmp_path / "foam.toml"
    mat = Material("foam", 1000.0, 20.0, 0.02, stiffness_ci95=(800.0, 1300.0), damping_ci95=(10.0, 30.0))
    write_material(path, MaterialDocument(mat))
    nominal = json.loads(cli("plan", "--q", Q, "--material", str(path), "--json").stdout)
    r = cli("plan", "--q", Q, "--material", str(path), "--robust", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["robust"]["nominal_v_max"] == pytest.approx(nominal["v_max"], rel=1e-9)
    assert out["v_max"] <= nominal["v_max"] + 1e-12
    assert "stiffness" in out["robust"]["case"]
    plain = tmp_path / "plain.toml"
    write_material(plain, MaterialDocument(Material("plain", 1000.0, 20.0, 0.02)))
    r = cli("plan", "--q", Q, "--material", str(plain), "--robust")
    assert r.exit_code == 2 and "interval" in r.stderr


def test_position_by_inverse_kinematics(cli):
    r = cli("plan", "--position", "0.5,0,0.25", *DICE, "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert np.allclose(out["tool_position"], [0.5, 0, 0.25], atol=1e-4)
    assert out["v_max"] > 0.3


def test_infeasible_is_not_an_error(cli, tmp_path, robot):
    lim = robot.limits
    doc = {"name": "weak", "joint_names": list(lim.joint_names), "tau_rate_max": lim.tau_rate_max}
    for key in ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max"):
        doc[key] = getattr(lim, key).tolist()
    doc["tau_max"] = (lim.tau_max * 0.1).tolist()
    path = tmp_path / "weak.toml"
    path.write_text(tomli_w.dumps(doc))
    r = cli("plan", "--q", Q, *DICE, "--limits", str(path), "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["v_max"] == 0.0 and out["status"] == "infeasible" and "torque" in out["reason"]
    human = cli("plan", "--q", Q, *DICE, "--limits", str(path))
    assert human.exit_code == 0 and "infeasible" in human.stdout


@pytest.mark.parametrize("args, message", [
    (["--q", "0,0,0,0,0,0,0", *DICE], "outside the joint limits"),
    (["--q", "0,0,0", *DICE], "expected 7"),
    (["--q", Q, "--position", "0.5,0,0.3", *DICE], "exactly one"),
    (["--q", Q, "--stiffness", "-5", "--damping", "20", "--max-penetration", "0.05"], "stiffness must be positive"),
    (["--q", Q, "--stiffness", "1000", "--damping", "20"], "give a material"),
    (["--q", Q, "--material", "/nonexistent/foam.toml"], "not found"),
    (["--q", Q, *DICE, "--normal", "0,0,0"], "no direction"),
    (["--q", Q, *DICE, "--solver", "osqp"], "unknown solver"),
    (["--position", "3,0,0.3", *DICE], ""),
])
def test_bad_input_is_one_clear_message(cli, args, message):
    r = cli("plan", *args)
    assert r.exit_code == 2, (r.exit_code, r.stderr)
    assert "Traceback" not in r.stderr and message in r.stderr


def test_malformed_material_file(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[material\nstiffness = ")
    r = cli("plan", "--q", Q, "--material", str(bad))
    assert r.exit_code == 2 and "TOML" in r.stderr
    missing = tmp_path / "missing.toml"
    missing.write_text("[material]\nstiffness = 1000.0\n")
    r = cli("plan", "--q", Q, "--material", str(missing))
    assert r.exit_code == 2 and "damping" in r.stderr
