"""The package's exceptions, one hierarchy, and the output directory check every ``--out`` shares.

- :class:`SkidMonitorError`: the base of every error the package raises on purpose.
- :class:`UserError`: a mistake in the user's input; the command line and the node print its
  message as one line (exit code 2), never a traceback.

  - :class:`ParameterError`: a parameter value that is refused (also a ``ValueError``).
  - :class:`InputFileError`: a file that cannot be read as what it claims to be (bag, CAN log, DBC,
    signal map, parameter file).

    - :class:`NoInputTopicsError`: a bag without any of the monitor's input topics; it carries the
      bag's topics and types, so a caller can read the bag's raw CAN instead (``fleet.sources``).
  - :class:`OutputError`: an output that cannot be written (directory, file, full disk).
  - :class:`SourceError`: a live input source that cannot be opened (CAN interface, channel).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "InputFileError",
    "NoInputTopicsError",
    "OutputError",
    "ParameterError",
    "SkidMonitorError",
    "SourceError",
    "UserError",
    "make_output_dir",
]


class SkidMonitorError(Exception):
    """Base of every error skid_monitor raises on purpose."""


class UserError(SkidMonitorError):
    """A mistake in the user's input (file, parameter, option): reported as one line, no traceback."""


class ParameterError(UserError, ValueError):
    """A parameter value that is refused, with the reason in the message."""


class InputFileError(UserError):
    """A file that cannot be read as what it is given for (bag, CAN log, DBC, signal map, parameters)."""


class NoInputTopicsError(InputFileError):
    """A bag with none of the monitor's input topics (with their types); :attr:`topics` is what it has."""

    FRAME_TYPE = "can_msgs/msg/Frame"

    def __init__(self, message: str, topics: dict[str, str]) -> None:
        super().__init__(message)
        self.topics = topics  # topic → message type, of the whole bag

    @property
    def frame_topics(self) -> list[str]:
        """The bag's topics of raw CAN frames (``can_msgs/msg/Frame``), sorted."""
        return sorted(t for t, ty in self.topics.items() if ty == self.FRAME_TYPE)


class OutputError(UserError):
    """An output (directory or file) that cannot be written."""


class SourceError(UserError):
    """A live input source (a CAN interface or channel) that cannot be opened."""


def make_output_dir(path: str | Path) -> Path:
    """Create the output directory ``path`` (and its parents) if needed; OutputError if it cannot be."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output directory {out}: {exc.strerror or exc}") from None
    return out
