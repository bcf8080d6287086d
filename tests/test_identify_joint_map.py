"""--joint-map mistakes are refused, not fitted: a map that names one model joint twice, a map the method chooser
would otherwise drop in favour of the tool pose, and kinematics so wrong that the fit determines nothing."""
from __future__ import annotations

import json

from conftest import SAMPLE_LOGS, run_cli

LOG = str(SAMPLE_LOGS / "foam_rosbag2_mcap")


def test_a_map_onto_a_joint_the_log_already_has_is_refused():
    """panda_joint2=panda_joint1 left two columns named panda_joint1 and none panda_joint2: the chooser
    took the tool pose instead, with a note only, so the map the user gave was silently not used."""
    r = run_cli("identify", LOG, "--joint-map", "panda_joint2=panda_joint1")
    assert r.exit_code == 2 and "Traceback" not in r.stderr
    assert "more than one joint is named panda_joint1 (after --joint-map)" in r.stderr
    assert "map each model joint once" in r.stderr


def test_swapped_joints_give_an_undetermined_fit_not_a_file_error():
    """Joints 1 and 2 swapped: the kinematics are wrong, the fit's intervals have no ends. The message says
    so (before: 'stiffness_ci95 = [-inf, inf] must be two finite numbers', the material file's check)."""
    r = run_cli("identify", LOG, "--joint-map", "panda_joint1=panda_joint2,panda_joint2=panda_joint1", "--json")
    assert r.exit_code == 2 and r.stdout == ""
    assert "the fit leaves the stiffness" in r.stderr and "undetermined" in r.stderr and "--joint-map" in r.stderr


def test_a_correct_map_changes_nothing():
    plain = run_cli("identify", LOG, "--json")
    mapped = run_cli("identify", LOG, "--joint-map", "panda_joint1=panda_joint1", "--json")
    assert plain.exit_code == mapped.exit_code == 0
    assert json.loads(plain.stdout)["material"] == json.loads(mapped.stdout)["material"]
