"""Output rules (impact.atomic, docs/outputs.md): folders, symlinks, modes, all-or-none, fsync before rename."""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pandas as pd
import pytest

from conftest import build_dice_table, run_cli
from impact.atomic import STAGE_PREFIX, check_outputs, write_text_atomic
from impact.errors import OutputError, OutputExistsError



@pytest.fixture(scope="module")
def table(tmp_path_factory) -> Path:
    return build_dice_table(tmp_path_factory.mktemp("outputs"))


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(STAGE_PREFIX))


# -- item 12: folders ------------------------------------------------------
def test_simulate_logs_force_replaces_only_its_own_rosbag2_folder(tmp_path):
    out = tmp_path / "run"
    first = run_cli("simulate", "logs", "-o", str(out), "--duration", "0.3", "--seed", "1", "--json")
    assert first.exit_code == 0, first.stderr
    again = run_cli("simulate", "logs", "-o", str(out), "--duration", "0.3", "--seed", "2", "--force", "--json")
    assert again.exit_code == 0, again.stderr
    # the new log is there (its ground truth says seed 2), with nothing of the old one beside it
    assert json.loads(again.stdout)["ground_truth"]["seed"] == 2
    assert sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "run.mcap"]
    assert '\\"seed\\": 2' in (out / "metadata.yaml").read_text() or '"seed": 2' in (out / "metadata.yaml").read_text()
    # a user file put into the log folder makes it not ours any more: --force refuses and keeps everything
    (out / "notes.txt").write_text("mine\n")
    before = sorted(p.name for p in out.iterdir())
    third = run_cli("simulate", "logs", "-o", str(out), "--duration", "0.3", "--force")
    assert third.exit_code == 2 and "notes.txt" in third.stderr
    assert sorted(p.name for p in out.iterdir()) == before and (out / "notes.txt").read_text() == "mine\n"
    assert leftovers(tmp_path) == []


def test_a_file_never_replaces_a_folder_even_with_force(tmp_path, table):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "a.txt").write_text("keep")
    for args in (["tables", "export", str(table), "--csv", str(folder), "--force"],
                 ["tables", "plot", str(table), "-o", str(folder), "--force"],
                 ["tables", "build", str(table.parent / "grid.toml"), "-o", str(folder), "--force"]):
        r = run_cli(*args)
        assert r.exit_code == 2 and "is a folder" in r.stderr, (args, r.stderr)
        assert (folder / "a.txt").read_text() == "keep" and [p.name for p in folder.iterdir()] == ["a.txt"]
    assert leftovers(tmp_path) == [] and not (tmp_path / "results.parts").exists()


def test_build_parts_folder_with_foreign_content_is_refused_and_kept(tmp_path, table):
    out = tmp_path / "t.table"
    parts = tmp_path / "t.table.parts"
    parts.mkdir()
    (parts / "data.csv").write_text("not ours")
    r = run_cli("tables", "build", str(table.parent / "grid.toml"), "-o", str(out), "--force", "--workers", "1")
    assert r.exit_code == 2 and "data.csv" in r.stderr
    assert [p.name for p in parts.iterdir()] == ["data.csv"] and not out.exists()


# -- item 14: symlinks and modes ------------------------------------------
def test_symlinked_output_is_written_through_and_keeps_the_mode(tmp_path, table):
    target = tmp_path / "store" / "nodes.csv"
    target.parent.mkdir()
    target.write_text("old\n")
    os.chmod(target, 0o640)
    link = tmp_path / "nodes.csv"
    link.symlink_to(target)
    refused = run_cli("tables", "export", str(table), "--csv", str(link))
    assert refused.exit_code == 2 and "--force" in refused.stderr and target.read_text() == "old\n"
    r = run_cli("tables", "export", str(table), "--csv", str(link), "--force")
    assert r.exit_code == 0, r.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)  # the link stays a link
    frame = pd.read_csv(target)  # the target holds the export: one row per node, read back by pandas
    assert len(frame) == 8 and "v_safe_m_per_s" in frame
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert leftovers(target.parent) == [] and leftovers(tmp_path) == []


def test_a_dangling_symlink_is_an_existing_output(tmp_path):
    link = tmp_path / "m.toml"
    link.symlink_to(tmp_path / "elsewhere.toml")
    with pytest.raises(OutputExistsError, match="does not exist; pass --force"):
        write_text_atomic(link, "x = 1\n")
    assert not (tmp_path / "elsewhere.toml").exists()
    write_text_atomic(link, "x = 1\n", force=True)
    assert link.is_symlink() and (tmp_path / "elsewhere.toml").read_text() == "x = 1\n"


def test_read_only_table_is_refused_by_certify_before_any_work(tmp_path, table):
    ro = tmp_path / "ro.table"
    ro.write_bytes(table.read_bytes())
    os.chmod(ro, 0o444)
    r = run_cli("tables", "verify", str(ro), "--certify", "--samples", "2", "--workers", "1")
    assert r.exit_code == 2 and "read-only" in r.stderr and "chmod u+w" in r.stderr
    assert ro.read_bytes() == table.read_bytes() and stat.S_IMODE(ro.stat().st_mode) == 0o444
    # made writable, it is certified in place and keeps its (now 0640) mode
    os.chmod(ro, 0o640)
    r = run_cli("tables", "verify", str(ro), "--certify", "--samples", "2", "--workers", "1", "--json")
    assert r.exit_code in (0, 1), r.stderr
    assert ro.read_bytes() != table.read_bytes() and stat.S_IMODE(ro.stat().st_mode) == 0o640


# -- item 13: an output that is an input ------------------------------------
def test_output_equal_to_an_input_through_a_hard_link_is_refused(tmp_path, table):
    hard = tmp_path / "same.csv"
    os.link(table, hard)  # another name for the table's own bytes
    r = run_cli("tables", "export", str(table), "--csv", str(hard), "--force")
    assert r.exit_code == 2 and "also an input" in r.stderr
    assert hard.read_bytes() == table.read_bytes()


# -- item 15: all outputs or none -------------------------------------------
def test_a_failure_while_writing_the_second_output_commits_neither(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    outputs = check_outputs({"-o": a, "--plot": b}, force=True)
    with pytest.raises(RuntimeError, match="plot failed"), outputs.staged() as stage:
        stage[a].write_text("new a")
        raise RuntimeError("plot failed")
    assert a.read_text() == "old a" and not b.exists() and leftovers(tmp_path) == []


def test_a_failure_during_the_renames_puts_back_what_was_there(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    outputs = check_outputs({"-o": a, "--plot": b}, force=True)
    with pytest.raises(OutputError, match="is a folder"), outputs.staged() as stage:
        stage[a].write_text("new a")
        stage[b].write_text("new b")
        b.unlink()
        b.mkdir()  # the world changed after the check: b is now a folder, which is never replaced
    assert a.read_text() == "old a" and b.is_dir() and leftovers(tmp_path) == []


def test_outputs_are_fsynced_before_they_are_renamed(tmp_path, monkeypatch):
    """A spy around the real os.fsync and os.replace: every staged file is flushed before its rename."""
    events: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    out = tmp_path / "m.toml"
    write_text_atomic(out, "k = 1\n")
    renamed = [src for kind, src in events if kind == "replace"]
    assert len(renamed) == 1 and out.read_text() == "k = 1\n"
    flushed_first = events.index(("fsync", renamed[0])) < events.index(("replace", renamed[0]))
    assert flushed_first
    assert ("fsync", str(tmp_path)) in events[events.index(("replace", renamed[0])):]  # then the folder


def test_simulate_impact_writes_no_log_when_its_plot_cannot_be_written(tmp_path, table):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    r = run_cli("simulate", "impact", "--table", str(table), "--log", str(tmp_path / "run.csv"), "--plot",
                str(ro / "fig.png"), "--no-baseline")
    assert r.exit_code == 2 and "read-only" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro"] and list(ro.iterdir()) == []


def test_a_rename_that_fails_half_way_puts_every_output_back(tmp_path, monkeypatch):
    """Fault injection on the real file system: the second of three renames fails (as a full or vanished disk
    would make it); the first output is taken back, every old file is restored byte for byte."""
    paths = [tmp_path / f"{n}.txt" for n in "abc"]
    for p in paths[:2]:
        p.write_text(f"old {p.stem}")
    outputs = check_outputs({f"--{p.stem}": p for p in paths}, force=True)
    real_replace = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OutputError, match="Input/output error; nothing was written"), outputs.staged() as stage:
        for p in paths:
            stage[p].write_text(f"new {p.stem}")
    monkeypatch.setattr(os, "replace", real_replace)
    assert [p.read_text() for p in paths[:2]] == ["old a", "old b"] and not paths[2].exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


WRITER = """
import os, signal, sys, time
from pathlib import Path
from impact.atomic import check_outputs
folder = Path(sys.argv[1])
outputs = check_outputs({"-o": folder / "a.csv", "--plot": folder / "b.csv"}, False)
with outputs.staged() as stage:
    stage[folder / "a.csv"].write_text("x" * 100000)
    stage[folder / "b.csv"].write_text("half")
    print("staged", flush=True)
    os.kill(os.getpid(), signal.SIG{name})
    time.sleep(30)  # the signal ends the block before this returns
"""


@pytest.mark.parametrize("name", ["TERM", "HUP", "INT"])
def test_a_signal_while_writing_leaves_no_staged_file(tmp_path, name):
    """SIGTERM or SIGHUP (a process manager) in the middle of writing used to end the process at once and leave
    the staged files (.impact-stage-*) behind; now they go, as on Ctrl-C, and no output is in place."""
    import subprocess
    import sys

    (tmp_path / "keep.txt").write_text("a user's file")
    proc = subprocess.run([sys.executable, "-c", WRITER.replace("{name}", name), str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip() == "staged" and proc.returncode != 0
    assert "KeyboardInterrupt" in proc.stderr or "SignalInterrupt" in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


COMMITTER = """
import os, signal, sys
from pathlib import Path
import impact.atomic as atomic
folder = Path(sys.argv[1])
real = os.replace
def replace_then_signal(src, dst):  # the real rename, with a SIGTERM sent just before it
    os.kill(os.getpid(), signal.SIGTERM)
    real(src, dst)
atomic.os.replace = replace_then_signal
outputs = atomic.check_outputs({"-o": folder / "a.csv", "--plot": folder / "b.csv"}, False)
with outputs.staged() as stage:
    stage[folder / "a.csv"].write_text("all of a")
    stage[folder / "b.csv"].write_text("all of b")
print("not reached: the held SIGTERM ends the process once the renames are done", flush=True)
"""


def test_a_signal_during_the_renames_waits_for_them(tmp_path):
    """SIGTERM arriving between the two renames of a commit acts after both: every output in place, whole."""
    import signal
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", COMMITTER, str(tmp_path)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == -signal.SIGTERM, (proc.returncode, proc.stderr)
    assert (tmp_path / "a.csv").read_text() == "all of a" and (tmp_path / "b.csv").read_text() == "all of b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]
