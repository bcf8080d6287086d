"""Wrench frames, pose frame ids and quaternion interpolation.

A wrench in a frame that turns with the tool is generated here from a simulated log by
turning the sensor frame with a known, time-varying rotation (the logged orientation and the
wrench are made consistent with it), so that reading it in the wrong frame is visibly wrong.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation, Slerp

from impact.errors import LogError
from impact.identify.pipeline import IdentifyOptions, identify_log, slerp_quaternions
from impact.identify.simulated import log_data
from impact.identify.streams import PoseStream
from pathlib import Path

SAMPLES = Path(__file__).resolve().parents[1] / "sample_logs"


# -- quaternions ------------------------------------------------------------
def test_slerp_aligns_hemispheres_and_matches_scipy():
    """Neighbours of opposite sign (the same rotation, w near 0 as in forearm_r2.bag): the
    interpolated rotation lies between them; component averaging would turn it by 180 deg."""
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 21)
    rots = Rotation.from_rotvec(np.column_stack([np.pi * np.ones(21), 0.02 * rng.normal(size=21), 0.01 * t]) *
                                np.array([[0.999, 1.0, 1.0]]))
    q = rots.as_quat()
    q[1::2] *= -1.0  # flip every other sign: same rotations
    t_dst = np.sort(rng.uniform(0.0, 1.0, 200))
    ours = Rotation.from_quat(slerp_quaternions(t, q, t_dst))
    ref = Slerp(t, rots)(t_dst)  # scipy, on rotations (sign-free)
    assert np.max((ours.inv() * ref).magnitude()) < 1e-9
    # the old way: averaging components of q and -q gives nearly zero, renormalised: far off
    mid = 0.5 * (q[0] + q[1])
    naive = Rotation.from_quat(mid / np.linalg.norm(mid))
    truth = Slerp(t[:2], rots[:2])([0.5 * (t[0] + t[1])])
    assert (naive.inv() * truth).magnitude()[0] > np.radians(60)


# -- a turning sensor frame ------------------------------------------------
def _turning_sensor_log(robot, wrench_label: str, pose_parent: str, pose_child: str, quat_scale: float = 1.0):
    """A foam log whose wrench is in a sensor frame turning with the logged orientation."""
    from impact.sim.learning import ProcedureConfig, simulate_learning
    from impact.sim.pairs import FOAM
    from impact.sim.sensors import SensorConfig

    sim = simulate_learning(robot, FOAM, ProcedureConfig(), SensorConfig(force_rate_hz=1000.0, seed=21))
    log = log_data(sim)
    w, p = log.wrench, log.pose
    assert np.array_equal(w.stamp_ns, p.stamp_ns)  # same instants: the rotation of each wrench sample is known
    t = (p.stamp_ns - p.stamp_ns[0]) * 1e-9
    wobble = Rotation.from_rotvec(np.column_stack([0.5 * np.sin(2 * np.pi * t / 1.3), 0.4 * np.cos(2 * np.pi * t / 0.9),
                                                   np.zeros_like(t)]))
    sensor = Rotation.from_quat(p.orientation) * wobble  # sensor frame in the base frame
    force_sensor = sensor.inv().apply(w.force)  # the base-frame wrench expressed in the sensor frame
    pose = PoseStream(p.topic, "geometry_msgs/msg/TransformStamped", p.stamp_ns, p.log_ns, pose_parent, True,
                      position=p.position, orientation=sensor.as_quat() * quat_scale, child_frame_id=pose_child)
    wrench = dataclasses.replace(w, force=force_sensor, frame_id=wrench_label)
    return dataclasses.replace(log, joints=None, pose=pose, wrench=wrench), FOAM


def test_auto_reads_a_turning_sensor_frame_and_says_why(robot):
    log, pair = _turning_sensor_log(robot, "sensor", "panda_link0", "sensor")
    res = identify_log(log, None, IdentifyOptions())
    assert res.method == "pose"
    assert res.frame_choice.startswith("the tool frame")
    assert res.stiffness == pytest.approx(pair.stiffness, rel=0.02)
    assert res.damping == pytest.approx(pair.damping, rel=0.05)
    why = next(n for n in res.notes if n.startswith("wrench frame:"))
    assert "tightest fit" in why and "the base frame: k =" in why
    assert not any("labels say" in w for w in res.warnings)
    # read in the base frame, as a wrong label would have it, the same data fit much worse
    base = identify_log(log, None, IdentifyOptions(wrench_frame="base"))
    assert base.stats.rmse > 1.5 * res.stats.rmse


def test_labels_contradicting_the_data_are_warned(robot):
    """The wrench says it is in the pose's base frame; the data say it turns with the tool."""
    log, pair = _turning_sensor_log(robot, "panda_link0", "panda_link0", "sensor")
    res = identify_log(log, None, IdentifyOptions())
    assert res.frame_choice.startswith("the tool frame")
    assert res.stiffness == pytest.approx(pair.stiffness, rel=0.02)
    assert any("frame labels say the base frame" in w for w in res.warnings)


def test_swapped_pose_frame_ids(robot):
    """A TransformStamped with header.frame_id the tool and child_frame_id the base (forearm_r2.bag's
    labels): auto reads them as swapped and says so; the wrench labelled with the tool's name turns."""
    log, pair = _turning_sensor_log(robot, "tool_link_ee", "tool_link_ee", "iiwa_link_0")
    res = identify_log(log, None, IdentifyOptions())
    assert any("look swapped" in n for n in res.notes)
    assert res.frame_choice.startswith("the tool frame")
    assert res.stiffness == pytest.approx(pair.stiffness, rel=0.02)
    given = identify_log(log, None, IdentifyOptions(pose_frames="swapped", wrench_frame="tool"))
    assert given.stiffness == pytest.approx(res.stiffness, rel=1e-9)
    # --wrench-frame with a frame name resolves through the pose's frame ids
    named = identify_log(log, None, IdentifyOptions(pose_frames="swapped", wrench_frame="tool_link_ee"))
    assert named.stiffness == pytest.approx(res.stiffness, rel=1e-9)


def test_contradictory_frame_labels_and_non_unit_quaternions_refused(robot):
    log, _ = _turning_sensor_log(robot, "tool", "tool", "tool")
    with pytest.raises(LogError, match="contradictory frame labels"):
        identify_log(log, None, IdentifyOptions())
    log, _ = _turning_sensor_log(robot, "sensor", "panda_link0", "sensor", quat_scale=1.7)
    with pytest.raises(LogError, match="not unit quaternions"):
        identify_log(log, None, IdentifyOptions())


def test_cli_non_unit_quaternions_and_bad_frame_options(cli, tmp_path):
    df = pd.read_csv(SAMPLES / "foam.csv")
    df = df[df["stream"] != "joint"].copy()  # pose method
    for c in ("quat_x", "quat_y", "quat_z", "quat_w"):
        df[c] = df[c] * 2.0
    path = tmp_path / "q.csv"
    df.to_csv(path, index=False)
    out = tmp_path / "m.toml"
    r = cli("identify", str(path), "--wrench-frame", "tool", "-o", str(out))
    assert r.exit_code == 2 and "not unit quaternions" in r.stderr and not out.exists(), r.stderr
    r = cli("identify", str(path), "--pose-frames", "sideways", "-o", str(out))
    assert r.exit_code == 2 and "--pose-frames" in r.stderr and not out.exists()
    r = cli("identify", str(path), "--wrench-frame", "no_such_frame", "-o", str(out))
    assert r.exit_code == 2 and "no_such_frame" in r.stderr and not out.exists()
    # in the base frame the orientation is not needed: it fits
    r = cli("identify", str(path), "--wrench-frame", "base", "--json")
    assert r.exit_code == 0, r.stderr
