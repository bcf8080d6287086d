"""Every log under ../shared/real_logs (recorded by other people's software) is read by
`impact identify` with default options, and either fits or fails with its precise reason.
A log added there without an entry here fails the inventory test."""
from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

# log (relative to real_logs) -> None when it fits with defaults, else the reason it must give
EXPECT: dict[str, str | None] = {
    "ros1_iiwa_tissue/forearm_r2.bag": None,
    "ros1_franka_state/calib_0308.bag": "no contact found",  # a robot standing still: largest force 0.088 N
    "ros1_iiwa_joint_wrench/torque_diff.bag": "joint names do not match",  # iiwa joints, no iiwa model, no pose
    "rosbag2/test_bag_sqlite3": "do not overlap in time",  # two messages per topic, different clocks
    "rosbag2/test_bag_mcap": "do not overlap in time",
    "rosbag2/assembled_file_compression": "no robot topics",
    "rosbag2/assembled_message_compression": "no robot topics",
}


def _logs(base):
    """Every ROS 1 bag and every rosbag2 folder (message definitions are not logs)."""
    found = {str(p.relative_to(base)) for p in base.rglob("*.bag")}
    found |= {str(p.parent.relative_to(base)) for p in base.rglob("metadata.yaml")}
    return found


def test_inventory_every_real_log_has_an_expectation(shared_dir):
    assert _logs(shared_dir / "real_logs") == set(EXPECT)


@pytest.mark.parametrize("rel", [k for k, v in EXPECT.items() if v is not None])
def test_real_log_fails_with_its_precise_reason(shared_dir, cli, tmp_path, rel):
    out = tmp_path / "m.toml"
    r = cli("identify", str(shared_dir / "real_logs" / rel), "-o", str(out))
    assert r.exit_code == 2, r.stderr
    assert EXPECT[rel] in r.stderr and "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.startswith("error:")]) == 1
    assert not out.exists()
    if rel.endswith("calib_0308.bag"):
        assert "largest force seen is 0.088 N" in r.stderr
    if rel.endswith("torque_diff.bag"):
        assert "iiwa_joint_1" in r.stderr and "--joint-map" in r.stderr


@pytest.fixture(scope="module")
def tissue(shared_dir, tmp_path_factory):
    from conftest import run_cli

    folder = tmp_path_factory.mktemp("tissue")
    out, png = folder / "forearm.toml", folder / "forearm.png"
    r = run_cli("identify", str(shared_dir / "real_logs/ros1_iiwa_tissue/forearm_r2.bag"), "-o", str(out),
                "--plot", str(png))
    return r, out, png


def test_tissue_bag_fits_with_defaults(tissue):
    """A real iiwa pressing a probe into a forearm: swapped pose frame ids, a wrench in the tool
    frame, ~160 Hz stamps out of order, velocities differentiated from the poses."""
    r, out, png = tissue
    assert r.exit_code == 0, r.stderr
    doc = tomllib.loads(out.read_text())
    m, fit = doc["material"], doc["fit"]
    assert m["stiffness"] > 0 and m["damping"] >= 0
    assert fit["method"] == "pose" and 0.0 < fit["r2"] < 1.0
    # an independent look at the same numbers: the forearm gave about 7.5 N over about 15 mm of travel
    assert 100.0 < m["stiffness"] < 2000.0
    assert "look swapped" in " ".join(fit["notes"])
    assert fit["wrench_frame"].startswith("the tool frame")
    shown = r.stdout + r.stderr  # the summary (stdout without --json) and the warnings (stderr)
    assert "wrench frame:" in shown and "per-segment stiffness:" in shown and "R^2" in shown
    assert "warning:" in r.stderr and "with depth" in r.stderr
    warnings = " ".join(fit["warnings"])
    assert "Kelvin-Voigt model explains" in warnings and "times the sensor noise" in warnings
    assert "with depth" in warnings  # whether the stiffness grows (or falls) with depth
    trend = fit["depth_trend"]
    assert trend["significant"] and trend["stiffness_shallow"] != trend["stiffness_deep"]
    ub = fit["upper_bound"]
    assert ub["stiffness"] >= m["stiffness"]
    # loading and unloading fitted apart: the tissue lets go far more softly than it is pressed (hysteresis)
    phases = {ph["phase"]: ph for ph in fit["phases"]}
    assert set(phases) == {"loading", "unloading"}
    assert phases["unloading"]["stiffness"] < 0.75 * phases["loading"]["stiffness"]
    assert "loading and unloading differ" in warnings
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the same plot as the other logs


def test_tissue_safe_planning_options(shared_dir, cli, tmp_path):
    """--upper-bound writes a material whose force bounds 99 % of the observed samples from above;
    --depth-range fits k over the depths given."""
    bag = str(shared_dir / "real_logs/ros1_iiwa_tissue/forearm_r2.bag")
    r = cli("identify", bag, "--upper-bound", "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    ub = doc["fit"]["upper_bound"]
    assert doc["stiffness"] == pytest.approx(ub["stiffness"]) and ub["written_as_material"]
    lo, hi = doc["fit"]["stiffness_ci95"]
    assert lo <= doc["stiffness"] <= hi and doc["fit"]["least_squares_stiffness"] < doc["stiffness"]
    out = tmp_path / "ub.toml"
    assert cli("identify", bag, "--upper-bound", "-o", str(out)).exit_code == 0
    from impact.material import read_material

    mat = read_material(out)  # the file reads back (its interval holds its nominal, for plan --robust)
    assert mat.stiffness == pytest.approx(ub["stiffness"]) and mat.stiffness_ci95[1] == pytest.approx(ub["stiffness"])
    from impact.identify.pipeline import IdentifyOptions, identify_log
    from impact.identify.readers import read_log

    res = identify_log(read_log([bag]), None, IdentifyOptions())
    z, zd, f = res.data.z, res.data.zd, res.data.f
    sel = z >= ub["min_depth_m"]
    bound = ub["stiffness"] * z[sel] + ub["damping"] * zd[sel] + 2 * res.noise_n
    assert np.mean(f[sel] <= bound) >= 0.99
    r = cli("identify", bag, "--depth-range", "0.006,0.012", "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["fit"]["depth_range_m"] == [0.006, 0.012] and doc["stiffness"] > 0
    r = cli("identify", bag, "--depth-range", "0.05,0.06")
    assert r.exit_code == 2 and "--depth-range" in r.stderr and "observed penetrations" in r.stderr
