"""SIGTERM to `impact tables build` with a worker pool: no orphans, the pipes released, the resume exact."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from impact.material import Material, MaterialDocument, write_material
from impact.tables.build import build_table, lattice
from impact.tables.grid import load_grid

# 45 one-point chunks with a long horizon: a build of several seconds on two workers
GRID = """
[configuration]
x = { min = 0.40, max = 0.55, count = 5 }
y = { min = -0.08, max = 0.08, count = 2 }
z = { min = 0.15, max = 0.30, count = 2 }
[material]
files = ["dice.toml"]
[build]
chunk_size = 1
interior = "faces"
[planner]
horizon = 100
"""


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc: the parent pid is field 4 of /proc/PID/stat)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    """Running (a zombie that nobody reaped yet counts as gone: it holds no pipe and computes nothing)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_sigterm_ends_the_workers_at_once_and_the_resume_gives_the_clean_bytes(tmp_path):
    write_material(tmp_path / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    (tmp_path / "grid.toml").write_text(GRID)
    spec = load_grid(tmp_path / "grid.toml")
    out = tmp_path / "t.table"
    parts = Path(str(out) + ".parts")
    impact = Path(sys.executable).with_name("impact")
    proc = subprocess.Popen([str(impact), "tables", "build", str(tmp_path / "grid.toml"), "-o", str(out),
                             "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and len(list(parts.glob("chunk-*.npz"))) < 2:
        time.sleep(0.01)
    assert proc.poll() is None, "the build finished before it could be stopped"
    below = descendants(proc.pid)
    assert len(below) >= 3, below  # two workers and multiprocessing's resource tracker
    stopped = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    # communicate() returns only when every holder of the pipes (the workers too) has closed them
    _, stderr = proc.communicate(timeout=10)
    took = time.monotonic() - stopped
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "stopped by SIGTERM" in stderr and "run the same command to resume" in stderr
    assert took < 5.0, took
    for _ in range(50):  # the resource tracker leaves when its last writer is gone: allow it a moment
        if not any(alive(p) for p in below):
            break
        time.sleep(0.1)
    assert not any(alive(p) for p in below), [p for p in below if alive(p)]
    assert not out.exists()
    kept = len(list(parts.glob("chunk-*.npz")))
    assert 2 <= kept < lattice(spec).chunk_count
    # the resume keeps the finished chunks and ends with the bytes of a clean build
    report = build_table(spec, out, workers=1, progress=False)
    assert report.complete and report.chunks_resumed == kept
    clean = tmp_path / "clean.table"
    build_table(spec, clean, workers=1, progress=False)
    assert out.read_bytes() == clean.read_bytes()


def test_sigterm_to_a_pooled_verify_leaves_no_worker(tmp_path):
    """`tables verify --workers 2` solves its points in a pool too: SIGTERM ends the workers with it."""
    write_material(tmp_path / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    (tmp_path / "grid.toml").write_text(GRID.replace('interior = "faces"', 'interior = "none"')
                                        .replace("count = 5", "count = 2"))
    table = tmp_path / "t.table"
    build_table(load_grid(tmp_path / "grid.toml"), table, workers=1, progress=False)
    before = table.read_bytes()
    impact = Path(sys.executable).with_name("impact")
    proc = subprocess.Popen([str(impact), "tables", "verify", str(table), "--samples", "4000", "--workers", "2",
                             "--certify"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    below: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None and len(below) < 3:
        below = descendants(proc.pid)
        time.sleep(0.05)
    assert proc.poll() is None and len(below) >= 3, "the verification ended before its pool started"
    time.sleep(1.0)  # the workers are solving now
    stopped = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=10)  # returns once no process holds the pipes any more
    assert time.monotonic() - stopped < 5.0 and proc.returncode != 0
    for _ in range(50):
        if not any(alive(p) for p in below):
            break
        time.sleep(0.1)
    assert not any(alive(p) for p in below)
    assert table.read_bytes() == before  # not certified: the run was stopped before its end
