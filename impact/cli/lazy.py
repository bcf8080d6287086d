"""Commands resolved by name on first use, and their work imported when they run.

Every command module exposes ``register(parent: typer.Typer) -> None``, which adds its command (or its group)
to ``parent``. A group (the application, ``tables``, ``simulate``, ``robot``, ``logs``) lists its commands as
:class:`Lazy` entries: a name, the module that registers it and the summary its ``--help`` lists. The module is
imported when the command line names the command (to run it, to print its help or to complete its options),
not before: ``impact --help`` and ``impact tables --help`` import no command module.

A command module declares the command's options and help and imports only light modules at its top (typer,
rich, the CLI's option modules). The work, which needs the heavy lower layers (NumPy, Pinocchio, the planner
and its solvers, SciPy, casadi, pandas, pyarrow, matplotlib, dask, pylibfranka), is in a ``*_run`` sibling
(:mod:`impact.cli.plan_run` for :mod:`impact.cli.plan`), or a lower layer for the small commands, which the
command's function imports when it runs, with a comment saying so. So ``--help`` of every command imports none
of them (tests/test_cli_lazy.py checks each one), and a run imports what it did before. NumPy's
floating-point warnings are off while a command runs (:func:`quiet_floating_point`).

Start-up, measured on the 2-core build machine against 1d62647 (the command modules imported their work at
their top): median of 11 runs of each ``--help``, the two trees alternating, CPU time (user + system) with the
wall time in brackets; other jobs were running (load average 4.0 to 5.1; a first series at 2.6 to 4.9
gave the same picture, plan 1.95 -> 0.61 s):

===================================  ===============  ===============
command                              before           after
===================================  ===============  ===============
``impact --help``                    0.25 s (0.50)    0.25 s (0.50)
``impact identify --help``           1.20 s (1.73)    0.36 s (0.53)
``impact plan --help``               1.29 s (1.91)    0.36 s (0.55)
``impact tables --help``             0.35 s (0.51)    0.34 s (0.51)
``impact tables build --help``       1.26 s (1.28)    0.34 s (0.34)
``impact tables inspect --help``     0.51 s (0.52)    0.33 s (0.35)
``impact tables lookup --help``      0.57 s (1.14)    0.42 s (0.85)
``impact tables verify --help``      1.38 s (2.18)    0.41 s (0.60)
``impact tables export --help``      0.88 s (1.29)    0.35 s (0.52)
``impact tables plot --help``        1.10 s (2.18)    0.42 s (0.86)
``impact simulate --help``           0.30 s (0.60)    0.31 s (0.61)
``impact simulate logs --help``      1.45 s (2.66)    0.52 s (0.99)
``impact simulate info --help``      0.69 s (1.07)    0.42 s (0.63)
``impact simulate impact --help``    2.02 s (2.98)    0.45 s (0.65)
``impact simulate campaign --help``  1.53 s (2.25)    0.42 s (0.62)
``impact robot --help``              0.40 s (0.60)    0.39 s (0.58)
``impact robot learn --help``        1.31 s (1.68)    0.36 s (0.47)
``impact robot impact --help``       1.26 s (1.83)    0.37 s (0.54)
``impact robot move --help``         1.22 s (1.78)    0.34 s (0.49)
``impact logs --help``               0.34 s (0.51)    0.33 s (0.48)
``impact logs info --help``          0.55 s (0.81)    0.32 s (0.47)
===================================  ===============  ===============

A command that runs imports what it did before: ``plan --q ... --json`` 1.19 s CPU before, 1.10 s after,
``tables lookup`` 0.45 s and 0.46 s (median of 11 each, same series).
"""
from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import typer
import typer.main
from typer.core import TyperCommand, TyperGroup

from impact.cli.finite_options import refuse_non_finite

if TYPE_CHECKING:  # the types of typer's own (vendored) click, as TyperGroup's signatures name them
    from typer._click import Command, Context


@dataclass(frozen=True)
class Lazy:
    """A command of a group, by name: ``module`` (dotted) adds it to a parent with ``register(parent)``."""

    name: str
    module: str
    summary: str  # the first paragraph of the command's help: the line its group's --help shows


class Placeholder(TyperCommand):
    """A command not imported yet: its name and summary, for the group's --help and shell completion."""


class LazyGroup(TyperGroup):
    """A typer group whose commands are :class:`Lazy` entries (see :func:`lazy_group`)."""

    entries: ClassVar[tuple[Lazy, ...]] = ()

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        for entry in self.entries:  # in the entries' order, which is the order --help lists them
            self.commands.setdefault(entry.name, Placeholder(entry.name, help=entry.summary))

    def resolve_command(
        self, ctx: Context, args: list[str]
    ) -> tuple[str | None, Command | None, list[str]]:
        if args:
            self.load(args[0])
        return super().resolve_command(ctx, args)

    def load(self, name: str) -> Command | None:
        """The command ``name``, imported and built on first use; None if the group has no such command."""
        command = self.commands.get(name)
        if not isinstance(command, Placeholder):
            return command
        entry = next(e for e in self.entries if e.name == name)
        register: Callable[[typer.Typer], None] = importlib.import_module(entry.module).register
        holder = typer.Typer(rich_markup_mode=self.rich_markup_mode, suggest_commands=self.suggest_commands)
        register(holder)
        built = typer.main.get_group(holder).commands[name]
        if built.callback is not None and not isinstance(built, TyperGroup):  # a group's callback runs before its
            # command's --help: only commands compute; a NaN or infinite number option never reaches them
            built.callback = quiet_floating_point(refuse_non_finite(built.callback, built.params))
        self.commands[name] = built
        return built


def lazy_group(*entries: Lazy) -> type[LazyGroup]:
    """A :class:`LazyGroup` class over ``entries``, to pass as ``typer.Typer(cls=...)``."""

    class Group(LazyGroup):
        pass

    Group.entries = entries
    return Group


def quiet_floating_point(callback: Callable[..., Any]) -> Callable[..., Any]:
    """``callback`` (a command's run) with NumPy's floating-point warnings off while it runs.

    They say nothing a user can act on: the code checks the finiteness of what it computes and says what is
    wrong in its own words. NumPy is imported when the command runs (every command computes with it), not
    when it is resolved: ``--help`` exits before the callback and stays free of it.
    """

    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        numpy = importlib.import_module("numpy")  # here, not at the top: --help never reaches a callback
        with numpy.errstate(all="ignore"):
            return callback(*args, **kwargs)

    return run
