"""The formats python-can reads, one reader class each (python-can's own reader inside)."""

from __future__ import annotations

from pathlib import Path

from skid_monitor.can.logs.base import PythonCanReader, QuietDestructorReader
from skid_monitor.errors import InputFileError


class CanutilsReader(PythonCanReader, suffix=".log", python_can="CanutilsLogReader"):
    """candump ``-l`` / ``-L`` text through python-can's CanutilsLogReader."""


class AscReader(PythonCanReader, suffix=".asc", python_can="ASCReader"):
    """Vector ASC through python-can's ASCReader."""


class BlfReader(PythonCanReader, suffix=".blf", python_can="BLFReader"):
    """Vector BLF through python-can's BLFReader."""


class TrcReader(PythonCanReader, suffix=".trc", python_can="TRCReader"):
    """PEAK TRC through python-can's TRCReader."""


class CsvReader(PythonCanReader, suffix=".csv", python_can="CSVReader"):
    """python-can's CSV (timestamp, id, flags, dlc, base64 data) through its CSVReader."""


class Mf4Reader(QuietDestructorReader, suffix=".mf4", python_can="MF4Reader"):
    """ASAM MDF 4 through python-can's MF4Reader; needs asammdf."""

    @classmethod
    def check(cls, path: Path) -> None:
        try:
            import asammdf  # noqa: F401
        except ImportError:
            raise InputFileError(f"{path}: reading .mf4 needs asammdf (pip install asammdf)") from None
