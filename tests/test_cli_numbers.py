"""Every number option of every command, given NaN, infinities, -1 and huge values: a clean answer or a clean error.

The options are read from the real command tree (``impact.cli.app``), so an option added later is covered
without a change here; a command with number options but no base invocation below fails the test. Each
value replaces the option's value in an otherwise valid invocation, run through the real entry point:

* NaN, +inf and -inf of a float option: exit 2, one line ``error: ...`` that names the option;
* -1 and 1e308 of a float option, -1 and 10**30 of an integer option: exit 0 or 2, never an internal error
  or a traceback; a log written from such values holds only finite numbers.

Found by this probe before the fixes: ``--seed -1`` (four commands), ``identify --clock-offset inf``,
``simulate logs --clock-offset 1e308`` / ``--target-force inf``, ``simulate impact --height inf``,
``simulate campaign --height-max inf`` and ``--payload-mass 1e308``, ``tables build --scheduler nan`` gave internal errors;
``simulate impact --baseline-speed nan`` ran a baseline at a NaN speed with exit 0, ``simulate logs
--force-noise 1e308`` (or ``--force-bias 1e308,0,0``) wrote a log with infinite forces, ``simulate logs --max-penetration nan`` was accepted
and dropped; ``robot learn --max-force 1e308`` (a force limit that never stops) reached the robot's checks.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
import typer

from conftest import SAMPLE_LOGS, build_dice_table, run_cli

Q = "0,-0.785,0,-2.356,0,1.571,0.785"
NO_ROBOT = "127.0.0.3"  # loopback, nothing listens there: a robot command gets no further than its checks


def base_invocations(w: Path) -> dict[str, list[str]]:
    """A valid invocation of each command with number options (short: a 0.05 s run, one campaign run)."""
    out = w / "out"
    return {
        "identify": ["identify", f"{w}/foam.csv", "-o", f"{out}/m.toml", "--force"],
        "plan": ["plan", "--q", Q, "--stiffness", "1000", "--damping", "20", "--max-penetration", "0.05"],
        "tables build": ["tables", "build", f"{w}/grid.toml", "-o", f"{out}/t.table", "--force"],
        "tables lookup": ["tables", "lookup", f"{w}/t.table", "--position", "0.45,0,0.25", "--material", "dice"],
        "tables verify": ["tables", "verify", f"{w}/t.table", "--samples", "2"],
        "simulate logs": ["simulate", "logs", "-o", f"{out}/l.csv", "--format", "csv", "--duration", "0.5",
                          "--force"],
        "simulate impact": ["simulate", "impact", "--table", f"{w}/t.table", "--duration", "0.05", "--no-baseline"],
        "simulate campaign": ["simulate", "campaign", "--table", f"{w}/t.table", "--n", "1", "-o", f"{out}/c.json",
                              "--force"],
        "robot learn": ["robot", "learn", "--host", NO_ROBOT, "--surface", "0.45,0,0.2", "--dry-run"],
        "robot impact": ["robot", "impact", "--host", NO_ROBOT, "--contact", "0.45,0,0.2", "--table",
                         f"{w}/t.table", "--dry-run"],
        "robot move": ["robot", "move", "--host", NO_ROBOT, "--q", Q, "--dry-run"],
        "tables plot": ["tables", "plot", f"{w}/t.table", "-o", f"{out}/map.png", "--force"],
    }


def number_options(kinds: tuple[type, ...] = (float, int)) -> list[tuple[str, str, type]]:
    """(command path, flag, its type) of every option of one of ``kinds`` in the real command tree."""
    from impact.cli.app import app

    found: list[tuple[str, str, type]] = []

    def walk(command: object, path: list[str]) -> None:
        if hasattr(command, "list_commands"):
            for name in command.list_commands(None):  # type: ignore[attr-defined]
                walk(command.load(name), [*path, name])  # type: ignore[attr-defined]
            return
        for p in command.params:  # type: ignore[attr-defined]
            if getattr(p, "param_type_name", "") != "option" or p.is_flag:
                continue
            kind = getattr(getattr(p, "type_descriptor", None), "annotation", None)
            args = getattr(kind, "__args__", (kind,))  # float | None -> float
            for t in kinds:
                if t in args:
                    found.append((" ".join(path), p.opts[0], t))
                    break

    walk(typer.main.get_command(app), [])
    return found


OPTIONS = number_options()
TEXTS = [(c, f) for c, f, _ in number_options((str,))]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    w = tmp_path_factory.mktemp("numbers")
    build_dice_table(w)
    lines = (SAMPLE_LOGS / "foam.csv").read_text().splitlines()
    (w / "foam.csv").write_text("\n".join(lines[:400]) + "\n")
    return w


def test_the_probe_knows_every_command_with_number_options(work):
    commands = {c for c, _, _ in OPTIONS} | {c for c, _ in TEXTS}
    assert len(OPTIONS) >= 75 and len(TEXTS) >= 60
    assert commands <= set(base_invocations(work)), commands - set(base_invocations(work))


def invoke(work: Path, command: str, flag: str, value: str):
    args = list(base_invocations(work)[command])
    if flag in args:
        args[args.index(flag) + 1] = value
    else:
        args += [flag, value]
    shutil.rmtree(work / "out", ignore_errors=True)
    (work / "out").mkdir()
    return run_cli(*args)


def clean(r) -> list[str]:
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert r.exit_code in (0, 2), (r.exit_code, r.stderr)
    if r.exit_code == 2:
        assert lines and lines[-1].startswith("error: "), r.stderr
    return lines


FLOATS = [(c, f) for c, f, t in OPTIONS if t is float]


@pytest.mark.parametrize(("command", "flag"), FLOATS, ids=[f"{c} {f}" for c, f in FLOATS])
def test_nan_and_infinite_floats_are_refused_by_name(work, command, flag):
    for value in ("nan", "inf", "-inf"):
        r = invoke(work, command, flag, value)
        lines = clean(r)
        assert r.exit_code == 2, (command, flag, value, r.stdout[-300:])
        assert len(lines) == 1 and flag in lines[0], (command, flag, value, lines)


@pytest.mark.parametrize(("command", "flag", "kind"), OPTIONS, ids=[f"{c} {f}" for c, f, _ in OPTIONS])
def test_negative_and_huge_numbers_end_cleanly(work, command, flag, kind):
    for value in (("-1", "1e308") if kind is float else ("-1", str(10**30))):
        r = invoke(work, command, flag, value)
        clean(r)
        log = work / "out" / "l.csv"
        if r.exit_code == 0 and log.exists():  # a written log holds finite numbers only
            for row in log.read_text().splitlines()[1:]:
                for cell in row.split(",")[1:]:
                    try:
                        x = float(cell)
                    except ValueError:
                        continue
                    assert math.isfinite(x), (command, flag, value, row[:120])


@pytest.mark.parametrize(("command", "flag"), TEXTS, ids=[f"{c} {f}" for c, f in TEXTS])
def test_text_options_with_non_finite_or_huge_numbers_end_cleanly(work, command, flag):
    """Vectors (--position, --q, --f-t-ee, --box, --f-des lists), names and addresses given NaN, inf or 1e308
    in some place: exit 0 or 2, never an internal error (``tables build --scheduler nan`` was one)."""
    for value in ("nan", "nan,0,0", "0,nan,0,0,0,0,0", "1e308,0,0", "inf,0,0,0,0,0,0", "20,nan"):
        clean(invoke(work, command, flag, value))
