"""CAN log files → monitor samples: one reader class per format behind one registry (as python-can's
``can.io``), and :func:`read_samples`, the one entry point.

:data:`READERS` maps a file suffix to its reader. The text formats have readers of their own, each
held by the tests to python-can's reader of the format, its
:attr:`~skid_monitor.can.logs.base.LogFileReader.reference` (``python -m benchmarks.can`` shows what
they earn): candump ``.log`` in bulk (:mod:`~skid_monitor.can.logs.candump`), Vector ``.asc``
(:mod:`~skid_monitor.can.logs.asc`) and python-can's ``.csv`` (:mod:`~skid_monitor.can.logs.csvlog`);
they count a damaged line and read on. The other formats are read by python-can's reader
(:mod:`~skid_monitor.can.logs.formats`), which stops at a damaged record.
A rosbag (:data:`BAG_SUFFIXES` or a rosbag2 directory) is one more format: :data:`BAG_READER` reads its
``can_msgs/msg/Frame`` topic (:mod:`~skid_monitor.can.logs.rosbag`).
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
from skid_monitor.can.logs.rosbag import BAG_SUFFIXES, FrameBagReader, RosbagsFrameReader, is_bag
from skid_monitor.core.samples import Sample
from skid_monitor.errors import InputFileError

__all__ = [
    "BAG_READER",
    "BAG_SUFFIXES",
    "READERS",
    "SUFFIXES",
    "AscReader",
    "BlfReader",
    "CandumpReader",
    "CanutilsReader",
    "CsvReader",
    "FastAscReader",
    "FastCsvReader",
    "FrameBagReader",
    "LogFileReader",
    "Mf4Reader",
    "Progress",
    "PythonCanReader",
    "RosbagsFrameReader",
    "TextLogReader",
    "TrcReader",
    "check_log",
    "is_bag",
    "read_samples",
    "reader_for",
]

READERS: dict[str, type[LogFileReader]] = {
    cls.suffix: cls for cls in (FastAscReader, BlfReader, CandumpReader, TrcReader, FastCsvReader, Mf4Reader)
}
SUFFIXES: tuple[str, ...] = (".asc", ".blf", ".log", ".trc", ".csv", ".mf4")
BAG_READER: type[FrameBagReader] = FrameBagReader
"""The registry's entry for a rosbag (a rosbag2 directory or a file ending in one of :data:`BAG_SUFFIXES`)."""


def reader_for(path: str | Path, *, fast: bool = True) -> type[LogFileReader]:
    """The reader class of the log ``path`` (its suffix; a directory is a bag); ``fast`` False: python-can's
    for every log format, rosbags' deserializer for a bag.

    InputFileError when the file does not exist, its format is unknown or cannot be read here.
    """
    path = Path(path)
    if path.exists() and is_bag(path):
        cls: type[LogFileReader] = BAG_READER
    else:
        if not path.is_file():
            raise InputFileError(f"log file not found: {path}")
        suffix = path.suffix.lower()
        found = READERS.get(suffix)
        if found is None:
            raise InputFileError(f"{path}: unknown log format {suffix!r} (python-can reads {' '.join(SUFFIXES)}; "
                                 f"rosbags: {' '.join(BAG_SUFFIXES)} or a rosbag2 directory)")
        cls = found
    if not fast and cls.reference is not None:
        cls = cls.reference
    cls.check(path)
    return cls


def check_log(path: str | Path) -> Path:
    """The log's path, or InputFileError when it does not exist or its format cannot be read."""
    reader_for(path)
    return Path(path)


def read_samples(path: str | Path, decoder: Decoder, *, fast: bool = True,
                 progress: Progress | None = None, can_topic: str | None = None) -> Iterator[Sample]:
    """The samples of one log in file order, every frame counted in ``decoder.acc``.

    ``fast`` False reads every format with python-can's reader (``.log``, ``.asc`` and ``.csv`` too).
    ``progress`` is called with the bytes (or frames) read since its last call. ``can_topic``: a bag's
    Frame topic (default ``/from_can_bus``, else its one Frame topic); not used for log files.
    """
    path = Path(path)
    cls = reader_for(path, fast=fast)
    if issubclass(cls, FrameBagReader):
        reader: LogFileReader = cls(path, decoder, progress, topic=can_topic)
    else:
        reader = cls(path, decoder, progress)
    yield from reader.samples()
    acc = decoder.finish()
    if acc.read == 0 or acc.read == acc.rejected.get("unreadable", 0):
        raise InputFileError(f"{path}: no CAN frames could be read" + (f" ({acc.notes[0]})" if acc.notes else ""))
