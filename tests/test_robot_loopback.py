"""The robot client against a Franka-protocol simulator on loopback (franka-sim 1.1.7 in its own venv).

The server (tests/franka_sim_launcher.py) simulates the FR3 v2 bodies with a tool tip 0.1 m beyond the
flange and an exact Kelvin-Voigt block (k = 1000 N/m, d = 20 N s/m) below it; its force estimate is the
block's force with libfranka's sign. `impact robot learn` drives the procedure through pylibfranka and
`impact identify` (defaults) must find the block's k and d within 5 % from the robot's own log; a small
FR3 table is built from that material, and `impact robot impact` hits the block 10 times in a row at
>= 0.9 of the table's speed with no limit violation and a penetration (read back from the log with
rosbags, against the block's true surface) <= z_max. Bad inputs move nothing.
If franka-sim or pylibfranka cannot be installed these tests FAIL with the reason (no skip).
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BODIES = ROOT.parent / "shared" / "models" / "franka_fr3_v2" / "fr3v2_bodies.xml"
SIM_VENV = Path(os.environ.get("IMPACT_FRANKA_SIM_VENV", ROOT / ".venv-franka-sim"))
IMPACT = [sys.executable, "-m", "impact.cli.app"]
K, D = 1000.0, 20.0
SURFACE = "0.45,0,0.3"
TOOL = "0,0,0.1"


def _sim_python() -> Path:
    py = SIM_VENV / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(SIM_VENV)], check=True)
    probe = subprocess.run([str(py), "-c", "import franka_sim"], capture_output=True)
    if probe.returncode != 0:
        got = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "franka-sim==1.1.7"],
                             capture_output=True, text=True)
        if got.returncode != 0:
            pytest.fail(f"cannot install franka-sim==1.1.7 into {SIM_VENV}: {got.stderr[-2000:]}")
    return py


def _port_open(port: int, host: str = "127.0.0.1") -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _start_server(py: Path, folder: Path, *extra: str) -> subprocess.Popen:
    with open(folder / "server.log", "w") as log:  # the child keeps its own copy of the descriptor
        return subprocess.Popen([str(py), str(ROOT / "tests" / "franka_sim_launcher.py"), "--scene", str(folder),
                                 "--bodies", str(BODIES), "--surface", SURFACE, "--stiffness", str(K),
                                 "--damping", str(D), "--tool", "0.1", *extra], stdout=log, stderr=subprocess.STDOUT)


def _stop_server(proc: subprocess.Popen) -> None:
    os.kill(proc.pid, signal.SIGTERM)  # stopped by its process id
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


def _wait_port(proc: subprocess.Popen, folder: Path, host: str = "127.0.0.1") -> None:
    deadline = time.monotonic() + 60
    while not _port_open(1337, host):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"franka-sim did not start: {(folder / 'server.log').read_text()[-2000:]}")
        time.sleep(0.2)


@pytest.fixture(scope="module")
def sim_server(tmp_path_factory):
    if not BODIES.is_file():
        pytest.skip(f"{BODIES} (shared/) is absent")
    try:
        import pylibfranka  # noqa: F401
    except ImportError:
        pytest.fail("pylibfranka is not installed: pip install -e '.[robot]' (pylibfranka==0.21.3)")
    if _port_open(1337):
        pytest.fail("port 1337 on 127.0.0.1 is taken: another franka server runs; stop it first")
    py = _sim_python()
    folder = tmp_path_factory.mktemp("franka_sim")
    proc = _start_server(py, folder)
    _wait_port(proc, folder)
    yield folder
    _stop_server(proc)


@contextlib.contextmanager
def _second_server(folder: Path, *extra: str) -> Iterator[None]:
    """Another franka-sim on 127.0.0.2 (a second robot with other settings), stopped by its process id."""
    proc = _start_server(_sim_python(), folder, "--host", "127.0.0.2", *extra)
    try:
        _wait_port(proc, folder, "127.0.0.2")
        yield
    finally:
        _stop_server(proc)


def _impact(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([*IMPACT, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _read_tool_z(log: Path) -> list[float]:
    from rosbags.highlevel import AnyReader

    with AnyReader([log]) as reader:
        conns = [c for c in reader.connections if c.topic == "/tool_pose"]
        return [reader.deserialize(raw, c.msgtype).pose.position.z for c, _, raw in reader.messages(connections=conns)]


def _q_now() -> list[float]:
    import pylibfranka

    robot = pylibfranka.Robot("127.0.0.1", pylibfranka.RealtimeConfig.kIgnore)
    return list(robot.read_once().q)


def test_refuses_to_move_without_confirmation_and_unreachable_host(tmp_path):
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "-o", str(tmp_path / "log"))
    assert r.returncode == 2 and "--yes-move" in r.stderr and not (tmp_path / "log").exists()
    r = _impact("robot", "learn", "--host", "127.0.0.9", "--surface", SURFACE, "--dry-run")
    assert r.returncode == 2 and "robot" in r.stderr.lower() and len(r.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def learned(sim_server, tmp_path_factory):
    folder = tmp_path_factory.mktemp("learned")
    log = folder / "learn_log"
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "--f-t-ee", TOOL, "--yes-move",
                "-o", str(log), "--json")
    return folder, log, r


def test_learn_then_identify_finds_the_block(learned):
    folder, log, r = learned
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["completed"] and len(summary["impacts"]) == 3
    # impacts at the commanded 0.15-0.35 m/s (measured along n at the contact onset)
    for imp in summary["impacts"]:
        assert imp["measured"] == pytest.approx(imp["commanded"], rel=0.1)
    r = _impact("identify", str(log), "--max-penetration", "0.03", "--json")
    assert r.returncode == 0, r.stderr
    fit = json.loads(r.stdout)
    assert fit["stiffness"] == pytest.approx(K, rel=0.05)
    assert fit["damping"] == pytest.approx(D, rel=0.05)


GRID = """
[robot]
robot = "fr3"
f_t_ee = [0.0, 0.0, 0.1]
[configuration]
mode = "position"
x = { min = 0.43, max = 0.47, count = 2 }
y = { min = -0.02, max = 0.02, count = 2 }
z = { min = 0.29, max = 0.57, count = 5 }
[material]
files = ["block.toml"]
[contact]
normal = [0.0, 0.0, -1.0]
force = 10.0
[build]
interior = "none"
"""


@pytest.fixture(scope="module")
def fr3_table(learned):
    folder, log, r = learned
    assert r.returncode == 0, r.stderr
    material = folder / "block.toml"
    r = _impact("identify", str(log), "--max-penetration", "0.03", "-o", str(material), "--name", "block")
    assert r.returncode == 0, r.stderr
    (folder / "grid.toml").write_text(GRID)
    table = folder / "fr3.table"
    r = _impact("tables", "build", str(folder / "grid.toml"), "-o", str(table))
    assert r.returncode == 0, r.stderr
    return folder, table


def test_impact_ten_runs_at_the_table_speed(fr3_table, cli):
    """In-process through the real entry point (the `cli` fixture), so that 10 runs cost no interpreter starts."""
    folder, table = fr3_table
    z_max = 0.03
    surface_z = float(SURFACE.split(",")[2])
    for run in range(10):
        r = cli("robot", "move", "--host", "127.0.0.1", "--table", str(table), "--position", "0.45,0,0.55",
                "--f-t-ee", TOOL, "--yes-move", "--json")
        assert r.exit_code == 0, r.stderr
        log = folder / f"impact_{run}"
        r = cli("robot", "impact", "--host", "127.0.0.1", "--table", str(table), "--contact", SURFACE,
                "--f-t-ee", TOOL, "--f-des", "10", "--yes-move", "-o", str(log), "--json")
        assert r.exit_code == 0, f"run {run}: {r.stderr}"
        s = json.loads(r.stdout)
        assert s["completed"], s["reason"]
        assert s["ratio_to_table"] >= 0.9, f"run {run}: pre-impact {s['pre_impact_speed']} m/s"
        assert s["limits"]["violations"] == [], f"run {run}: {s['limits']['violations']}"
        assert max(s["limits"]["largest"][k] for k in ("qd", "qdd", "tau", "tau_rate")) <= 1.0
        # the true penetration, from the robot's own log and the block's true surface
        depth = surface_z - min(_read_tool_z(log))
        assert 0.0 < depth <= z_max, f"run {run}: penetration {depth} m"


def test_bad_table_and_start_move_nothing(fr3_table, tmp_path):
    folder, table = fr3_table
    r = _impact("robot", "move", "--host", "127.0.0.1", "--table", str(table), "--position", "0.45,0,0.55",
                "--f-t-ee", TOOL, "--yes-move")
    assert r.returncode == 0, r.stderr
    q0 = _q_now()
    # a table for another tool
    r = _impact("robot", "impact", "--host", "127.0.0.1", "--table", str(table), "--contact", SURFACE,
                "--f-t-ee", "0,0,0.12", "--yes-move", "-o", str(tmp_path / "a"))
    assert r.returncode == 2 and "another tool" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    # a table for another robot (the Panda)
    panda = folder / "panda_grid.toml"
    panda.write_text(GRID.replace('robot = "fr3"\nf_t_ee = [0.0, 0.0, 0.1]\n', ""))
    r = _impact("tables", "build", str(panda), "-o", str(folder / "panda.table"))
    assert r.returncode == 0, r.stderr
    r = _impact("robot", "impact", "--host", "127.0.0.1", "--table", str(folder / "panda.table"), "--contact",
                SURFACE, "--f-t-ee", TOOL, "--yes-move", "-o", str(tmp_path / "b"))
    assert r.returncode == 2 and "panda" in r.stderr
    # a start pose outside the table's grid (the contact 5 cm beside it)
    r = _impact("robot", "impact", "--host", "127.0.0.1", "--table", str(table), "--contact", "0.50,0,0.3",
                "--f-t-ee", TOOL, "--yes-move", "-o", str(tmp_path / "c"))
    assert r.returncode == 2 and "start pose" in r.stderr
    # the dry run reports the mass the robot carries beyond its flange against the table's
    r = _impact("robot", "impact", "--host", "127.0.0.1", "--table", str(table), "--contact", SURFACE,
                "--f-t-ee", TOOL, "--dry-run")
    assert r.returncode == 0 and "tool mass 0.000 kg, the table's 0.000 kg" in r.stdout, (r.stdout, r.stderr)
    assert not any((tmp_path / x).exists() for x in "abc")
    assert max(abs(a - b) for a, b in zip(_q_now(), q0)) < 1e-3  # nothing moved


def test_protocol_mismatch_is_one_clear_message(sim_server, tmp_path):
    """A server of protocol 5 (a Panda's) on 127.0.0.2: refused at connect, nothing written."""
    with _second_server(tmp_path, "--protocol-version", "5"):
        r = _impact("robot", "learn", "--host", "127.0.0.2", "--surface", SURFACE, "--yes-move",
                    "-o", str(tmp_path / "log"))
    assert r.returncode == 2 and "another protocol" in r.stderr and "server version: 5" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "log").exists()


def test_a_tool_mass_other_than_the_tables_is_refused(fr3_table, tmp_path):
    """A robot whose end effector is set in Desk to 0.73 kg (the robot state's m_ee; the Franka Hand's order of
    mass) and a table built for payload_mass 0: its speeds were planned for another tool, so the robot does not
    move, nothing is written, and the message says the mass to build with. A table built for that mass is
    accepted by the same robot, and refused by the robot that carries nothing."""
    folder, table = fr3_table
    with _second_server(tmp_path, "--end-effector-mass", "0.73"):
        r = _impact("robot", "impact", "--host", "127.0.0.2", "--table", str(table), "--contact", SURFACE,
                    "--f-t-ee", TOOL, "--yes-move", "-o", str(tmp_path / "log"))
        heavy = folder / "heavy_grid.toml"
        heavy.write_text(GRID.replace('f_t_ee = [0.0, 0.0, 0.1]\n', 'f_t_ee = [0.0, 0.0, 0.1]\npayload_mass = 0.73\n'))
        built = _impact("tables", "build", str(heavy), "-o", str(folder / "heavy.table"))
        assert built.returncode == 0, built.stderr
        moved = _impact("robot", "move", "--host", "127.0.0.2", "--table", str(folder / "heavy.table"), "--position",
                        "0.45,0,0.55", "--f-t-ee", TOOL, "--yes-move")
        assert moved.returncode == 0, moved.stderr
        ok = _impact("robot", "impact", "--host", "127.0.0.2", "--table", str(folder / "heavy.table"), "--contact",
                     SURFACE, "--f-t-ee", TOOL, "--dry-run")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "0.730 kg" in r.stderr and "payload_mass = 0.730" in r.stderr and "planned for 0.000 kg" in r.stderr
    assert not (tmp_path / "log").exists()
    light = _impact("robot", "impact", "--host", "127.0.0.1", "--table", str(folder / "heavy.table"), "--contact",
                    SURFACE, "--f-t-ee", TOOL, "--yes-move", "-o", str(tmp_path / "log"))
    assert light.returncode == 2 and "payload_mass = 0.000" in light.stderr and not (tmp_path / "log").exists()
    assert ok.returncode == 0 and "tool mass 0.730 kg, the table's 0.730 kg" in ok.stdout, (ok.stdout, ok.stderr)


def test_a_robot_set_up_for_another_tool_is_refused(fr3_table, tmp_path):
    """The robot's own end-effector frame (RobotState F_T_EE: Desk's end effector, here none, so the flange)
    against the table and --f-t-ee (a tip 0.1 m beyond the flange): another tool is on, nothing moves, in
    `robot impact` and in `robot learn`."""
    folder, table = fr3_table
    with _second_server(tmp_path, "--desk-tool", "0"):
        r = _impact("robot", "impact", "--host", "127.0.0.2", "--table", str(table), "--contact", SURFACE,
                    "--f-t-ee", TOOL, "--yes-move", "-o", str(tmp_path / "log"))
        learn = _impact("robot", "learn", "--host", "127.0.0.2", "--surface", SURFACE, "--f-t-ee", TOOL, "--yes-move",
                        "-o", str(tmp_path / "learn"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "F_T_EE translation [0.0, 0.0, 0.0] m" in r.stderr and "[0.0, 0.0, 0.1] m" in r.stderr, r.stderr
    assert not (tmp_path / "log").exists()
    # learning checks its penetration limit at the model's tool point: refused as well, before anything moves
    assert learn.returncode == 2 and "--f-t-ee gives [0.0, 0.0, 0.1] m" in learn.stderr, learn.stderr
    assert not (tmp_path / "learn").exists()


def test_abnormal_end_stops_the_robot_and_keeps_the_log(fr3_table, tmp_path):
    """A software limit (penetration 4 mm, below the procedure's depth) ends the learning run: exit 2, the robot
    stopped and answering, and the log holds every cycle read."""
    import re

    folder, table = fr3_table
    r = _impact("robot", "move", "--host", "127.0.0.1", "--table", str(table), "--position", "0.45,0,0.4",
                "--f-t-ee", TOOL, "--yes-move")
    assert r.returncode == 0, r.stderr
    log = tmp_path / "aborted"
    # impacts at 0.35 m/s could not stop within 4 mm (6.5 mm at the FR3's 9.4 m/s^2 there): refused before moving
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "--f-t-ee", TOOL, "--yes-move",
                "--max-penetration", "0.004", "-o", str(log))
    assert r.returncode == 2 and re.search(r"an impact at 0.35 m/s needs (5|6|7)\.\d mm to stop", r.stderr), r.stderr
    assert not log.exists()
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "--f-t-ee", TOOL, "--yes-move",
                "--max-penetration", "0.004", "--speeds", "0.15", "-o", str(log))
    assert r.returncode == 2 and "penetration" in r.stderr and "robot is stopped" in r.stderr
    cycles = int(re.search(r"holds (\d+) cycles", r.stderr).group(1))
    assert cycles > 1000 and len(_read_tool_z(log)) == cycles
    depth = float(SURFACE.split(",")[2]) - min(_read_tool_z(log))
    assert 0.004 <= depth < 0.006  # stopped the first cycle past the limit
    q1 = _q_now()
    time.sleep(0.5)
    assert max(abs(a - b) for a, b in zip(_q_now(), q1)) < 1e-3  # at rest


def test_sigterm_stops_the_robot_and_keeps_the_log(fr3_table, tmp_path):
    """A process manager's SIGTERM in the middle of a learning run (ROS launch, systemd, a CI timeout): the run
    ends like Ctrl-C, the robot is stopped and at rest, and the log of every cycle read is written (before,
    SIGTERM's default action ended the process: no stop command, no log)."""
    import re

    folder, table = fr3_table
    r = _impact("robot", "move", "--host", "127.0.0.1", "--table", str(table), "--position", "0.45,0,0.4",
                "--f-t-ee", TOOL, "--yes-move")
    assert r.returncode == 0, r.stderr
    q0 = _q_now()
    log = tmp_path / "terminated"
    proc = subprocess.Popen([*IMPACT, "robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "--f-t-ee", TOOL,
                             "--yes-move", "-o", str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    time.sleep(6.0)  # start-up (imports, connection) and a few seconds of the procedure
    assert proc.poll() is None, proc.communicate()[1][-2000:]
    os.kill(proc.pid, signal.SIGTERM)  # stopped by its process id
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (proc.returncode, err)
    assert "SIGTERM" in err and "robot is stopped" in err, err
    cycles = int(re.search(r"holds (\d+) cycles", err).group(1))
    assert cycles > 500 and len(_read_tool_z(log)) == cycles
    q1 = _q_now()
    time.sleep(0.5)
    assert max(abs(a - b) for a, b in zip(_q_now(), q1)) < 1e-3  # at rest
    assert max(abs(a - b) for a, b in zip(q1, q0)) > 1e-3  # it had moved: the signal came mid-run
