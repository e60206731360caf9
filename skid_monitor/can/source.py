"""A CAN log, or a bag's ``can_msgs/msg/Frame`` topic, as an ``io.drive.Source`` (what ``canlog`` reads)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path

from skid_monitor.can.config import CanSetup
from skid_monitor.can.decoder import Accounting, Decoder
from skid_monitor.can.logs import Progress, read_samples, reader_for
from skid_monitor.core.params import Value
from skid_monitor.core.samples import Sample


class CanLogSource:
    """The frames of ``path`` decoded with ``setup`` (its DBC, signal map and parameters), every frame
    counted in :attr:`acc` (``can.decoder.Accounting``).

    ``fast`` False reads every log format with python-can's reader; ``progress`` is called with the
    bytes (or frames) read; ``can_topic``: a bag's Frame topic (see ``can.logs.read_samples``).
    """

    kind = "can"

    def __init__(self, path: str | Path, setup: CanSetup, *, fast: bool = True, progress: Progress | None = None,
                 can_topic: str | None = None) -> None:
        self.path = Path(path)
        self.setup = setup
        self.fast = fast
        self.progress = progress
        self.can_topic = can_topic
        self.decoder: Decoder = setup.decoder()
        self._first = math.nan
        self._last = math.nan

    def open(self) -> CanLogSource:
        """Check that the file exists and its format can be read (InputFileError otherwise)."""
        reader_for(self.path, fast=self.fast)
        return self

    def __enter__(self) -> CanLogSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        pass

    @property
    def params(self) -> Mapping[str, Value]:
        return self.setup.params

    @property
    def acc(self) -> Accounting:
        return self.decoder.acc

    @property
    def start_time(self) -> float:
        """s, the first sample's stamp (nan before reading: a log's span is known once read)."""
        return self._first

    @property
    def end_time(self) -> float:
        return self._last

    def samples(self) -> Iterator[Sample]:
        """The log's samples in file order (``can.logs.read_samples``)."""
        first = True
        s = None
        for s in read_samples(self.path, self.decoder, fast=self.fast, progress=self.progress,
                              can_topic=self.can_topic):
            if first:
                self._first = s.t
                first = False
            yield s
        if s is not None:
            self._last = s.t

    def report_lines(self) -> list[str]:
        """The frame accounting (``Accounting.lines``)."""
        return self.acc.lines()

    def accounting(self) -> dict[str, int]:
        """The frame accounting flat: its counts, ``samples.<channel>``, ``rejected.<reason>``."""
        acc = self.acc.as_dict()
        counts = {k: int(v) for k, v in acc.items() if isinstance(v, int)}
        counts.update({f"samples.{k}": int(v) for k, v in acc["samples"].items()})
        counts.update({f"rejected.{k}": int(v) for k, v in acc["rejected"].items()})
        return counts
