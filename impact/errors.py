"""The package's exception types.

Every error that a user can cause is raised as an :class:`ImpactError`
subclass whose message says what was wrong and what to do. The CLI turns them
into one line on standard error and exit code 2; library users catch them.
"""


class ImpactError(Exception):
    """Base class of every error raised on purpose by ``impact``."""


class InputError(ImpactError):
    """A file, option or value given by the user cannot be used."""


class OutputError(InputError):
    """An output path cannot be written: a folder, read-only, an input of the command, a missing folder."""


class OutputExistsError(OutputError):
    """An output file exists already and ``force`` was not given."""


class ModelError(ImpactError):
    """The robot model cannot be built or does not have what is asked of it."""


class UnreachableError(ModelError):
    """Inverse kinematics found no configuration for a target."""

    def __init__(self, message: str, distance: float) -> None:
        super().__init__(message)
        self.distance = distance


class LogError(InputError):
    """A log cannot be read, or does not hold the streams needed."""


class FitError(ImpactError):
    """The material cannot be identified from the data."""


class PlanError(ImpactError):
    """A planning problem is malformed (an infeasible one is not an error)."""


class TableError(ImpactError):
    """A table file or grid specification is invalid."""


class RobotError(ImpactError):
    """The real robot cannot be reached, speaks another protocol, refused a command or stopped a motion."""
