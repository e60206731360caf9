"""CAN log files → monitor samples: one reader class per format behind one registry (as python-can's
``can.io``), and :func:`read_samples`, the one entry point.

:data:`READERS` maps a file suffix to its reader. The text formats have readers of their own, each
held by the tests to python-can's reader of the format, its
:attr:`~skid_monitor.can.logs.base.LogFileReader.reference` (``python -m benchmarks.can`` shows what
they earn): candump ``.log`` in bulk (:mod:`~skid_monitor.can.logs.candump`), Vector ``.asc``
(:mod:`~skid_monitor.can.logs.asc`) and python-can's ``.csv`` (:mod:`~skid_monitor.can.logs.csvlog`);
they count a damaged line and read on. The other formats are read by python-can's reader
(:mod:`~skid_monitor.can.logs.formats`), which stops at a damaged record.
A log of which nothing at all can be read raises InputFileError.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from skid_monitor.can.decoder import Decoder
from skid_monitor.can.logs.asc import FastAscReader
from skid_monitor.can.logs.base import LogFileReader, Progress, PythonCanReader, TextLogReader
from skid_monitor.can.logs.candump import CandumpReader
from skid_monitor.can.logs.csvlog import FastCsvReader
from skid_monitor.can.logs.formats import AscReader, BlfReader, CanutilsReader, CsvReader, Mf4Reader, TrcReader
from skid_monitor.core.samples import Sample
from skid_monitor.errors import InputFileError

__all__ = [
    "READERS",
    "SUFFIXES",
    "AscReader",
    "BlfReader",
    "CandumpReader",
    "CanutilsReader",
    "CsvReader",
    "FastAscReader",
    "FastCsvReader",
    "LogFileReader",
    "Mf4Reader",
    "Progress",
    "PythonCanReader",
    "TextLogReader",
    "TrcReader",
    "check_log",
    "read_samples",
    "reader_for",
]

READERS: dict[str, type[LogFileReader]] = {
    cls.suffix: cls for cls in (FastAscReader, BlfReader, CandumpReader, TrcReader, FastCsvReader, Mf4Reader)
}
SUFFIXES: tuple[str, ...] = (".asc", ".blf", ".log", ".trc", ".csv", ".mf4")


def reader_for(path: str | Path, *, fast: bool = True) -> type[LogFileReader]:
    """The reader class of the log ``path`` (its suffix); ``fast`` False: python-can's for every format.

    InputFileError when the file does not exist, its format is unknown or cannot be read here.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"log file not found: {path}")
    suffix = path.suffix.lower()
    cls = READERS.get(suffix)
    if cls is None:
        raise InputFileError(f"{path}: unknown log format {suffix!r} (python-can reads {' '.join(SUFFIXES)})")
    if not fast and cls.reference is not None:
        cls = cls.reference
    cls.check(path)
    return cls


def check_log(path: str | Path) -> Path:
    """The log's path, or InputFileError when it does not exist or its format cannot be read."""
    reader_for(path)
    return Path(path)


def read_samples(path: str | Path, decoder: Decoder, *, fast: bool = True,
                 progress: Progress | None = None) -> Iterator[Sample]:
    """The samples of one log in file order, every frame counted in ``decoder.acc``.

    ``fast`` False reads every format with python-can's reader (``.log``, ``.asc`` and ``.csv`` too).
    ``progress`` is called with the bytes (or frames) read since its last call.
    """
    path = Path(path)
    yield from reader_for(path, fast=fast)(path, decoder, progress).samples()
    acc = decoder.finish()
    if acc.read == 0 or acc.read == acc.rejected.get("unreadable", 0):
        raise InputFileError(f"{path}: no CAN frames could be read" + (f" ({acc.notes[0]})" if acc.notes else ""))
