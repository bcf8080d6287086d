"""Server side of the loopback test robot: franka-sim 1.1.7 with a Kelvin-Voigt block and a force estimate.

Run by the franka-sim virtual environment's Python (its own numpy and MuJoCo; it imports nothing of impact):
    python franka_sim_launcher.py --scene DIR --surface X,Y,Z --normal 0,0,-1 --stiffness K --damping D --tool L
It writes the scene (the FR3 v2 bodies of shared/models with a tool-tip site L m along the flange's z), sets
FR3_MJCF, and starts franka-sim's server on 127.0.0.1 without the gripper. Two hooks on its MuJoCo backend:
- every published state is exactly one physics step (the physics is stepped by the state publisher), so the
  robot state's time (1 ms per state) is the simulation's time;
- each step applies the block's force f = max(0, k z + d zd) along -n at the tool tip (z = n.(p - surface))
  as joint torques J^T f, and publishes O_F_ext_hat_K = +f n, the force the robot exerts on the block
  (libfranka's sign: pressing down gives O_F_ext_hat_K[2] < 0), K_F_ext_hat_K and tau_ext_hat_filtered.
With --protocol-version other than 10 it answers Connect as a robot of that version does (incompatible
library version), for the test of a protocol mismatch. Every connection's robot state reports the end
effector as Desk sets it: F_T_NE a translation of --desk-tool m along the flange's z (default: the tool tip, so
F_T_EE is the tool; 0: none) and m_ee = --end-effector-mass kg (default 0). The physics is unchanged.
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path


def write_scene(source: Path, folder: Path, tool: float) -> Path:
    tree = ET.parse(source)
    flange = next(b for b in tree.getroot().iter("body") if b.get("name") == "fr3v2_link8")
    ET.SubElement(flange, "site", {"name": "tool_tip", "pos": f"0 0 {tool!r}", "size": "0.005"})
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "fr3_scene.xml"
    tree.write(out)
    return out


def report_end_effector(mass: float, length: float) -> None:
    """Every RobotState the server makes (one per connection) reports the end effector Desk sets: ``m_ee = mass``
    and ``F_T_NE`` = a translation of ``length`` along the flange's z (column-major); the server derives F_T_EE."""
    import franka_sim.franka_sim_server as server_module
    import franka_sim.server.lifecycle as lifecycle
    from franka_sim.robot_state import RobotState

    f_t_ne = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, float(length), 1.0]

    class ConfiguredState(RobotState):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.state["m_ee"] = mass
            self.state["F_T_NE"] = list(f_t_ne)
            self.state["F_T_EE"] = list(f_t_ne)  # NE_T_EE starts as the identity

    lifecycle.RobotState = ConfiguredState
    server_module.RobotState = ConfiguredState


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", required=True)
    ap.add_argument("--bodies", required=True)
    ap.add_argument("--surface", required=True)
    ap.add_argument("--normal", default="0,0,-1")
    ap.add_argument("--stiffness", type=float, required=True)
    ap.add_argument("--damping", type=float, required=True)
    ap.add_argument("--tool", type=float, default=0.1)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--protocol-version", type=int, default=10, help="10: FR3 (libfranka >= 0.18); 5: a Panda")
    ap.add_argument("--end-effector-mass", type=float, default=0.0, help="m_ee the robot state reports, kg")
    ap.add_argument("--desk-tool", type=float, default=None, help="F_T_NE's z translation, m (default --tool)")
    a = ap.parse_args()
    scene = write_scene(Path(a.bodies), Path(a.scene), a.tool)
    os.environ["FR3_MJCF"] = str(scene)

    import mujoco
    import numpy as np
    from franka_sim.franka_sim_server import FrankaSimServer
    from franka_sim.mujoco_franka_sim import MujocoFrankaSim

    surface = np.array([float(v) for v in a.surface.split(",")])
    n = np.array([float(v) for v in a.normal.split(",")])
    n = n / np.linalg.norm(n)
    k, d = a.stiffness, a.damping

    class BlockSim(MujocoFrankaSim):
        _lock = threading.Lock()
        _last_publish = 0.0
        _wrench = np.zeros(6)
        _tau_ext = np.zeros(7)

        def _bind_model(self):
            super()._bind_model()
            self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tool_tip")
            self._jp = np.zeros((3, self.model.nv))

        def _apply_control(self):
            super()._apply_control()
            p = self.data.site_xpos[self._site]
            mujoco.mj_jacSite(self.model, self.data, self._jp, None, self._site)
            v = self._jp @ self.data.qvel
            z, zd = float(n @ (p - surface)), float(n @ v)
            f = max(0.0, k * z + d * zd) if z > 0 else 0.0
            on_robot = -f * n
            tau = self._jp[:, self.arm_dofs_idx].T @ on_robot
            self.data.qfrc_applied[self.arm_dofs_idx] += tau
            self._wrench = np.concatenate([f * n, np.zeros(3)])
            self._tau_ext = -tau

        def _read_and_publish_state(self):
            super()._read_and_publish_state()
            snap = dict(self._state_snapshot)
            snap["O_F_ext_hat_K"] = list(self._wrench)
            snap["K_F_ext_hat_K"] = list(self._wrench)
            snap["tau_ext_hat_filtered"] = list(self._tau_ext)
            self._state_snapshot = snap

        def get_robot_state(self):
            if sys._getframe(1).f_code.co_name == "start_robot_state_transmission":
                with self._lock:
                    self._apply_control()
                    mujoco.mj_step(self.model, self.data)
                    self._read_and_publish_state()
                    BlockSim._last_publish = time.perf_counter()
            return self._state_snapshot

        def run_simulation(self):
            while self.running:  # free-running (real time) only while no client streams states
                if time.perf_counter() - BlockSim._last_publish < 0.05:
                    time.sleep(0.002)
                    continue
                with self._lock:
                    self._apply_control()
                    mujoco.mj_step(self.model, self.data)
                    self._read_and_publish_state()
                time.sleep(self.dt)

    report_end_effector(a.end_effector_mass, a.tool if a.desk_tool is None else a.desk_tool)
    sim = BlockSim(model_path=scene)
    server = FrankaSimServer(host=a.host, physics_sim=sim, enable_gripper=False, protocol_version=a.protocol_version)
    if a.protocol_version != 10:  # another robot's server: it answers Connect as a real one of that version does
        from franka_sim.franka_protocol import ConnectStatus

        plain = server.send_response

        def refuse(client_socket, command, command_id, status, version):
            plain(client_socket, command, command_id, ConnectStatus.kIncompatibleLibraryVersion, a.protocol_version)

        server.send_response = refuse
    print("franka-sim block server ready", flush=True)
    try:
        server.start()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
