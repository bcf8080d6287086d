"""Accuracy on every sample log (manifest truth) and interval coverage on noisy variants
generated here with the simulator and the log writers."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from impact.identify.pipeline import IdentifyOptions, identify_log
from impact.identify.readers import read_log

SAMPLE_LOGS = Path(__file__).resolve().parents[1] / "sample_logs"
MANIFEST = SAMPLE_LOGS / "manifest.toml"


def _entries():
    if not MANIFEST.is_file():
        return []
    return tomllib.loads(MANIFEST.read_text())["logs"]


@pytest.mark.parametrize("entry", _entries(), ids=lambda e: e["file"])
def test_every_sample_log_within_two_percent(entry, robot, cli, tmp_path):
    truth = entry["ground_truth"]
    out = tmp_path / "m.toml"
    r = cli("identify", str(SAMPLE_LOGS / entry["file"]), "--json", "-o", str(out),
            "--max-penetration", str(truth["max_penetration_m"]))
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    k, d = doc["stiffness"], doc["damping"]
    assert k == pytest.approx(truth["stiffness_N_per_m"], rel=0.02)
    assert d == pytest.approx(truth["damping_Ns_per_m"], rel=0.02)
    from impact.material import read_material

    m = read_material(out)
    assert (m.stiffness, m.damping) == (k, d)
    assert m.stiffness_ci95[0] < k < m.stiffness_ci95[1]
    assert doc["provenance"]["inputs"][0]["sha256"]
    assert doc["fit"]["rls_batch_relative_difference"] < 1e-9


@pytest.fixture(scope="module")
def noisy_logs(robot, tmp_path_factory):
    """Two variants: more noise and a large bias in the tool frame; a clock offset at 1 kHz force."""
    from impact.logs.writers import write_log
    from impact.sim.learning import ProcedureConfig, simulate_learning
    from impact.sim.pairs import FOAM, SUCTION
    from impact.sim.sensors import SensorConfig

    folder = tmp_path_factory.mktemp("noisy")
    variants = {
        "noise_bias_tool": (FOAM, SensorConfig(force_noise_n=0.8, velocity_noise_rad_s=4e-3, encoder_noise_rad=5e-5,
                                               force_bias_n=(2.5, -1.5, 4.0), wrench_frame="panda_hand_tcp", seed=11),
                            "rosbag2-sqlite3"),
        "clock_offset": (SUCTION, SensorConfig(force_rate_hz=1000.0, clock_offset_s=0.006, force_noise_n=0.5,
                                               force_bias_n=(-1.0, 0.5, 2.0), seed=12), "mcap"),
    }
    out = {}
    for name, (pair, sensors, fmt) in variants.items():
        log = simulate_learning(robot, pair, ProcedureConfig(), sensors)
        path = folder / (name + (".mcap" if fmt == "mcap" else ""))
        write_log(log, path, fmt)
        out[name] = (path, pair)
    return out


@pytest.mark.parametrize("name", ["noise_bias_tool", "clock_offset"])
def test_noisy_variants_intervals_contain_truth(noisy_logs, robot, name):
    path, pair = noisy_logs[name]
    res = identify_log(read_log([path]), lambda: robot, IdentifyOptions())
    lo, hi = res.stats.stiffness_ci95
    assert lo <= pair.stiffness <= hi, (res.stiffness, res.stats.stiffness_ci95)
    lo, hi = res.stats.damping_ci95
    assert lo <= pair.damping <= hi, (res.damping, res.stats.damping_ci95)
    if name == "clock_offset":
        assert res.clock_offset_s == pytest.approx(0.006, abs=1e-6)
    else:
        assert np.linalg.norm(res.bias.force - [2.5, -1.5, 4.0]) < 0.3


def test_clock_offset_ignored_biases_damping(noisy_logs, robot):
    """Without the alignment each force sample is stamped 6 ms late, so the force seems to lag
    the motion: d comes out low by about k * 6 ms (f(t - dt) ~ k z + (d - k dt) zd)."""
    path, pair = noisy_logs["clock_offset"]
    res = identify_log(read_log([path]), lambda: robot, IdentifyOptions(time="header"))
    assert res.damping - pair.damping == pytest.approx(-pair.stiffness * 0.006, rel=0.25)


def test_three_ways_agree(robot):
    """Pose (no model), joints (model, J qd) and torques (pinv(J^T) tau_ext) on one log."""
    path = SAMPLE_LOGS / "foam_rosbag2_mcap"
    assert path.exists(), f"committed sample log {path} is missing; regenerate with sample_logs/regenerate.py"
    log = read_log([path])
    ks = {m: identify_log(log, lambda: robot, IdentifyOptions(method=m)).stiffness for m in ("pose", "joints", "torques")}
    for k in ks.values():
        assert k == pytest.approx(1000.0, rel=0.02)


def test_material_without_damping_gives_d_zero_or_small(robot, tmp_path):
    """A purely elastic material (d = 0): a slightly negative, insignificant damping estimate
    is refitted with d = 0 and said so; k stays within 2 %."""
    from impact.logs.writers import write_log
    from impact.sim.learning import ProcedureConfig, simulate_learning
    from impact.sim.pairs import contact_pair
    from impact.sim.sensors import SensorConfig

    pair = contact_pair("custom", stiffness=1500.0, damping=0.0, max_penetration=0.03)
    log = simulate_learning(robot, pair, ProcedureConfig(impact_velocities=(0.2, 0.3)), SensorConfig(seed=23))
    path = tmp_path / "elastic.csv"
    write_log(log, path, "csv")
    res = identify_log(read_log([path]), lambda: robot, IdentifyOptions())
    assert res.stiffness == pytest.approx(1500.0, rel=0.02)
    # with this seed the free estimate is slightly negative (-0.05 N s/m, interval across 0)
    assert res.damping == 0.0
    assert any("negative but not significantly" in w for w in res.warnings)
    assert res.stats.damping_ci95[0] < 0.0 < res.stats.damping_ci95[1]
