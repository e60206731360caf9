"""python-can's ``.csv`` line by line: unmapped ids skipped with one dict lookup per frame.

Columns ``timestamp,arbitration_id,extended,remote,error,dlc,data`` (data in base64, one header
line). A line that is not seven fields, or whose id, stamp or data cannot be read, is one
``rejected['unreadable']`` and reading goes on (python-can's CSVReader stops there). The tests hold
it to python-can's CSVReader (:attr:`FastCsvReader.reference`).
"""

from __future__ import annotations

from binascii import Error as Base64Error
from binascii import a2b_base64
from collections.abc import Iterator
from pathlib import Path

from skid_monitor.can.decoder import EXT_FLAG
from skid_monitor.can.logs.base import IdCount, Progress, TextLogReader, open_text
from skid_monitor.can.logs.formats import CsvReader
from skid_monitor.core.samples import Sample

_CHUNK = 1 << 20  # characters of whole lines read at a time


class FastCsvReader(TextLogReader, suffix=".csv"):
    """python-can's CSV (timestamp, id, flags, dlc, base64 data) as its CSVReader reads it."""

    reference = CsvReader

    def samples(self) -> Iterator[Sample]:
        acc, ids_seen, decode = self.decoder.acc, self._ids, self.decoder.decode
        first = True
        for lines in _line_chunks(self.path, self.progress):
            if first:
                lines = lines[1:]  # the header line
                first = False
            for line in lines:
                f = line.split(",")
                if len(f) != 7:
                    if line.strip():
                        acc.reject(None, "unreadable")
                    continue
                if f[4] == "1":
                    acc.read += 1
                    acc.error_frames += 1
                    continue
                ent = ids_seen.get((f[1], f[2], f[3])) or self._entry(f[1], f[2], f[3])
                plan = ent.plan
                if plan is None:
                    ent.count += 1
                    continue
                try:
                    t = float(f[0])
                    data = a2b_base64(f[6])
                except (ValueError, Base64Error):
                    acc.reject(plan.key, "unreadable")
                    continue
                out = decode(plan, t, data)
                if out:
                    yield from out
        self.fold()

    def _entry(self, ids: str, extended: str, remote: str) -> IdCount:
        """The entry of a line's id (hex), extended and remote fields, cached; an id that is no number
        is 'bad': python-can's reader stops there, this one counts it and goes on."""
        try:
            can_id = int(ids, 16)
        except ValueError:
            ent = IdCount(None, "bad")
        else:
            key = (can_id | EXT_FLAG) if extended == "1" else can_id
            ent = (IdCount(None, "remote", key) if remote == "1"
                   else IdCount(self.decoder.plans.get(key), "data", key))
        self._ids[ids, extended, remote] = ent
        return ent


def _line_chunks(path: Path, progress: Progress | None) -> Iterator[list[str]]:
    """The file's lines in chunks of about 1 MB, reporting bytes read to ``progress``."""
    raw, f = open_text(path)
    last = 0
    with f:
        while True:
            lines = f.readlines(_CHUNK)
            if not lines:
                return
            if progress is not None:
                pos = raw.tell()
                progress(pos - last)
                last = pos
            yield lines
