"""The lazy command groups (impact/cli/lazy.py): what --help lists, what it imports, completion through them."""
from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer
import typer.main

from impact.cli.app import app
from impact.cli.lazy import LazyGroup, Placeholder

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "pinocchio", "casadi", "scipy", "matplotlib", "pandas", "pyarrow", "dask", "pylibfranka", "daqp")
# the work of every command: lower layers that --help must not import (each one imports NumPy or worse)
LOWER = ("impact.plan", "impact.robot", "impact.identify", "impact.tables", "impact.sim", "impact.logs", "impact.franka")
COMMANDS = ("identify", "plan", "tables build", "tables inspect", "tables lookup", "tables verify", "tables export",
            "tables plot", "simulate logs", "simulate info", "simulate impact", "simulate campaign", "robot learn",
            "robot impact", "robot move", "logs info")


def tree():
    """(path, command, group it belongs to) of every command, each resolved by name as the command line does."""
    out = []

    def walk(group, path):
        ctx = typer.Context(group)
        for name in group.list_commands(ctx):
            command = group.resolve_command(ctx, [name])[1]
            out.append((" ".join([*path, name]), command, group))
            if hasattr(command, "list_commands"):
                walk(command, [*path, name])

    walk(typer.main.get_command(app), [])
    return out


def imported_by(*args: str) -> dict[str, bool]:
    """Which heavy libraries and impact.cli modules ``impact ARGS`` imports (in a fresh interpreter)."""
    code = ("import sys\nfrom impact.cli.app import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "import json\nsys.stderr.write(json.dumps(sorted(sys.modules)))\n")
    env = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "120"}
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=120,
                       check=True)
    modules = set(json.loads(r.stderr.strip().splitlines()[-1]))
    lower = sorted(m for m in modules if m.startswith(tuple(f"{p}." for p in LOWER)) or m in LOWER)
    return {name: name in modules for name in (*HEAVY, *sorted(m for m in modules if m.startswith("impact.cli.")),
                                               *lower)}


def test_each_listed_summary_is_the_first_paragraph_of_the_commands_help():
    seen = tree()
    assert {p for p, _, _ in seen} >= {"identify", "plan", "tables lookup", "simulate campaign", "robot move",
                                       "logs info", "simulate info"}
    for path, command, group in seen:
        assert not isinstance(command, Placeholder), path
        entry = next(e for e in type(group).entries if e.name == path.split()[-1])
        assert isinstance(group, LazyGroup)
        assert inspect.cleandoc(command.help or "").split("\n\n")[0] == entry.summary, path


def test_the_help_of_every_command_lists_all_its_options(cli, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # wide enough that no option name is cut
    for path, command, _ in tree():
        r = cli(*path.split(), "--help")
        assert r.exit_code == 0, (path, r.stderr)
        text = " ".join(r.stdout.split())
        for param in command.params:
            for opt in (*param.opts, *param.secondary_opts):
                if opt.startswith("-"):
                    assert opt in text, (path, opt)


def test_help_of_the_application_and_of_a_group_imports_no_command_module_and_no_heavy_library():
    for args in (["--help"], ["tables", "--help"], ["simulate"], ["robot", "--help"]):
        loaded = imported_by(*args)
        assert not any(loaded[name] for name in HEAVY), (args, loaded)
        commands = [m for m, v in loaded.items() if m.startswith("impact.cli.") and v]
        assert set(commands) <= {"impact.cli.app", "impact.cli.lazy", "impact.cli.finite_options", "impact.cli.streams",
                                 "impact.cli.tables", "impact.cli.simulate", "impact.cli.robot"}, (args, commands)


def test_the_listed_commands_are_all_the_commands():
    assert {p for p, command, _ in tree() if not hasattr(command, "list_commands")} == set(COMMANDS)


@pytest.mark.parametrize("path", COMMANDS)
def test_help_of_a_command_imports_its_options_only_and_no_heavy_library(path):
    loaded = imported_by(*path.split(), "--help")
    assert not any(loaded[name] for name in HEAVY), (path, {n for n in HEAVY if loaded[n]})
    assert not any(loaded.get(m) for m in loaded if m.startswith(LOWER)), (path, [m for m in loaded if loaded[m]])
    assert not any(loaded[m] for m in loaded if m.endswith("_run")), path  # the work: imported when it runs


def test_a_command_imports_its_own_module_only():
    loaded = imported_by("tables", "lookup", "--help")
    assert loaded["impact.cli.tables_query"] and not loaded.get("impact.cli.tables_query_run")
    assert not any(loaded.get(f"impact.cli.{m}") for m in ("plan", "identify", "tables_build", "simulate_impact"))


def test_a_run_imports_its_work_and_computes_without_floating_point_warnings():
    """A run imports the command's work module (and NumPy) when it runs; numpy.errstate is on while it does."""
    code = ("import sys\nimport numpy\nfrom impact.cli import plan_run\nreal = plan_run.run_plan\n"
            "def spy(**values):\n    sys.stderr.write(repr(numpy.geterr()) + '\\n')\n    real(**values)\n"
            "plan_run.run_plan = spy\nfrom impact.cli.app import main\nmain(sys.argv[1:])\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = ["plan", "--q", "0,-0.3,0,-2.2,0,2.0,0.79", "--stiffness", "1000", "--damping", "20",
            "--max-penetration", "0.02", "--json"]
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines()[0] == repr({"divide": "ignore", "over": "ignore", "under": "ignore",
                                             "invalid": "ignore"})
    assert json.loads(r.stdout)["v_max"] > 0


@pytest.mark.parametrize(("words", "cword", "want"), [
    ("impact simulate ca", "2", ["campaign"]),
    ("impact tables lookup t.table --pos", "4", ["--position"]),
    ("impact pl", "1", ["plan"]),
])
def test_completion_through_the_lazy_groups(words, cword, want):
    env = {**os.environ, "_IMPACT_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": cword,
           "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-m", "impact"], env=env, capture_output=True, timeout=120, check=False)
    assert done.returncode == 0 and done.stdout.decode().split() == want, done.stderr
