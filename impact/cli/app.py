"""The ``impact`` application: subcommands and error handling.

Errors raised as :class:`impact.errors.ImpactError` become one line on stderr
and exit code 2; anything unexpected becomes a one-line internal error (exit
1) unless ``IMPACT_DEBUG=1`` asks for the traceback.
"""
from __future__ import annotations

import os
import sys
from typing import Annotated

import typer

from impact import __version__
from impact.cli import identify as identify_cli
from impact.cli import logs as logs_cli
from impact.cli import plan as plan_cli
from impact.cli import robot as robot_cli
from impact.cli import simulate as simulate_cli
from impact.cli import tables as tables_cli
from impact.cli.common import say
from impact.errors import ImpactError

app = typer.Typer(
    name="impact",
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


identify_cli.register(app)
plan_cli.register(app)
app.add_typer(tables_cli.app, name="tables")
app.add_typer(simulate_cli.app, name="simulate")
app.add_typer(robot_cli.app, name="robot")
app.add_typer(logs_cli.app, name="logs")


def _usage_line(exc) -> str:
    """A click usage error (unknown option, bad value, missing argument) as one line with the remedy."""
    where = getattr(getattr(exc, "ctx", None), "command_path", None) or "impact"
    return f"{exc.format_message()} (see '{where} --help')"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ARG001
    """Library warnings as one plain line (no source excerpt)."""
    say(f"warning: {message}")


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: every error is one plain line on stderr (exit 2; internal errors exit 1)."""
    import warnings

    import numpy as np

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        # floating-point warnings of numpy (invalid value, divide by zero, empty slice) say nothing a user can act
        # on: the code checks the finiteness of what it computes and says what is wrong in its own words
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.showwarning = _show_warning
        try:
            code = app(args=argv, prog_name="impact", standalone_mode=False)
        except ImpactError as exc:
            say(f"error: {exc}")
            sys.exit(2)
        except typer.TyperException as exc:  # click's usage errors (typer's vendored click)
            if type(exc).__name__ == "NoArgsIsHelpError":
                exc.show()  # the command's help
                sys.exit(exc.exit_code)
            say(f"error: {_usage_line(exc) if getattr(exc, 'ctx', None) is not None else exc.format_message()}")
            sys.exit(getattr(exc, "exit_code", 2))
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
