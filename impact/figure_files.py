"""Figure files: the format is the one the file name's extension names (PNG, PDF or SVG)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from impact.errors import InputError

# extension -> matplotlib format name
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
STDOUT_FORMAT = "png"  # a figure written to `-` (standard output) has no extension to name its format


def figure_format(path: Path | str, option: str = "--plot") -> str:
    """The format of a figure file by its extension; ``-`` (stdout) is PNG; anything else is refused."""
    if str(path) == "-":
        return STDOUT_FORMAT
    suffix = Path(path).suffix.lower()
    try:
        return FIGURE_FORMATS[suffix]
    except KeyError:
        raise InputError(f"{option} {path}: a figure is written as PNG, PDF or SVG, named by the extension; "
                         f"give a file ending in {', '.join(FIGURE_FORMATS)}") from None


def save_figure(fig: Any, path: Path | str, dpi: int = 110, option: str = "--plot") -> None:
    """Save a matplotlib figure to ``path`` in the format its extension names."""
    fig.savefig(path, dpi=dpi, format=figure_format(path, option))
