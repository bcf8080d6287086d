"""A bad-input corpus over every command: each case exits 2 with one clean line and leaves nothing behind.

Every case runs ``impact ARGS`` in-process through the real entry point
(``impact.cli.app.main``) against real files in a work folder: inputs (a
material, a grid spec, a built table, a log), damaged and wrong files, a
read-only folder, a folder of user files, a foreign rosbag2 folder, symlinks.
Each case asserts

* exit code 2,
* exactly one line on stderr, starting with ``error: ``, with no traceback and
  no "internal error", holding the words that name the problem (so the
  message is exact: brackets survive, the right option is named),
* the work folder unchanged afterwards: every file, folder and link with its
  size, mode and modification time (no output, partial output, staging
  folder or sidecar left behind; no input overwritten).

A few cases run as subprocesses, to see what a shell sees (the console script).
"""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import DICE_GRID, SAMPLE_LOGS, build_dice_table, run_cli

GRID = DICE_GRID

FOREIGN_ROSBAG2 = """rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - robot_run_0.mcap
  custom_data: {}
"""


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """The work folder: good inputs, bad inputs and awkward output places."""
    w = tmp_path_factory.mktemp("bad_inputs")
    build_dice_table(w)
    lines = (SAMPLE_LOGS / "foam.csv").read_text().splitlines()
    (w / "foam.csv").write_text("\n".join(lines[:400]) + "\n")
    header, first = lines[0], lines[1].split(",")
    col = header.split(",").index("log_time_ns")
    first[col] = ""
    (w / "nan_time.csv").write_text(header + "\n" + ",".join(first) + "\n" + lines[2] + "\n")
    (w / "empty.csv").write_text("")
    (w / "empty.toml").write_text("")
    (w / "bad.toml").write_text("[material\nname = 'x'\n")
    (w / "notes.txt").write_text("not a log\n")
    (w / "text.table").write_text("not a table\n")
    data = (w / "t.table").read_bytes()
    (w / "truncated.table").write_bytes(data[: len(data) // 2])
    (w / "nan_material.toml").write_text("[material]\nname = 'n'\nstiffness = nan\ndamping = 20.0\n"
                                         "max_penetration = 0.05\n")
    (w / "no_config.toml").write_text('[material]\nfiles = ["dice.toml"]\n')
    (w / "swapped_ci.toml").write_text("[material]\nname = 's'\nstiffness = 1000.0\ndamping = 20.0\n"
                                       "max_penetration = 0.05\n[fit]\nstiffness_ci95 = [1010.0, 990.0]\n")
    (w / "glass_grid.toml").write_text(GRID.replace('"dice.toml"', '"glass.toml"'))
    (w / "zero_normal.toml").write_text(GRID + "[contact]\nnormal = [0.0, 0.0, 0.0]\n")
    (w / "nan_grid.toml").write_text(GRID.replace("max = 0.50", "max = nan"))
    (w / "huge_grid.toml").write_text(GRID.replace("count = 2 }\ny", "count = 100000000 }\ny"))
    (w / "bad_limits.toml").write_text("[limits\n")
    bag = (SAMPLE_LOGS / "suction_franka_state.bag").read_bytes()
    (w / "half.bag").write_bytes(bag[: len(bag) // 2])
    mcap = bytearray((SAMPLE_LOGS / "soft_soft.mcap").read_bytes())
    mcap[12] ^= 0xFF  # a byte of the first record's length field
    (w / "flipped.mcap").write_bytes(bytes(mcap))
    shutil.copy(w / "t.table", w / "ro.table")
    os.chmod(w / "ro.table", 0o444)
    (w / "a_folder").mkdir()
    (w / "userdir").mkdir()
    (w / "userdir" / "thesis.txt").write_text("years of work\n")
    (w / "robot_run").mkdir()  # a rosbag2 log that impact did not write
    (w / "robot_run" / "metadata.yaml").write_text(FOREIGN_ROSBAG2)
    # recordings cut short (the recorder killed): a ROS 1 bag without its index, and MCAP files cut before
    # their first whole message (one cut later is read up to the cut: tests/test_cut_recordings.py)
    bag = (SAMPLE_LOGS / "suction_franka_state.bag").read_bytes()
    (w / "cut.bag").write_bytes(bag[: 2 * len(bag) // 3])
    shutil.copytree(SAMPLE_LOGS / "foam_rosbag2_mcap", w / "cut_rosbag2")
    storage = w / "cut_rosbag2" / "foam_rosbag2_mcap.mcap"
    storage.write_bytes(storage.read_bytes()[:300])
    (w / "cut.mcap").write_bytes((SAMPLE_LOGS / "soft_soft.mcap").read_bytes()[:300])
    (w / "robot_run" / "robot_run_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    (w / "out").mkdir()
    (w / "ro").mkdir()
    os.chmod(w / "ro", 0o555)
    (w / "link_to_dir").symlink_to(w / "userdir")
    (w / "dangling.toml").symlink_to(w / "nowhere.toml")
    (w / "link_to_log.csv").symlink_to(w / "foam.csv")
    return w


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root`` (hidden ones too, links not followed): kind, mode, and a file's size and mtime."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(folder) / name
            st = p.lstat()
            # a folder's mtime changes when a file is made and removed in it (the writability probe): not kept
            changed = None if stat.S_ISDIR(st.st_mode) else (st.st_size, st.st_mtime_ns)
            out[str(p.relative_to(root))] = (stat.S_IFMT(st.st_mode), stat.S_IMODE(st.st_mode), changed)
    return out


# (case id, arguments with {work} for the work folder, words the one error line must hold)
CASES: list[tuple[str, list[str], list[str]]] = [
    # -- identify
    ("identify-missing-log", ["identify", "{w}/missing.bag", "-o", "{w}/out/m.toml"], ["not found", "missing.bag"]),
    ("identify-empty-csv", ["identify", "{w}/empty.csv", "-o", "{w}/out/m.toml"], ["empty.csv"]),
    ("identify-wrong-type", ["identify", "{w}/notes.txt", "-o", "{w}/out/m.toml"], ["notes.txt"]),
    ("identify-cut-ros1-bag", ["identify", "{w}/cut.bag", "-o", "{w}/out/m.toml"], ["cut.bag", "rosbag reindex"]),
    ("identify-cut-mcap", ["identify", "{w}/cut_rosbag2", "-o", "{w}/out/m.toml"], ["cut_rosbag2", "mcap recover"]),
    ("identify-cut-plain-mcap", ["identify", "{w}/cut.mcap", "-o", "{w}/out/m.toml"], ["cut.mcap", "mcap recover"]),
    ("identify-folder-not-rosbag2", ["identify", "{w}/a_folder", "-o", "{w}/out/m.toml"], ["a_folder"]),
    ("identify-output-is-input", ["identify", "{w}/foam.csv", "-o", "{w}/foam.csv", "--force"],
     ["also an input", "foam.csv"]),
    ("identify-output-link-to-input", ["identify", "{w}/foam.csv", "-o", "{w}/link_to_log.csv", "--force"],
     ["also an input"]),
    ("identify-output-in-input-folder", ["identify", "{w}/robot_run", "-o", "{w}/robot_run/metadata.yaml",
                                         "--force"], ["input folder"]),
    ("identify-output-is-folder", ["identify", "{w}/foam.csv", "-o", "{w}/userdir", "--force"],
     ["is a folder", "userdir"]),
    ("identify-output-link-to-folder", ["identify", "{w}/foam.csv", "-o", "{w}/link_to_dir", "--force"],
     ["folder", "symlink"]),
    ("identify-read-only-folder", ["identify", "{w}/foam.csv", "-o", "{w}/ro/m.toml"], ["read-only", "chmod"]),
    ("identify-plot-read-only-folder", ["identify", "{w}/foam.csv", "-o", "{w}/out/m.toml", "--plot",
                                        "{w}/ro/p.png"], ["read-only", "ro"]),
    ("identify-output-under-a-file", ["identify", "{w}/foam.csv", "-o", "{w}/notes.txt/m.toml"],
     ["notes.txt is not a folder"]),
    ("identify-log-under-a-file", ["identify", "{w}/notes.txt/run.bag"], ["not found"]),
    ("identify-missing-folder", ["identify", "{w}/foam.csv", "-o", "{w}/nofolder/m.toml"], ["does not exist"]),
    ("identify-same-output-twice", ["identify", "{w}/foam.csv", "-o", "{w}/out/m.toml", "--plot",
                                    "{w}/out/m.toml"], ["same file"]),
    ("identify-dangling-link", ["identify", "{w}/foam.csv", "-o", "{w}/dangling.toml"], ["symlink", "--force"]),
    ("identify-existing-output", ["identify", "{w}/foam.csv", "-o", "{w}/dice.toml"], ["exists", "--force"]),
    ("identify-zero-normal", ["identify", "{w}/foam.csv", "--normal", "0,0,0"], ["no direction"]),
    ("identify-nan-normal", ["identify", "{w}/foam.csv", "--normal", "nan,0,1"], ["--normal", "not finite"]),
    ("identify-bad-method", ["identify", "{w}/foam.csv", "--method", "magic"], ["--method", "magic"]),
    ("identify-bad-joint-map", ["identify", "{w}/foam.csv", "--joint-map", "a-b"], ["--joint-map"]),
    ("identify-limits-file-is-output", ["identify", "{w}/foam.csv", "--limits", "{w}/bad_limits.toml", "-o",
                                        "{w}/bad_limits.toml", "--force"], ["also an input"]),
    ("identify-unknown-option", ["identify", "{w}/foam.csv", "--frobnicate"], ["--frobnicate", "--help"]),
    ("identify-threshold-not-a-number", ["identify", "{w}/foam.csv", "--threshold", "abc"], ["--threshold"]),
    # -- plan
    ("plan-no-configuration", ["plan", "--material", "{w}/dice.toml"], ["--q", "--position"]),
    ("plan-q-wrong-count", ["plan", "--q", "0,0,0", "--material", "{w}/dice.toml"], ["--q", "7"]),
    ("plan-q-nan", ["plan", "--q", "0,nan,0,-2,0,1.5,0.7", "--material", "{w}/dice.toml"], ["--q", "finite"]),
    ("plan-q-outside-limits", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,9", "--material", "{w}/dice.toml"],
     ["limit"]),
    ("plan-missing-material", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                               "{w}/glass.toml"], ["glass.toml"]),
    ("plan-bad-toml-material", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/bad.toml"],
     ["bad.toml"]),
    ("plan-empty-material", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                             "{w}/empty.toml"], ["empty.toml"]),
    ("plan-material-is-folder", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                                 "{w}/a_folder"], ["a_folder"]),
    ("plan-material-wrong-type", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                                  "{w}/foam.csv"], ["foam.csv"]),
    ("plan-nan-material", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                           "{w}/nan_material.toml"], ["stiffness"]),
    ("plan-swapped-interval", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                               "{w}/swapped_ci.toml"], ["stiffness_ci95", "swapped"]),
    ("plan-negative-stiffness", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--stiffness", "-1",
                                 "--damping", "20", "--max-penetration", "0.05"], ["stiffness"]),
    ("plan-infinite-stiffness", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--stiffness", "inf",
                                 "--damping", "20", "--max-penetration", "0.05"], ["stiffness"]),
    ("plan-zero-normal", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                          "--normal", "0,0,0"], ["no direction"]),
    ("plan-plot-read-only-folder", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                                    "{w}/dice.toml", "--plot", "{w}/ro/p.png"], ["read-only"]),
    ("plan-plot-exists", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                          "--plot", "{w}/notes.txt"], ["exists", "--force"]),
    ("plan-plot-is-input", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                            "--plot", "{w}/dice.toml", "--force"], ["also an input"]),
    ("plan-bad-solver", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                         "--solver", "magic"], ["magic"]),
    ("plan-unknown-limits-preset", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material",
                                    "{w}/dice.toml", "--limits", "ur5"], ["ur5"]),
    ("plan-unreachable-position", ["plan", "--position", "5,0,0.3", "--material", "{w}/dice.toml"], ["5"]),
    ("plan-bad-limits-toml", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                              "--limits", "{w}/bad_limits.toml"], ["bad_limits.toml"]),
    ("plan-horizon-not-int", ["plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--material", "{w}/dice.toml",
                              "--horizon", "1e8"], ["--horizon"]),
    # -- tables build
    ("build-missing-grid", ["tables", "build", "{w}/nogrid.toml", "-o", "{w}/out/t.table"], ["nogrid.toml"]),
    ("build-empty-grid", ["tables", "build", "{w}/empty.toml", "-o", "{w}/out/t.table"], ["[configuration]"]),
    ("build-bad-toml", ["tables", "build", "{w}/bad.toml", "-o", "{w}/out/t.table"], ["bad.toml"]),
    ("build-missing-section", ["tables", "build", "{w}/no_config.toml", "-o", "{w}/out/t.table"],
     ["missing section [configuration]"]),
    ("build-unknown-material-file", ["tables", "build", "{w}/glass_grid.toml", "-o", "{w}/out/t.table"],
     ["glass.toml"]),
    ("build-zero-normal", ["tables", "build", "{w}/zero_normal.toml", "-o", "{w}/out/t.table"],
     ["no direction"]),
    ("build-nan-axis", ["tables", "build", "{w}/nan_grid.toml", "-o", "{w}/out/t.table"], ["x"]),
    ("build-huge-count", ["tables", "build", "{w}/huge_grid.toml", "-o", "{w}/out/t.table"], ["count"]),
    ("build-grid-is-folder", ["tables", "build", "{w}/a_folder", "-o", "{w}/out/t.table"], ["a_folder"]),
    ("build-output-is-grid", ["tables", "build", "{w}/grid.toml", "-o", "{w}/grid.toml", "--force"],
     ["also an input"]),
    ("build-output-is-material", ["tables", "build", "{w}/grid.toml", "-o", "{w}/dice.toml", "--force"],
     ["also an input", "dice.toml"]),
    ("build-output-is-folder", ["tables", "build", "{w}/grid.toml", "-o", "{w}/userdir", "--force"],
     ["is a folder"]),
    ("build-output-link-to-folder", ["tables", "build", "{w}/grid.toml", "-o", "{w}/link_to_dir", "--force"],
     ["folder"]),
    ("build-read-only-folder", ["tables", "build", "{w}/grid.toml", "-o", "{w}/ro/t.table"], ["read-only"]),
    ("build-existing-output", ["tables", "build", "{w}/grid.toml", "-o", "{w}/t.table"], ["exists", "--force"]),
    # -- tables verify / lookup / inspect
    ("verify-missing-table", ["tables", "verify", "{w}/none.table"], ["none.table"]),
    ("verify-text-file", ["tables", "verify", "{w}/text.table"], ["text.table"]),
    ("verify-folder", ["tables", "verify", "{w}/a_folder"], ["a_folder"]),
    ("verify-certify-read-only-table", ["tables", "verify", "{w}/ro.table", "--certify", "--samples", "1"],
     ["read-only", "chmod"]),
    ("verify-nan-safety-factor", ["tables", "verify", "{w}/t.table", "--certify", "--safety-factor", "nan"],
     ["--safety-factor"]),
    ("verify-zero-samples", ["tables", "verify", "{w}/t.table", "--samples", "0"], ["--samples"]),
    ("lookup-nan-position", ["tables", "lookup", "{w}/t.table", "--position", "nan,0,0.2", "--material", "dice"],
     ["--position", "finite"]),
    ("lookup-unknown-material", ["tables", "lookup", "{w}/t.table", "--position", "0.45,0,0.25", "--material",
                                 "glass"], ["glass"]),
    ("lookup-no-query", ["tables", "lookup", "{w}/t.table", "--material", "dice"], ["--position"]),
    ("lookup-position-two-numbers", ["tables", "lookup", "{w}/t.table", "--position", "0.45,0", "--material",
                                     "dice"], ["--position", "3"]),
    ("lookup-truncated-table", ["tables", "lookup", "{w}/truncated.table", "--position", "0.45,0,0.25"],
     ["truncated.table"]),
    ("inspect-missing", ["tables", "inspect", "{w}/none.table"], ["none.table"]),
    ("inspect-empty", ["tables", "inspect", "{w}/empty.csv"], ["empty.csv"]),
    ("inspect-truncated", ["tables", "inspect", "{w}/truncated.table"], ["truncated.table"]),
    ("inspect-folder", ["tables", "inspect", "{w}/a_folder"], ["a_folder"]),
    # -- tables export / plot
    ("export-output-is-table", ["tables", "export", "{w}/t.table", "--csv", "{w}/t.table", "--force"],
     ["also an input"]),
    ("export-missing-folder", ["tables", "export", "{w}/t.table", "--csv", "{w}/nofolder/t.csv"],
     ["does not exist"]),
    ("export-output-under-a-file", ["tables", "export", "{w}/t.table", "--csv", "{w}/t.table/nodes.csv"],
     ["t.table is not a folder"]),
    ("export-no-format", ["tables", "export", "{w}/t.table"], ["--csv", "--parquet"]),
    ("export-output-is-folder", ["tables", "export", "{w}/t.table", "--parquet", "{w}/userdir", "--force"],
     ["is a folder"]),
    ("export-read-only-folder", ["tables", "export", "{w}/t.table", "--csv", "{w}/ro/t.csv"], ["read-only"]),
    ("export-bad-table", ["tables", "export", "{w}/text.table", "--csv", "{w}/out/t.csv"], ["text.table"]),
    ("plot-output-is-table", ["tables", "plot", "{w}/t.table", "-o", "{w}/t.table", "--force"],
     ["also an input"]),
    ("plot-code-channel", ["tables", "plot", "{w}/t.table", "-o", "{w}/out/p.png", "--channel", "status"],
     ["--channel"]),
    ("plot-read-only-folder", ["tables", "plot", "{w}/t.table", "-o", "{w}/ro/p.png"], ["read-only"]),
    ("plot-dangling-link", ["tables", "plot", "{w}/t.table", "-o", "{w}/dangling.toml"], ["symlink"]),
    # -- simulate logs / info
    ("logs-bad-format", ["simulate", "logs", "-o", "{w}/out/l", "--format", "bag3"], ["--format", "bag3"]),
    ("logs-over-user-folder", ["simulate", "logs", "-o", "{w}/userdir", "--force"], ["not a log written by impact"]),
    ("logs-over-foreign-rosbag2", ["simulate", "logs", "-o", "{w}/robot_run", "--force"],
     ["impact did not write"]),
    ("logs-csv-over-folder", ["simulate", "logs", "-o", "{w}/userdir", "--format", "csv", "--force"],
     ["is a folder"]),
    ("logs-read-only-folder", ["simulate", "logs", "-o", "{w}/ro/l", "--format", "csv"], ["read-only"]),
    ("logs-custom-without-stiffness", ["simulate", "logs", "-o", "{w}/out/l.csv", "--format", "csv", "--pair",
                                       "custom"], ["--stiffness"]),
    ("logs-unknown-pair", ["simulate", "logs", "-o", "{w}/out/l.csv", "--format", "csv", "--pair", "glass"],
     ["glass"]),
    ("logs-rate-not-dividing", ["simulate", "logs", "-o", "{w}/out/l.csv", "--format", "csv", "--joint-rate",
                                "300"], ["divide"]),
    ("logs-bias-two-numbers", ["simulate", "logs", "-o", "{w}/out/l.csv", "--format", "csv", "--force-bias",
                               "1,2"], ["--force-bias"]),
    ("info-missing", ["logs", "info", "{w}/none.mcap"], ["not found"]),
    ("info-empty-csv", ["logs", "info", "{w}/empty.csv"], ["empty.csv"]),
    ("info-nan-time", ["logs", "info", "{w}/nan_time.csv"], ["log_time_ns", "row 1"]),
    ("info-folder-without-metadata", ["logs", "info", "{w}/a_folder"], ["metadata.yaml"]),
    ("info-metadata-under-a-file", ["logs", "info", "{w}/notes.txt/metadata.yaml"], ["not found"]),
    ("info-half-bag", ["logs", "info", "{w}/half.bag"], ["half.bag", "rosbag reindex"]),
    ("info-flipped-length-mcap", ["logs", "info", "{w}/flipped.mcap"], ["length field", "mcap recover"]),
    ("info-unknown-suffix", ["logs", "info", "{w}/notes.txt"], ["cannot tell the format"]),
    ("info-truncated-mcap", ["logs", "info", "{w}/robot_run/robot_run_0.mcap"], ["robot_run_0.mcap"]),
    # -- simulate impact / campaign
    ("impact-no-source", ["simulate", "impact"], ["--table", "--material"]),
    ("impact-missing-table", ["simulate", "impact", "--table", "{w}/none.table"], ["none.table"]),
    ("impact-bad-log-format", ["simulate", "impact", "--table", "{w}/t.table", "--log", "{w}/out/l",
                               "--log-format", "bag3"], ["--log-format"]),
    ("impact-plot-read-only", ["simulate", "impact", "--table", "{w}/t.table", "--log", "{w}/out/l.csv",
                               "--plot", "{w}/ro/p.png"], ["read-only"]),
    ("impact-log-is-table", ["simulate", "impact", "--table", "{w}/t.table", "--log", "{w}/t.table",
                             "--force"], ["also an input"]),
    ("impact-signals-equals-plot", ["simulate", "impact", "--table", "{w}/t.table", "--signals",
                                    "{w}/out/s.csv", "--plot", "{w}/out/s.csv"], ["same file"]),
    ("campaign-missing-table", ["simulate", "campaign", "--table", "{w}/none.table"], ["none.table"]),
    ("campaign-output-is-table", ["simulate", "campaign", "--table", "{w}/t.table", "-o", "{w}/t.table",
                                  "--force"], ["also an input"]),
    ("campaign-read-only-folder", ["simulate", "campaign", "--table", "{w}/t.table", "-o", "{w}/ro/c.json"],
     ["read-only"]),
    ("campaign-bad-forces", ["simulate", "campaign", "--table", "{w}/t.table", "--f-des", "20,abc"],
     ["--f-des"]),
]


def test_the_corpus_is_large_and_covers_every_command():
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)
    commands = {" ".join(a[:2]) if a[0] in ("tables", "simulate", "logs") else a[0] for _, a, _ in CASES}
    assert commands == {"identify", "plan", "tables build", "tables verify", "tables lookup", "tables inspect",
                        "tables export", "tables plot", "simulate logs", "logs info", "simulate impact",
                        "simulate campaign"}


@pytest.mark.parametrize(("case", "args", "words"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_gives_one_clean_line_and_leaves_nothing(work, case, args, words):
    before = snapshot(work)
    r = run_cli(*[a.format(w=work) for a in args])
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2, (case, r.exit_code, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), (case, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    parts = lines[0].split(": ")
    assert all(a != b for a, b in zip(parts, parts[1:])), (case, "a prefix said twice", lines[0])
    for word in words:
        assert word in lines[0], (case, word, lines[0])
    assert snapshot(work) == before, (case, set(snapshot(work).items()) ^ set(before.items()))


@pytest.mark.parametrize(("args", "words"), [
    (["tables", "build", "{w}/no_config.toml", "-o", "{w}/out/t.table"], ["missing section [configuration]"]),
    (["identify", "{w}/foam.csv", "-o", "{w}/foam.csv", "--force"], ["also an input"]),
    (["plan", "--horizon", "abc"], ["--horizon", "impact plan --help"]),
], ids=["markup-kept", "output-is-input", "usage-error"])
def test_bad_input_as_a_shell_sees_it(work, args, words):
    """The console script in a subprocess: one line on stderr, nothing on stdout, exit 2, no file left."""
    before = snapshot(work)
    impact = Path(sys.executable).with_name("impact")
    proc = subprocess.run([str(impact), *[a.format(w=work) for a in args]], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "COLUMNS": "40"})  # a narrow terminal must not wrap it
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr, proc.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert snapshot(work) == before


def test_numpy_floating_point_warnings_do_not_reach_the_user():
    """`plan --qd 1e300,...` made numpy print "RuntimeWarning: invalid value encountered in dot" with a source
    line (impact/robot/model.py) before its answer; the user sees only the command's own lines."""
    impact = Path(sys.executable).with_name("impact")  # a subprocess: pytest would catch the warnings itself
    r = subprocess.run([str(impact), "plan", "--q", "0,-0.785,0,-2.356,0,1.571,0.785", "--stiffness", "1000",
                        "--damping", "20", "--max-penetration", "0.05", "--qd", "1e300,0,0,0,0,0,0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode in (0, 2), r.stderr
    assert "RuntimeWarning" not in r.stderr and "encountered in" not in r.stderr and ".py:" not in r.stderr
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr


def test_an_input_from_a_terminal_is_refused_not_awaited(work):
    """`--material -` typed at a terminal waited for input without a word; now it says to pipe it in."""
    import os

    impact = Path(sys.executable).with_name("impact")
    leader, follower = os.openpty()
    try:
        proc = subprocess.run([str(impact), "plan", "--material", "-", "--q", "0,-0.785,0,-2.356,0,1.571,0.785"],
                              stdin=follower, capture_output=True, text=True, timeout=60)
    finally:
        os.close(leader)
        os.close(follower)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "--material is to be read from standard input (-), but that is a terminal: pipe it in" in proc.stderr
