"""Vector ``.asc`` line by line: unmapped ids skipped with one dict lookup per frame.

The header (time base, start time) and CAN FD lines go through python-can's ASCReader on the same
file, so stamps and FD frames are python-can's; a classic frame line whose id or data cannot be
read is one ``rejected['unreadable']`` and reading goes on (python-can's reader stops there). The
tests hold it to python-can's ASCReader (:attr:`FastAscReader.reference`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from io import TextIOWrapper
from typing import Any

from skid_monitor.can.decoder import EXT_FLAG
from skid_monitor.can.logs.base import IdCount, TextLogReader, open_text
from skid_monitor.can.logs.formats import AscReader
from skid_monitor.core.samples import Sample

_DIRECTIONS = frozenset(("Rx", "Tx", "rx", "tx", "RX", "TX"))


class FastAscReader(TextLogReader, suffix=".asc"):
    """Vector ASC as python-can's ASCReader reads it (relative stamps plus the header's start time)."""

    reference = AscReader

    def samples(self) -> Iterator[Sample]:
        import can
        from can.util import dlc2len

        _raw, f = open_text(self.path)
        with f:
            # python-can's header parser and CAN FD line parser on the same file object: identical results
            helper = can.ASCReader(f)
            helper._extract_header()
            yield from self._lines(f, helper, helper._converted_base, helper.start_time, dlc2len)
        if self.progress is not None:
            self.progress(self.path.stat().st_size)
        self.fold()

    def _lines(self, f: TextIOWrapper, helper: Any, base: int, start: float,
               dlc2len: Callable[[int], int]) -> Iterator[Sample]:
        """The samples of the frame lines left in ``f``; ``base``: 16 or 10, ``start``: s added to each stamp."""
        dec = self.decoder
        acc, ids_seen, remote, decoded = dec.acc, self._ids, self._remote, self.decoded
        for line in f:
            parts = line.split(None, 4)
            if len(parts) < 3 or not parts[0][:1].isdigit():
                continue  # Begin/End Triggerblock, comments (relative stamps: start_time stays 0)
            ch = parts[1]
            if ch == "CANFD":
                try:
                    msg = helper._process_fd_can_frame(line.strip().split(None, 2)[2],
                                                       {"timestamp": float(parts[0]) + start, "is_fd": True})
                except (ValueError, IndexError):
                    acc.reject(None, "unreadable")
                    continue
                out = dec.message(msg)
                if out:
                    yield from out
                continue
            if not ch.isdigit():
                continue  # statistics, J1939 TP and other events
            ids = parts[2]
            if ids[:10].lower() == "errorframe":
                acc.read += 1
                acc.error_frames += 1
                continue
            if len(parts) < 5 or parts[3] not in _DIRECTIONS:
                continue  # not a frame line (python-can's ASC_MESSAGE_REGEX)
            ent = ids_seen.get(ids) or self._entry(ids, base)
            rest = parts[4]  # 'd <dlc> <bytes> ...' of a data frame, 'r ...' of a remote frame
            if rest[:1] in ("r", "R") and ent.kind == "data":
                remote[ent.key] += 1
            elif ent.plan is None:
                ent.count += 1
            else:
                yield from decoded(ent.plan, _frame(parts[0], rest, start, base, dlc2len))

    def _entry(self, ids: str, base: int) -> IdCount:
        """The entry of the id text ``ids`` (digits in ``base``, ``x`` after an extended id), cached. An
        id that is no number is 'bad': python-can's reader stops there, this one counts it and goes on."""
        ext = ids[-1:] in ("x", "X")
        try:
            key = (int(ids[:-1], base) | EXT_FLAG) if ext else int(ids, base)
        except ValueError:
            ent = IdCount(None, "bad")
        else:
            ent = IdCount(self.decoder.plans.get(key), "data", key)
        self._ids[ids] = ent
        return ent

def _frame(stamp: str, rest: str, start: float, base: int,
           dlc2len: Callable[[int], int]) -> tuple[float, bytes] | None:
    """Stamp (s, ``start`` added) and payload of a classic frame line, from its stamp text and its text
    after the direction (``d <dlc> <bytes>``); None when they cannot be read."""
    try:
        t = float(stamp) + start
        fields = rest.split(None, 2)
        n = min(8, dlc2len(int(fields[1], base)))
        tokens = fields[2].split()[:n] if len(fields) > 2 else []
        data = bytes.fromhex("".join(tokens)) if base == 16 else bytes(int(b, 10) for b in tokens)
    except (ValueError, IndexError):
        return None
    return t, data
