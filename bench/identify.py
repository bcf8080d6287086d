#!/usr/bin/env python3
"""Benchmark of `impact identify` against a bare rosbags read-and-deserialise loop.

A 10-minute, 1 kHz rosbag2 log (MCAP storage) of /joint_states (JointState) and
/ft_sensor/wrench (WrenchStamped), about 1.2 million messages, is made with the
simulator (the learning procedure repeated for ``--minutes``) and cached under
``$IMPACT_BENCH_CACHE`` (default: the system temp folder). Then, in the same run,
each in a fresh process so that peak memory is its own:

  (a) bare: rosbags AnyReader over every message, ``typestore.deserialize_cdr``;
  (b) identify: the whole of `impact identify LOG --json` (read, hash, time base,
      contacts, forward kinematics, fit, report).

  (c) reading only, both ways: the project's fast path (lean MCAP scan + whole-chunk
      CDR decoding, readers.mcap_scan / readers.columnar) and its reference path
      (rosbags storage + one deserialisation per message), same arrays.

(a) and (b) run in alternating pairs (the machine is shared: each pair sees about the
same load), and the load average is printed with each pair. Printed: messages/s of
each, the time ratio identify/bare per pair and of the best of each (goal <= 0.5),
the peak resident memory of each beside the bytes of the arrays identify extracts (a
second, shorter log shows how memory grows with those arrays), and tracemalloc's
peak over reading and identifying as a multiple of the arrays read (goal 1.2).

    .venv/bin/python bench/identify.py [--minutes 10] [--short-minutes 2]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CACHE = Path(os.environ.get("IMPACT_BENCH_CACHE", Path(tempfile.gettempdir()) / "impact-bench-cache"))


def make_log(minutes: float) -> Path:
    """The cached benchmark log (simulated learning procedure, 1 kHz joints and wrench)."""
    path = CACHE / f"identify_{minutes:g}min_1khz"
    if (path / "metadata.yaml").is_file():
        return path
    CACHE.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(REPO))
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    from impact.robot import RobotModel
    from impact.sim.learning import ProcedureConfig, simulate_learning
    from impact.sim.sensors import SensorConfig

    t0 = time.perf_counter()
    print(f"simulating {minutes:g} min at 1 kHz (once; cached in {CACHE}) ...", file=sys.stderr, flush=True)
    sim = simulate_learning(RobotModel(), procedure=ProcedureConfig(duration_s=60.0 * minutes),
                            sensors=SensorConfig(force_rate_hz=1000.0, force_bias_n=(0.3, -0.2, 0.6), seed=7))
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    JointState, WrenchStamped = T["sensor_msgs/msg/JointState"], T["geometry_msgs/msg/WrenchStamped"]
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Wrench, Vector3 = T["geometry_msgs/msg/Wrench"], T["geometry_msgs/msg/Vector3"]
    j, w = sim.joints, sim.wrench
    names = list(j.names)
    tmp = path.with_name(path.name + ".partial")
    if tmp.exists():
        import shutil

        shutil.rmtree(tmp)
    with Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        cj = bag.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        cw = bag.add_connection("/ft_sensor/wrench", WrenchStamped.__msgtype__, typestore=ts)
        events = sorted([(int(t), 0, i) for i, t in enumerate(j.log_time_ns)] +
                        [(int(t), 1, i) for i, t in enumerate(w.log_time_ns)])
        for t, kind, i in events:
            if kind == 0:
                s = int(j.stamp_ns[i])
                msg = JointState(header=Header(stamp=Time(sec=s // 10**9, nanosec=s % 10**9), frame_id=""),
                                 name=names, position=j.position[i], velocity=j.velocity[i], effort=j.effort[i])
                bag.write(cj, t, ts.serialize_cdr(msg, JointState.__msgtype__))
            else:
                s = int(w.stamp_ns[i])
                f, m = w.force[i], w.torque[i]
                msg = WrenchStamped(header=Header(stamp=Time(sec=s // 10**9, nanosec=s % 10**9), frame_id=w.frame_id),
                                    wrench=Wrench(force=Vector3(x=f[0], y=f[1], z=f[2]),
                                                  torque=Vector3(x=m[0], y=m[1], z=m[2])))
                bag.write(cw, t, ts.serialize_cdr(msg, WrenchStamped.__msgtype__))
    tmp.rename(path)
    truth = {"stiffness": sim.truth.stiffness, "damping": sim.truth.damping}
    (CACHE / f"{path.name}.truth.json").write_text(json.dumps(truth))
    print(f"  written {path} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return path


def run_bare(path: Path) -> dict:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        deser = r.typestore.deserialize_cdr
        for conn, _t, raw in r.messages():
            deser(raw, conn.msgtype)
            n += 1
    return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0, "messages": n}


def run_identify(path: Path) -> dict:
    import io
    from contextlib import redirect_stderr, redirect_stdout

    sys.path.insert(0, str(REPO))
    from impact.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    t0, c0 = time.perf_counter(), time.process_time()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            main(["identify", str(path), "--json"])
        except SystemExit as exc:
            if exc.code:
                raise RuntimeError(err.getvalue()) from None
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    doc = json.loads(out.getvalue())
    return {"seconds": seconds, "cpu_seconds": cpu, "messages": doc["provenance"]["messages_read"], "stiffness": doc["stiffness"],
            "damping": doc["damping"], "samples": doc["fit"]["samples"]}


def _read(path: Path, fast: bool) -> dict:
    sys.path.insert(0, str(REPO))
    from impact.identify.readers.messages import TopicRequest
    from impact.identify.readers.rosbags_common import extract_from_reader, open_anyreader

    t0, c0 = time.perf_counter(), time.process_time()
    reader = open_anyreader([path])
    try:
        storage = next(path.glob("*.mcap"))
        got = extract_from_reader(reader, TopicRequest(), None, path.name, columnar=fast,
                                  mcap_file=storage if fast else None)
    finally:
        reader.close()
    return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
            "messages": got.messages_read, "scanned": got.scanned, "decoded": got.messages_decoded_in_chunks}


def run_read_fast(path: Path) -> dict:
    return _read(path, True)


def run_read_plain(path: Path) -> dict:
    return _read(path, False)


def child(kind: str, path: Path) -> dict:
    """Run one measurement in a fresh interpreter; add its peak resident memory."""
    code = (f"import json,sys,resource; sys.path.insert(0,{str(REPO / 'bench')!r}); import identify as b; "
            f"from pathlib import Path; r=b.run_{kind}(Path({str(path)!r})); "
            "r['maxrss_mb']=b.peak_rss_mb(); print(json.dumps(r))")
    base = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0,{str(REPO / 'bench')!r}); "
                           f"sys.path.insert(0,{str(REPO)!r}); import identify as b; "
                           "import impact.cli.app, impact.identify.pipeline, rosbags.highlevel, pinocchio; "
                           "print(b.peak_rss_mb())"],
                          capture_output=True, text=True, check=True)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    if run.returncode != 0:
        raise SystemExit(f"{kind} failed:\n{run.stderr}")
    result = json.loads(run.stdout.strip().splitlines()[-1])
    result["baseline_mb"] = float(base.stdout.strip())
    return result


def peak_rss_mb() -> float:
    """Peak resident memory of this process (VmHWM: reset at exec, unlike ru_maxrss on Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def array_mb(messages: int) -> float:
    """Bytes identify extracts: per JointState 2 int64 times + 2 x 7 float64; per wrench 2 + 6."""
    per = (2 * 8 + 14 * 8 + 2 * 8 + 6 * 8) / 2  # both topics at the same rate
    return messages * per / 2**20


def run_memory(path: Path) -> dict:
    """tracemalloc's peak over reading and identifying, beside the bytes of the arrays read."""
    import tracemalloc

    sys.path.insert(0, str(REPO))
    from impact.identify.pipeline import IdentifyOptions, identify_log
    from impact.identify.readers import read_log
    from impact.robot import RobotModel

    robot = RobotModel()
    tracemalloc.start()
    log = read_log([path])
    arrays = sum(v.nbytes for s in (log.joints, log.wrench, log.pose) if s is not None
                 for v in vars(s).values() if hasattr(v, "nbytes"))
    read_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.reset_peak()
    identify_log(log, lambda: robot, IdentifyOptions())
    peak = max(read_peak, tracemalloc.get_traced_memory()[1])
    return {"arrays_mb": arrays / 2**20, "read_peak_mb": read_peak / 2**20, "peak_mb": peak / 2**20}


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--short-minutes", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=2, help="alternating pairs (bare, identify); the best of each counts")
    ap.add_argument("--no-reading", action="store_true", help="skip the reading-only comparison")
    args = ap.parse_args()
    path = make_log(args.minutes)
    short = make_log(args.short_minutes)
    truth = json.loads((CACHE / f"{path.name}.truth.json").read_text())
    size = sum(p.stat().st_size for p in path.iterdir()) / 2**20
    print(f"log: {path} ({size:.0f} MiB); load average at the start: {_load()}")
    # alternating pairs: the machine is shared, so each pair sees about the same load; the best of each counts
    bares, idents, fasts, plains = [], [], [], []
    for i in range(args.repeats):
        pair = [("bare", bares), ("identify", idents)] if i % 2 == 0 else [("identify", idents), ("bare", bares)]
        for kind, into in pair:
            into.append(child(kind, path))
        print(f"  pair {i + 1}: bare {bares[-1]['seconds']:.2f} s ({bares[-1]['cpu_seconds']:.2f} cpu), identify "
              f"{idents[-1]['seconds']:.2f} s ({idents[-1]['cpu_seconds']:.2f} cpu): ratio "
              f"{idents[-1]['seconds'] / bares[-1]['seconds']:.2f} wall, "
              f"{idents[-1]['cpu_seconds'] / bares[-1]['cpu_seconds']:.2f} cpu; load {_load()}", flush=True)
        if not args.no_reading:
            fasts.append(child("read_fast", path))
            plains.append(child("read_plain", path))
    bare = min(bares, key=lambda r: r["seconds"])
    ident = min(idents, key=lambda r: r["seconds"])
    ratio = ident["seconds"] / bare["seconds"]
    cpu_ratio = min(r["cpu_seconds"] for r in idents) / min(r["cpu_seconds"] for r in bares)
    print(f"bare rosbags loop : {bare['messages']:>9d} msgs in {bare['seconds']:7.2f} s = "
          f"{bare['messages'] / bare['seconds']:9.0f} msg/s, peak RSS {bare['maxrss_mb']:.0f} MB")
    print(f"impact identify   : {ident['messages']:>9d} msgs in {ident['seconds']:7.2f} s = "
          f"{ident['messages'] / ident['seconds']:9.0f} msg/s, peak RSS {ident['maxrss_mb']:.0f} MB "
          f"(k = {ident['stiffness']:.1f} / {truth['stiffness']:g} N/m, d = {ident['damping']:.2f} / "
          f"{truth['damping']:g} N s/m, {ident['samples']} contact samples)")
    print(f"ratio identify / bare = {ratio:.2f} wall, {cpu_ratio:.2f} cpu (best of each; goal <= 0.5: "
          f"{'met' if ratio <= 0.5 else 'NOT met'} on wall time)")
    if fasts:
        fast = min(fasts, key=lambda r: r["cpu_seconds"])
        plain = min(plains, key=lambda r: r["cpu_seconds"])
        print(f"reading only: fast path {fast['cpu_seconds']:.2f} s cpu ({fast['decoded']} of {fast['messages']} msgs "
              f"decoded in chunks, scan {'used' if fast['scanned'] else 'REFUSED'}), reference path "
              f"{plain['cpu_seconds']:.2f} s cpu: fast / reference = {fast['cpu_seconds'] / plain['cpu_seconds']:.2f}, "
              f"fast / bare = {fast['cpu_seconds'] / min(r['cpu_seconds'] for r in bares):.2f}")
    ident_short = child("identify", short)
    grow = ident["maxrss_mb"] - ident_short["maxrss_mb"]
    arrays = array_mb(ident["messages"]) - array_mb(ident_short["messages"])
    print(f"memory: identify peak RSS {ident_short['maxrss_mb']:.0f} MB at {args.short_minutes:g} min, "
          f"{ident['maxrss_mb']:.0f} MB at {args.minutes:g} min (imports alone: {ident['baseline_mb']:.0f} MB); "
          f"growth {grow:.0f} MB for {arrays:.0f} MB more extracted arrays ({grow / max(arrays, 1e-9):.1f} x)")
    mem = child("memory", path)
    print(f"memory (tracemalloc, {args.minutes:g} min): arrays read {mem['arrays_mb']:.0f} MiB; peak while reading "
          f"{mem['read_peak_mb']:.0f} MiB ({mem['read_peak_mb'] / mem['arrays_mb']:.2f} x), over read + identify "
          f"{mem['peak_mb']:.0f} MiB ({mem['peak_mb'] / mem['arrays_mb']:.2f} x the arrays; goal 1.2 x)")
    print(f"load average at the end: {_load()}")


if __name__ == "__main__":
    main()
