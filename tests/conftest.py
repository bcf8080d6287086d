"""Shared fixtures: the robot model, the shared/ folder, a CLI runner."""
from __future__ import annotations

import io
import sys
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import pytest

if sys.version_info < (3, 11):  # Python 3.10 (ROS 2 Humble): test modules import tomllib; tomli is the same parser
    import tomli

    sys.modules.setdefault("tomllib", tomli)

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
SAMPLE_LOGS = REPO / "sample_logs"


@pytest.fixture(scope="session")
def robot():
    from impact.robot import RobotModel

    return RobotModel()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip("../shared is absent")
    return SHARED


@dataclass
class CliResult:
    exit_code: int
    stdout: str
    stderr: str


def run_cli(*args: str) -> CliResult:
    """Run ``impact ARGS`` in-process through the real entry point."""
    from impact.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with redirect_stdout(out), redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return CliResult(code, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    return run_cli


DICE_GRID = """
[configuration]
x = { min = 0.40, max = 0.50, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.20, max = 0.30, count = 2 }
[material]
files = ["dice.toml"]
[build]
interior = "none"
"""


def build_dice_table(folder: Path) -> Path:
    """folder/dice.toml (1000 N/m, 20 N s/m, 5 cm), folder/grid.toml (8 nodes) and the built folder/t.table."""
    from impact.material import Material, MaterialDocument, write_material
    from impact.tables.build import build_table
    from impact.tables.grid import load_grid

    write_material(folder / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    (folder / "grid.toml").write_text(DICE_GRID)
    build_table(load_grid(folder / "grid.toml"), folder / "t.table", workers=1, progress=False)
    return folder / "t.table"
