"""Material files, limit files, atomic outputs and the CLI's error handling."""
from __future__ import annotations

import numpy as np
import pytest

from impact.atomic import atomic_path, write_text_atomic
from impact.errors import InputError, OutputExistsError
from impact.material import Material, MaterialDocument, read_material, write_material
from impact.robot.limits import PANDA_LIMITS, load_limits, preset_limits


def test_material_round_trip(tmp_path):
    m = Material("dice", 1000.0, 20.0, 0.05, stiffness_ci95=(990.0, 1010.0), damping_ci95=(19.0, 21.0))
    path = tmp_path / "dice.toml"
    write_material(path, MaterialDocument(m, fit={"rmse": 0.3}, provenance={"inputs": ["a.bag"]}))
    assert read_material(path) == m
    with pytest.raises(OutputExistsError):
        write_material(path, MaterialDocument(m))


@pytest.mark.parametrize(
    "body, match",
    [
        ("[material]\nstiffness = -5.0\ndamping = 1.0\nmax_penetration = 0.01\n", "stiffness must be positive"),
        ("[material]\nstiffness = 5.0\ndamping = -1.0\nmax_penetration = 0.01\n", "damping"),
        ("[material]\nstiffness = 5.0\ndamping = 1.0\n", "lacks max_penetration"),
        ("[other]\nx = 1\n", "no \\[material\\] table"),
        ("not toml ===", "not a valid TOML"),
    ],
)
def test_material_errors(tmp_path, body, match):
    path = tmp_path / "m.toml"
    path.write_text(body)
    with pytest.raises(InputError, match=match):
        read_material(path)


def test_limits_file_round_trip(tmp_path):
    lines = ['name = "copy"', f"joint_names = {list(PANDA_LIMITS.joint_names)!r}".replace("'", '"')]
    for key in ("q_min", "q_max", "qd_max", "qdd_max", "jerk_max", "tau_max"):
        lines.append(f"{key} = {getattr(PANDA_LIMITS, key).tolist()}")
    lines.append("tau_rate_max = 1000.0")
    path = tmp_path / "limits.toml"
    path.write_text("\n".join(lines) + "\n")
    loaded = load_limits(path)
    np.testing.assert_array_equal(loaded.tau_max, PANDA_LIMITS.tau_max)
    path.write_text("\n".join(lines) + "\nbogus = 1\n")
    with pytest.raises(InputError, match="bogus"):
        load_limits(path)
    with pytest.raises(InputError, match="fr3"):
        preset_limits("kuka")


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    write_text_atomic(target, "ok")
    assert target.read_text() == "ok"


def test_cli_version_and_help(cli):
    assert cli("--version").stdout.startswith("impact ")
    result = cli("--help")
    assert result.exit_code == 0 and "identify" in result.stdout and "N/m" in result.stdout


def test_cli_unknown_option_is_a_usage_error(cli):
    result = cli("--no-such-option")
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr + result.stdout
