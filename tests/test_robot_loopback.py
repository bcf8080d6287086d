"""The robot client against a Franka-protocol simulator on loopback (franka-sim 1.1.7 in its own venv).

The server (tests/franka_sim_launcher.py) simulates the FR3 v2 bodies with a tool tip 0.1 m beyond the
flange and an exact Kelvin-Voigt block (k = 1000 N/m, d = 20 N s/m) below it; its force estimate is the
block's force with libfranka's sign. `impact robot learn` drives the procedure through pylibfranka and
`impact identify` (defaults) must find the block's k and d within 5 % from the robot's own log.
If franka-sim or pylibfranka cannot be installed these tests FAIL with the reason (no skip).
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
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


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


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
    log = open(folder / "server.log", "w")
    proc = subprocess.Popen([str(py), str(ROOT / "tests" / "franka_sim_launcher.py"), "--scene", str(folder),
                             "--bodies", str(BODIES), "--surface", SURFACE, "--stiffness", str(K),
                             "--damping", str(D), "--tool", "0.1"], stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not _port_open(1337):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"franka-sim did not start: {(folder / 'server.log').read_text()[-2000:]}")
        time.sleep(0.2)
    yield folder
    os.kill(proc.pid, signal.SIGTERM)  # stopped by its process id
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
    log.close()


def _impact(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([*IMPACT, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_refuses_to_move_without_confirmation_and_unreachable_host(tmp_path):
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "-o", str(tmp_path / "log"))
    assert r.returncode == 2 and "--yes-move" in r.stderr and not (tmp_path / "log").exists()
    r = _impact("robot", "learn", "--host", "127.0.0.9", "--surface", SURFACE, "--dry-run")
    assert r.returncode == 2 and "robot" in r.stderr.lower() and len(r.stderr.strip().splitlines()) == 1


def test_learn_then_identify_finds_the_block(sim_server, tmp_path):
    log = tmp_path / "learn_log"
    r = _impact("robot", "learn", "--host", "127.0.0.1", "--surface", SURFACE, "--f-t-ee", TOOL, "--yes-move",
                "-o", str(log), "--json")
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
