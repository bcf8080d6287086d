"""Commands resolved by name on first use: the one place where the CLI defers an import.

Every CLI module imports what it needs at its top and exposes ``register(parent: typer.Typer) -> None``,
which adds its command (or its group) to ``parent``. A group (the application, ``tables``, ``simulate``,
``robot``, ``logs``) lists its commands as :class:`Lazy` entries: a name, the module that registers it and
the summary its ``--help`` lists. The module is imported when the command line names the command (to run
it, to print its help or to complete its options), not before: ``impact --help`` and ``impact tables
--help`` import no command module, and so none of the heavy lower layers (pinocchio, casadi, scipy,
matplotlib, dask, pylibfranka).

Start-up, measured on the 2-core build machine against the start tree (06483f1: the application imported
every command module at start-up, and the lower layers inside the command functions): median of 11 runs of
``--help``, the two trees alternating, load average about 4 (other jobs running), CPU time (user + system)
with the wall time in brackets:

==============================  ===============  ===============
command                          before           after
==============================  ===============  ===============
``impact --help``                0.42 s (0.82)    0.22 s (0.43)
``impact tables --help``         0.53 s (1.00)    0.34 s (0.67)
``impact tables lookup --help``  0.53 s (0.88)    0.52 s (0.81)
``impact plan --help``           0.58 s (1.11)    1.16 s (2.10)
==============================  ===============  ===============

``plan --help`` pays for the plan module's imports at its top (the planner: scipy.optimize, casadi; the robot
presets: pinocchio, scipy.spatial), which a run of ``impact plan`` imports in both trees (``plan --q ... --json``,
median of 5, each tree with its own lower layers: 1.54 s CPU before, 1.38 s after). Deferring them again would
take a second, lazily imported module per command.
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
            built.callback = quiet_floating_point(built.callback)  # command's --help: only commands compute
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
