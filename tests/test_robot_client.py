"""Pieces of the robot client that need no robot: the log, the software limits, the torque limiter and the
braking LP, each against an independent computation (a third-party reader, the limits' arithmetic, a
dynamically consistent feasible point)."""
from __future__ import annotations

import numpy as np
import pytest

from impact.franka.control import CartesianImpedance, braking_acceleration, braking_direction
from impact.franka.recorder import WRENCH_TOPIC, Recorder
from impact.franka.safety import SafetyLimits, SafetyMonitor
from impact.robot.presets import parse_f_t_ee, resolve_robot
from impact.errors import InputError


@pytest.fixture(scope="module")
def fr3():
    return resolve_robot("fr3", f_t_ee=parse_f_t_ee("0,0,0.1"))


def test_recorder_log_reads_back_with_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader

    names = tuple(f"fr3_joint{i}" for i in range(1, 8))
    rec = Recorder(names, block=7)  # several blocks
    rng = np.random.default_rng(2)
    rows = []
    for i in range(20):
        row = (i * 1e-3, rng.normal(size=7), rng.normal(size=7), rng.normal(size=7), rng.normal(size=6),
               rng.normal(size=3), np.array([0.0, 0.0, 0.0, 1.0]), rng.normal(size=7))
        rows.append(row)
        rec.add(*row)
    rec.write(tmp_path / "log", {"procedure": "test"})
    with AnyReader([tmp_path / "log"]) as reader:
        by_topic: dict[str, list] = {}
        for c, t, raw in reader.messages():
            by_topic.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    assert sorted(by_topic) == sorted(["/joint_states", WRENCH_TOPIC, "/tool_pose"])
    for i, (t, msg) in enumerate(by_topic["/joint_states"]):
        assert t == round((rows[i][0] + 1.0) * 1e9)  # robot time, from 1 s on
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
        assert list(msg.name) == list(names)
        assert np.allclose(msg.position, rows[i][1]) and np.allclose(msg.effort, rows[i][3])
    w = by_topic[WRENCH_TOPIC][5][1]
    assert w.header.frame_id == "base"
    assert np.allclose([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z], rows[5][4][:3])


def test_safety_monitor_stops_at_each_limit():
    lim = SafetyLimits((0.0, -0.5, 0.0), (1.0, 0.5, 1.0), max_speed=0.5, max_force=40.0, max_penetration=0.02,
                       max_duration=10.0)
    mon = SafetyMonitor(lim, np.array([0.5, 0.0, 0.3]), np.array([0.0, 0.0, -1.0]))
    p, v, f = np.array([0.5, 0.0, 0.31]), np.zeros(3), np.zeros(3)
    assert mon.check(1.0, p, v, f) is None
    assert "workspace" in mon.check(1.0, np.array([1.01, 0, 0.5]), v, f)
    assert mon.check(1.0, p, np.array([0.0, 0.3, -0.39]), f) is None  # 0.492 m/s
    assert "speed" in mon.check(1.0, p, np.array([0.0, 0.3, -0.41]), f)  # 0.508 m/s
    assert "force" in mon.check(1.0, p, v, np.array([0.0, 0.0, -40.5]))
    assert mon.check(1.0, np.array([0.5, 0.0, 0.281]), v, f) is None  # 19 mm in
    assert "penetration" in mon.check(1.0, np.array([0.5, 0.0, 0.279]), v, f)  # 21 mm
    assert "longer" in mon.check(10.001, p, v, f)
    assert mon.largest["penetration"] == pytest.approx(0.021)
    with pytest.raises(InputError):
        SafetyLimits((0, 0, 0), (1, 1, -1), 1, 1, 1, 1)
    # a box past the arm's reach limits nothing: refused (a corner at 1.5 m is the farthest accepted)
    SafetyLimits((-1.5, -1.5, -1.5), (1.5, 1.5, 1.5), 1, 1, 1, 1)
    for far in ((-1e308, -1.0, 0.0), (-1.0, -1.0, -1.6)):
        with pytest.raises(InputError, match="reaches past 1.5 m"):
            SafetyLimits(far, (1.0, 1.0, 1.0), 1, 1, 1, 1)
    for bad in (float("nan"), float("inf"), 0.0, -1.0):  # every other limit: positive and finite
        with pytest.raises(InputError, match="positive and finite"):
            SafetyLimits((0, 0, 0), (1, 1, 1), 1, bad, 1, 1)


def test_limiter_keeps_rate_torque_and_commanded_acceleration(fr3):
    ctl = CartesianImpedance(fr3)
    rng = np.random.default_rng(4)
    q = np.array([0.0, -0.35, 0.0, -2.13, 0.0, 1.79, 0.785])
    last = None
    for _ in range(200):
        qq = q + rng.normal(scale=0.05, size=7)
        M = fr3.mass_matrix(qq)
        bias = rng.normal(scale=2.0, size=7)
        request = rng.normal(scale=40.0, size=7)
        tau = ctl.limit(request, M, bias)
        qdd = ctl.commanded_acceleration
        assert np.all(np.abs(qdd) <= ctl.qdd_bound * (1 + 1e-9))
        assert np.all(np.abs(tau) <= ctl.tau_max + 1e-9)
        if last is not None:
            assert np.all(np.abs(tau - last) <= ctl.max_step + 1e-9)
        last = tau
    assert ctl.max_step == pytest.approx(0.8 * 1000.0 * 1e-3)


def test_braking_lp_is_feasible_and_beats_a_known_feasible_point(fr3):
    q = np.array([0.0, -0.35, 0.0, -2.13, 0.0, 1.79, 0.785])
    n = np.array([0.0, 0.0, -1.0])
    a, qdd = braking_direction(fr3, q, n, fraction=0.9)
    J = fr3.translational_jacobian(q)
    assert n @ J @ qdd == pytest.approx(-a, rel=1e-7)
    assert np.all(np.abs(qdd) <= 0.9 * np.asarray(fr3.limits.qdd_max) + 1e-7)
    assert np.all(np.abs(fr3.mass_matrix(q) @ qdd) <= 0.9 * np.asarray(fr3.limits.tau_max) + 1e-7)
    # the dynamically consistent mapping (translation and orientation held) is a feasible point of the same LP
    assert a >= braking_acceleration(fr3, q, n, fraction=0.9) - 1e-9
    assert a > 3.0  # m/s^2: a real braking capability, not a degenerate zero


def test_learning_impacts_must_stop_inside_the_penetration_limit(fr3):
    """v^2 / (2 a) <= z_max at the braking LP's deceleration: the fastest speed allowed is accepted, 0.1 % more
    is refused with that speed named; a robot that cannot brake there is refused."""
    from impact.franka.safety import check_impact_speeds

    n = np.array([0.0, 0.0, -1.0])
    q = fr3.inverse_kinematics(np.array([0.45, 0.0, 0.3]), n)
    a = braking_direction(fr3, q, n, fraction=0.95)[0]
    assert 5.0 < a < 20.0
    for z_max in (0.004, 0.01, 0.03):
        v = (2.0 * a * z_max) ** 0.5
        check_impact_speeds([0.1, v * 0.9999], a, z_max)
        with pytest.raises(InputError, match=f"up to {v:.3f} m/s"):
            check_impact_speeds([0.1, v * 1.001], a, z_max)
    with pytest.raises(InputError, match="cannot decelerate"):
        check_impact_speeds([0.1], 0.0, 0.03)
