"""Resuming a table build never mixes inputs: every input that changes a node's value is in the sidecar's digest.

Issue 9 item 3: a build interrupted with loose limits, the limits file edited to
the real ones, then resumed, gave 20 of 32 nodes too high (the digest covered
the limits file's path, not its contents). Here every single-input edit (limits
file, material file, URDF, grid spec) is made between an interrupted build and
its resume: the resume is refused naming that input, and the build with
``force`` (discarding the stale chunks) gives the same bytes as a clean build
of the edited inputs, which is checked to differ from the unedited table.
"""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from impact.errors import TableError
from impact.robot.limits import PANDA_LIMITS
from impact.robot.model import panda_urdf_path
from impact.tables import Table
from impact.tables.build import Sidecar, build_table
from impact.tables.grid import load_grid
from impact.tables.inputs import InputDigest, combined, input_digests, to_json
from impact.tables.verify import verify_table

GRID = """
[robot]
limits = "limits.toml"
urdf = "panda.urdf"
[configuration]
x = {{ min = 0.40, max = {x_max}, count = 2 }}
y = {{ min = -0.05, max = 0.05, count = 2 }}
z = {{ min = 0.20, max = 0.30, count = 2 }}
posture_tolerance = 0.0
[material]
files = ["dice.toml"]
[build]
interior = "none"
chunk_size = 2
"""
DICE = """[material]
name = "dice"
stiffness = {stiffness}
damping = 20.0
max_penetration = 0.05
"""


def limits_toml(scale: float) -> str:
    """The Panda's limits with the velocity, acceleration and torque limits multiplied by ``scale``."""
    lim = PANDA_LIMITS

    def row(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    return "\n".join([
        'name = "arm"', "joint_names = [" + ", ".join(f'"{n}"' for n in lim.joint_names) + "]",
        f"q_min = {row(lim.q_min)}", f"q_max = {row(lim.q_max)}", f"qd_max = {row(lim.qd_max * scale)}",
        f"qdd_max = {row(lim.qdd_max * scale)}", f"jerk_max = {row(lim.jerk_max)}",
        f"tau_max = {row(lim.tau_max * scale)}", f"tau_rate_max = {lim.tau_rate_max!r}", ""])


def longer_link3(text: str) -> str:
    """The URDF with panda_joint4 1 cm further out along link 3 (another arm: other IK, Jacobian, masses' lever)."""
    start = text.index('<joint name="panda_joint4"')
    old = 'xyz="0.0825 0 0"'
    at = text.index(old, start)
    return text[:at] + 'xyz="0.0925 0 0"' + text[at + len(old):]


def write_inputs(folder: Path, *, limits_scale: float = 2.0, stiffness: float = 1000.0, x_max: float = 0.50,
                 longer: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "limits.toml").write_text(limits_toml(limits_scale))
    (folder / "dice.toml").write_text(DICE.format(stiffness=stiffness))
    urdf = panda_urdf_path().read_text()
    (folder / "panda.urdf").write_text(longer_link3(urdf) if longer else urdf)
    (folder / "grid.toml").write_text(GRID.format(x_max=x_max))
    return folder / "grid.toml"


def clean_build(folder: Path, **edit) -> bytes:
    grid = write_inputs(folder, **edit)
    out = folder / "t.table"
    report = build_table(load_grid(grid), out, workers=1, progress=False)
    assert report.complete
    return out.read_bytes()


# the input each edit changes, and the words the refusal must contain to name it
EDITS = {
    "limits": ({"limits_scale": 1.0}, "limits file"),
    "material": ({"stiffness": 3000.0}, "material file dice.toml"),
    "urdf": ({"longer": True}, "URDF"),
    "spec": ({"x_max": 0.55}, "another grid spec"),
}


def clean_rebuild(grid: Path, out: Path) -> bytes:
    """Move the table at ``out`` aside, build the same inputs afresh at the same path, return the fresh bytes."""
    out.unlink()
    assert not Path(str(out) + ".parts").exists()
    report = build_table(load_grid(grid), out, workers=1, progress=False)
    assert report.complete and report.chunks_resumed == 0
    return out.read_bytes()


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict[str, Table]:
    """Clean builds: the unedited inputs ("base") and each single edit, each in its own folder."""
    root = tmp_path_factory.mktemp("clean")
    out = {}
    for name, edit in [("base", {}), *((n, e) for n, (e, _) in EDITS.items())]:
        clean_build(root / name, **edit)
        out[name] = Table.open(root / name / "t.table")
    return out


def test_every_edit_changes_node_values(clean):
    """Each edit changes v_max at some node: a resume that mixed chunks of both would give wrong values."""
    base = np.asarray(clean["base"].channel("v_max"))
    for name in EDITS:
        edited = np.asarray(clean[name].channel("v_max"))
        assert np.max(np.abs(edited - base)) > 1e-3, name
    # the issue's case: the loose limits (x2) give higher speeds than the real ones at every node
    assert np.all(base > np.asarray(clean["limits"].channel("v_max")))


def test_resume_after_editing_the_limits_file_names_it_and_equals_a_clean_build(tmp_path, clean):
    """The issue's reproduction: loose limits, interrupted, limits edited to the real ones, resumed."""
    grid = write_inputs(tmp_path, limits_scale=2.0)
    out = tmp_path / "t.table"
    first = build_table(load_grid(grid), out, workers=1, progress=False, max_chunks=2)
    assert not first.complete and len(list(Path(str(out) + ".parts").glob("chunk-*.npz"))) == 2
    (tmp_path / "limits.toml").write_text(limits_toml(1.0))  # the real limits
    with pytest.raises(TableError) as err:
        build_table(load_grid(grid), out, workers=1, progress=False)
    message = str(err.value)
    assert f"limits file {tmp_path / 'limits.toml'} changed" in message
    assert "another grid spec" not in message and "URDF" not in message  # only the input that changed
    assert not out.exists() and len(list(Path(str(out) + ".parts").glob("chunk-*.npz"))) == 2  # nothing lost
    report = build_table(load_grid(grid), out, workers=1, progress=False, force=True)
    assert report.complete and report.chunks_resumed == 0
    assert any("limits file" in why for why in report.discarded)
    resumed = out.read_bytes()
    # the values of the clean build with the real limits (another folder), then the bytes of one at this path
    table, reference = Table.open(out), clean["limits"]
    for channel in ("v_safe", "v_max", "effective_mass", "status"):
        np.testing.assert_array_equal(np.asarray(table.channel(channel)), np.asarray(reference.channel(channel)))
    assert clean_rebuild(grid, out) == resumed


@pytest.mark.parametrize("which", sorted(EDITS))
@settings(max_examples=3, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(done=st.integers(min_value=1, max_value=3))
def test_resume_after_any_single_input_edit_equals_a_clean_build(tmp_path_factory, clean, which, done):
    """For each input, interrupted after ``done`` of 4 chunks: refused naming it; --force equals a clean build."""
    folder = tmp_path_factory.mktemp("resume")
    grid = write_inputs(folder)
    out = folder / "t.table"
    build_table(load_grid(grid), out, workers=1, progress=False, max_chunks=done)
    edit, words = EDITS[which]
    write_inputs(folder, **edit)
    with pytest.raises(TableError, match=re.escape(words)):
        build_table(load_grid(grid), out, workers=1, progress=False)
    report = build_table(load_grid(grid), out, workers=1, progress=False, force=True)
    assert report.complete and report.chunks_resumed == 0 and report.discarded
    table, reference = Table.open(out), clean[which]  # built in another folder, by another evaluator
    for channel in ("v_safe", "v_max", "effective_mass", "status"):
        np.testing.assert_array_equal(np.asarray(table.channel(channel)), np.asarray(reference.channel(channel)))
    resumed = out.read_bytes()
    assert clean_rebuild(grid, out) == resumed


def test_the_unedited_resume_still_resumes_to_the_same_bytes(tmp_path):
    grid = write_inputs(tmp_path)
    out = tmp_path / "t.table"
    build_table(load_grid(grid), out, workers=1, progress=False, max_chunks=2)
    report = build_table(load_grid(grid), out, workers=1, progress=False)
    assert report.complete and report.chunks_resumed == 2 and not report.discarded
    resumed = out.read_bytes()
    assert clean_rebuild(grid, out) == resumed


def test_a_sidecar_from_other_package_versions_is_refused_naming_the_package(tmp_path):
    """Chunks computed with another numpy (here: a sidecar whose recorded numpy version differs)."""
    grid = write_inputs(tmp_path)
    spec = load_grid(grid)
    out = tmp_path / "t.table"
    build_table(spec, out, workers=1, progress=False, max_chunks=1)
    parts = Path(str(out) + ".parts")
    stored = [d if d.key != "versions" else
              InputDigest(d.key, d.what, re.sub(r"numpy [^,]+", "numpy 0.0.1", d.value)) for d in input_digests(spec)]
    (parts / "inputs.json").write_text(to_json(tuple(stored)))
    (parts / "spec.sha256").write_text(combined(tuple(stored)) + "\n")
    with pytest.raises(TableError, match=r"package versions changed \(numpy 0\.0\.1 -> "):
        build_table(spec, out, workers=1, progress=False)


def test_a_sidecar_without_input_digests_is_refused(tmp_path):
    """A sidecar of an older impact (only spec.sha256) is never resumed."""
    grid = write_inputs(tmp_path)
    spec = load_grid(grid)
    out = tmp_path / "t.table"
    build_table(spec, out, workers=1, progress=False, max_chunks=1)
    parts = Path(str(out) + ".parts")
    (parts / "inputs.json").unlink()
    (parts / "spec.sha256").write_text(f"{spec.digest()} impact 0.1.0\n")
    with pytest.raises(TableError, match="no input digests"):
        build_table(spec, out, workers=1, progress=False)


def test_an_input_edited_while_the_build_runs_writes_no_table(tmp_path):
    grid = write_inputs(tmp_path)
    out = tmp_path / "t.table"
    sidecar = Sidecar(out, load_grid(grid))
    sidecar.open(discard_other=False)
    sidecar.check_unchanged()  # nothing changed yet
    (tmp_path / "dice.toml").write_text(DICE.format(stiffness=1500.0))
    sidecar.check_unchanged()  # a material file is read once, into the spec: editing it later changes nothing
    (tmp_path / "limits.toml").write_text(limits_toml(1.0))
    with pytest.raises(TableError, match=r"inputs changed while the build ran: limits file .* changed"):
        sidecar.check_unchanged()
    shutil.rmtree(sidecar.folder)


def test_verify_refuses_a_table_whose_limits_file_changed_since_the_build(tmp_path):
    grid = write_inputs(tmp_path)
    out = tmp_path / "t.table"
    build_table(load_grid(grid), out, workers=1, progress=False)
    verify_table(out, 1, seed=0)  # the same inputs: verifies
    (tmp_path / "limits.toml").write_text(limits_toml(1.0))
    with pytest.raises(TableError, match="limits file .* changed .* since the table was built"):
        verify_table(out, 1, seed=0)


def test_a_worker_with_other_inputs_than_the_client_refuses(tmp_path):
    """A Dask worker reads its own copy of the limits file: one that differs from the client's is named."""
    from impact.tables.build import evaluate_chunk

    grid = write_inputs(tmp_path)
    spec = load_grid(grid)
    client = to_json(input_digests(spec))
    assert len(evaluate_chunk(spec.to_json(), 0, client)) > 0  # the same inputs: solved
    (tmp_path / "limits.toml").write_text(limits_toml(1.0))  # the "worker's" copy differs
    with pytest.raises(TableError, match=r"other inputs than the client: limits file .*limits\.toml changed"):
        evaluate_chunk(spec.to_json(), 0, client)
