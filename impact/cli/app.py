"""The ``impact`` application: subcommands and error handling.

Errors raised as :class:`impact.errors.ImpactError` become one line on stderr
and exit code 2; anything unexpected becomes a one-line internal error (exit
1) unless ``IMPACT_DEBUG=1`` asks for the traceback.

The commands are :class:`impact.cli.lazy.Lazy` entries: each module is
imported when the command line names it (see :mod:`impact.cli.lazy`).
"""
from __future__ import annotations

import os
import sys
import warnings
from typing import TYPE_CHECKING, Annotated, TextIO, cast

import typer

from impact import __version__
from impact.cli.lazy import Lazy, lazy_group
from impact.cli.streams import say
from impact.errors import ImpactError
from impact.pools import SignalInterrupt

if TYPE_CHECKING:
    from typer._click import ClickException  # typer's own (vendored) click

COMMANDS = (
    Lazy("identify", "impact.cli.identify", "Learn a material's stiffness k (N/m) and damping d (N s/m) from "
         "penetration logs (paper Sec. V)."),
    Lazy("plan", "impact.cli.plan", "Plan the largest pre-impact velocity (m/s) at which the tool can hit a soft "
         "material along the normal n and still stop within the allowed penetration without exceeding any joint "
         "limit (paper Secs. III-IV)."),
    Lazy("tables", "impact.cli.tables", "Precomputed safe-velocity tables: build, inspect, lookup, verify, export, "
         "plot."),
    Lazy("simulate", "impact.cli.simulate", "Physics simulation of the Panda against a Kelvin-Voigt material: logs, "
         "impacts, campaigns."),
    Lazy("robot", "impact.cli.robot", "Drive a Franka Research 3 through pylibfranka (extra: pip install "
         "'impact\\[robot]'): the learning procedure that records a penetration log, and the paper's Fig. 4 impact "
         "at the table's speed. Nothing moves without --yes-move; --dry-run only reads the state and checks. Torque "
         "control with a Cartesian impedance law, hard software limits every cycle, the robot stopped and the log "
         "written on any abnormal end. See docs/robot.md."),
    Lazy("logs", "impact.cli.logs", "Inspect robot logs: rosbag2 folders, ROS 1 bags, MCAP, CSV, Parquet."),
)

app = typer.Typer(
    name="impact",
    cls=lazy_group(*COMMANDS),
    help=(
        "Robot-safe impacts with soft contacts (Dehio & Kheddar, ICRA 2021).\n\n"
        "Pipeline: [bold]identify[/] learns a material's stiffness k (N/m) and damping d (N s/m) "
        "from penetration logs; [bold]plan[/] maps the robot's joint limits to the contact direction "
        "and finds the largest pre-impact velocity (m/s) that keeps them; [bold]tables[/] "
        "precomputes that velocity over a grid of poses and materials for a 1 kHz runtime; "
        "[bold]simulate[/] writes realistic logs and checks impacts in closed loop; [bold]logs info[/] "
        "summarises a log.\n\n"
        "All quantities are SI: m, s, kg, N, N m, rad. The contact normal n points into the material "
        "(default 0,0,-1: straight down)."
    ),
    no_args_is_help=True,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, PowerShell); offline
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"impact {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", help="Print the version and exit.", callback=_version, is_eager=True)
    ] = False,
) -> None:
    """Robot-safe impacts with soft contacts."""


def _usage_line(exc: ClickException) -> str:
    """A click usage error (unknown option, bad value, missing argument) as one line with the remedy."""
    where = getattr(getattr(exc, "ctx", None), "command_path", None) or "impact"
    return f"{exc.format_message()} (see '{where} --help')"


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    """Library warnings as one plain line (no source excerpt)."""
    say(f"warning: {message}")


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: every error is one plain line on stderr (exit 2; internal errors exit 1)."""
    with warnings.catch_warnings():
        # floating-point warnings say nothing a user can act on (see impact.cli.lazy.quiet_floating_point)
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.showwarning = _show_warning
        try:
            code = app(args=argv, prog_name="impact", standalone_mode=False)
        except ImpactError as exc:
            say(f"error: {exc}")
            sys.exit(2)
        except typer.TyperException as error:  # click's usage errors (typer's vendored click)
            usage = cast("ClickException", error)  # the one kind of TyperException
            if type(usage).__name__ == "NoArgsIsHelpError":
                usage.show()  # the command's help
                sys.exit(usage.exit_code)
            say(f"error: {_usage_line(usage) if getattr(usage, 'ctx', None) is not None else usage.format_message()}")
            sys.exit(getattr(usage, "exit_code", 2))
        except SignalInterrupt as stop:  # SIGTERM/SIGHUP while outputs were staged: discarded
            say(f"stopped by {stop.signal_name}: no output was written")
            sys.exit(128 + stop.signum)
        except (typer.Abort, KeyboardInterrupt):
            say("interrupted: no output was written")
            sys.exit(130)
        except Exception as exc:  # noqa: BLE001 - the last line of defence, no traceback for users
            if os.environ.get("IMPACT_DEBUG"):
                raise
            say(f"internal error: {type(exc).__name__}: {exc}. This is a bug in impact; run again with "
                "IMPACT_DEBUG=1 for the traceback and report it.")
            sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    main()
