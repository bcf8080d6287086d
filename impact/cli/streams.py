"""Plain lines on the standard streams: results on stdout, diagnostics on stderr (no Rich, no NumPy)."""
from __future__ import annotations

import sys


def say(text: str) -> None:
    """One plain message line on stderr (a diagnostic, an error, a note of what was written)."""
    sys.stderr.write(text.rstrip("\n") + "\n")
    sys.stderr.flush()


def result_line(text: str) -> None:
    """One plain result line on stdout (what a command reports, so that `impact ... > file` keeps it)."""
    sys.stdout.write(text.rstrip("\n") + "\n")
    sys.stdout.flush()
