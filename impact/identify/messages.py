"""What an identification has to say besides its numbers: notes (what was chosen and why) and
warnings (what the user should check), collected in one object as the stages run."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Diagnostics:
    """Notes and warnings of one identification, in the order the stages found them."""

    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    frame_warnings: list[str] = field(default_factory=list)  # about the wrench frame's choice: reported first

    def note(self, text: str) -> None:
        self.notes.append(text)

    def warn(self, text: str) -> None:
        self.warnings.append(text)

    def frame_warnings_first(self) -> None:
        """The final list of warnings: the frame's first, then those of the fit."""
        self.warnings = [*self.frame_warnings, *self.warnings]
