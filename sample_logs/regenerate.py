#!/usr/bin/env python3
"""Regenerate every sample log and manifest.toml, deterministically.

Run from the repository root:  .venv/bin/python sample_logs/regenerate.py
Each log is made by the exact `impact simulate logs ...` command recorded in
the manifest (seeded, so the same command gives the same data).
"""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import tomli_w

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

# (output name, description, arguments after `impact simulate logs`)
LOGS: list[tuple[str, str, str]] = [
    ("foam_rosbag2_mcap", "rigid flat tool on a soft foam cube; rosbag2 with MCAP storage, joints 1 kHz, "
     "wrench 500 Hz in the base frame, small force bias",
     "--pair foam --format rosbag2-mcap --seed 1 --force-bias 0.4,-0.2,0.8"),
    ("foam.csv", "rigid flat tool on a soft foam cube; CSV table, joints 500 Hz, wrench 250 Hz, 10 digits",
     "--pair foam --format csv --seed 2 --joint-rate 500 --force-rate 250 --csv-digits 10 --force-bias 0,0,1.5"),
    ("suction_rosbag2_sqlite3", "suction cup on a rigid table; rosbag2 with sqlite3 storage, joints and wrench "
     "500 Hz, force sensor clock 4 ms ahead",
     "--pair suction --format rosbag2-sqlite3 --seed 3 --joint-rate 500 --force-rate 500 --clock-offset 0.004 "
     "--force-bias -0.6,0.3,1.1"),
    ("suction_franka_state.bag", "suction cup on a rigid table; ROS 1 bag of franka_msgs/FrankaState at 500 Hz, "
     "header stamps 0.8 s ahead of log time (as on real Franka bags)",
     "--pair suction --format ros1 --seed 4 --joint-rate 500 --clock-offset 0.8 --force-bias 0.5,0.3,-1.2"),
    ("soft_soft.mcap", "suction cup on the foam cube; plain MCAP (ROS 2 CDR), joints 1 kHz, wrench 500 Hz in "
     "the tool frame, force sensor clock 2 ms ahead",
     "--pair soft-soft --format mcap --seed 5 --wrench-frame tool --clock-offset 0.002 --force-bias -0.3,0.2,1.0"),
    ("soft_soft.parquet", "suction cup on the foam cube; Parquet table, joints 1 kHz, wrench 500 Hz, "
     "higher force noise",
     "--pair soft-soft --format parquet --seed 6 --force-noise 0.6 --force-bias 0.2,0.2,-0.5"),
]


def main() -> None:
    entries = []
    for name, description, args in LOGS:
        out = f"sample_logs/{name}"
        command = f"impact simulate logs {args} -o {out} --force"
        print(f"$ {command}", file=sys.stderr)
        run = subprocess.run([sys.executable, "-m", "impact.cli.app", *shlex.split(command)[1:], "--json"],
                             cwd=REPO, capture_output=True, text=True, check=False)
        if run.returncode != 0:
            sys.exit(f"failed: {command}\n{run.stderr}")
        result = json.loads(run.stdout)
        truth = result["ground_truth"]
        sensors = truth.pop("sensors")
        entries.append({
            "file": name,
            "format": result["format"],
            "description": description,
            "command": command,
            "bytes": result["bytes"],
            "topics": result["topics"],
            "ground_truth": {
                "pair": truth["pair"],
                "stiffness_N_per_m": truth["stiffness"],
                "damping_Ns_per_m": truth["damping"],
                "max_penetration_m": truth["max_penetration"],
                "normal": truth["normal"],
                "surface_m": truth["surface"],
                "tool_frame": truth["tool_frame"],
                "seed": truth["seed"],
                "duration_s": truth["duration_s"],
                "pre_impact_velocities_m_per_s": truth["pre_impact_velocities"],
                "commanded_impact_velocities_m_per_s": truth["commanded_impact_velocities"],
                "peak_penetration_m": truth["peak_penetration"],
                "peak_force_N": truth["peak_force"],
                "contact_samples": truth["contact_samples"],
            },
            "sensors": {
                "joint_rate_hz": sensors["joint_rate_hz"],
                "force_rate_hz": sensors["force_rate_hz"],
                "pose_rate_hz": sensors["pose_rate_hz"],
                "encoder_noise_rad": sensors["encoder_noise_rad"],
                "velocity_noise_rad_s": sensors["velocity_noise_rad_s"],
                "joint_torque_noise_Nm": sensors["joint_torque_noise_nm"],
                "external_torque_noise_Nm": sensors["external_torque_noise_nm"],
                "force_noise_N": sensors["force_noise_n"],
                "moment_noise_Nm": sensors["moment_noise_nm"],
                "force_bias_N": sensors["force_bias_n"],
                "clock_offset_s": sensors["clock_offset_s"],
                "wrench_frame": sensors["wrench_frame"],
                "epoch_ns": sensors["epoch_ns"],
            },
        })
    manifest = {
        "about": "Sample logs of impact: simulated learning procedures (sinusoidal penetration + five impacts at "
                 "0.15..0.35 m/s) against Kelvin-Voigt materials. Regenerate: .venv/bin/python "
                 "sample_logs/regenerate.py. Formats: docs/log-formats.md.",
        "logs": entries,
    }
    (HERE / "manifest.toml").write_text(tomli_w.dumps(manifest))
    total = sum(e["bytes"] for e in entries)
    print(f"wrote {len(entries)} logs, {total / 1e6:.2f} MB, and sample_logs/manifest.toml", file=sys.stderr)


if __name__ == "__main__":
    main()
