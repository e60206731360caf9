"""candump ``.log`` in bulk: the lines of unmapped ids are found and counted with numpy.

A 60 s log at 2 500 frames/s of other traffic is mostly lines of ids the signal map does not use.
Per chunk of about 1 MB of whole lines, :func:`_plain_lines` finds the lines of the plain form and
their id texts; those of unmapped ids are counted per id text at once, and only the other lines
(mapped ids, and anything not plain) go through :meth:`CandumpReader.line`, in file order. The
tests hold it to reading line by line and to python-can's CanutilsLogReader (:attr:`reference`).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from skid_monitor.can.decoder import EXT_FLAG
from skid_monitor.can.logs.base import IdCount, Progress, TextLogReader, open_text
from skid_monitor.can.logs.formats import CanutilsReader
from skid_monitor.core.samples import Sample

_CAN_ERR_FLAG = 0x20000000
_CAN_ERR_BUSERROR = 0x00000080
_CHUNK = 1 << 20  # characters read at a time
_MASKS = np.array([(1 << 8 * n) - 1 for n in range(9)], dtype=np.uint64)
_PAD = b"\0" * 8


class CandumpReader(TextLogReader, suffix=".log"):
    """candump ``-l`` / ``-L`` lines ``(timestamp) channel id#data`` (python-can's CanutilsLogWriter too)."""

    reference = CanutilsReader

    def samples(self) -> Iterator[Sample]:
        line = self.line
        for text in _text_chunks(self.path, self.progress):
            for one in self._lines_to_read(text):
                out = line(one)
                if out:
                    yield from out
        self.fold()

    def line(self, line: str) -> list[Sample] | None:
        """One candump line, counted (in the accounting or in its id text's count): its samples or None."""
        acc = self.decoder.acc
        parts = line.split()
        if len(parts) < 3:
            if parts:
                acc.reject(None, "unreadable")
            return None
        frame = parts[2]
        h = frame.find("#")
        if h <= 0:
            acc.reject(None, "unreadable")
            return None
        ent = self._id_text(frame[:h])
        plan = ent.plan
        if plan is None:
            kind = ent.kind
            if kind == "data":
                if "R" in frame or "r" in frame:
                    self._remote[ent.key] += 1
                else:
                    ent.count += 1
            elif kind == "error":
                ent.count += 1
            else:
                acc.reject(None, "unreadable")
            return None
        data_s = frame[h + 1:]
        if data_s[:1] in ("R", "r"):
            self._remote[plan.key] += 1
            return None
        if data_s[:1] == "#":  # CAN FD: '##<flags><data>'
            data_s = data_s[2:]
        try:
            t = float(parts[0][1:-1])
            data = bytes.fromhex(data_s)
        except ValueError:
            acc.reject(plan.key, "unreadable")
            return None
        return self.decoder.decode(plan, t, data)

    def _id_text(self, ids: str) -> IdCount:
        ent = self._ids.get(ids)
        if ent is None:
            ent = self._ids[ids] = self._classify(ids)
        return ent

    def _classify(self, ids: str) -> IdCount:
        try:
            can_id = int(ids, 16)
        except ValueError:
            return IdCount(None, "bad")
        if can_id & _CAN_ERR_FLAG and can_id & _CAN_ERR_BUSERROR:
            return IdCount(None, "error")
        key = (can_id & 0x1FFFFFFF) | (EXT_FLAG if len(ids) > 3 else 0)
        return IdCount(self.decoder.plans.get(key), "data", key)

    def _lines_to_read(self, text: str) -> list[str]:
        """The lines of ``text`` (whole lines, each ending in a newline) that need :meth:`line`, in
        file order; the plain lines of unmapped ids (or of id texts that are not hex) are counted here."""
        b = _ascii(text)
        start, end, plain, ids_at, ids_len = _plain_lines(b)
        acc = self.decoder.acc
        codes = _pack8(b, ids_at[plain], ids_len[plain])
        values, counts = np.unique(codes, return_counts=True)
        mapped = []
        for value, n in zip(values.tolist(), counts.tolist(), strict=True):
            ent = self._id_text(value.to_bytes(8, "little").rstrip(b"\0").decode("ascii"))
            if ent.plan is not None:
                mapped.append(value)
            elif ent.kind == "bad":  # as acc.reject(None, "unreadable"), n times
                acc.read += n
                acc.rejected["unreadable"] += n
            else:  # unmapped data frames (no 'R' in the frame) and error frames
                ent.count += n
        slow = ~plain
        if mapped:
            slow[np.flatnonzero(plain)[np.isin(codes, mapped)]] = True
        rows = np.flatnonzero(slow)
        return [text[i:j] for i, j in zip(start[rows].tolist(), end[rows].tolist(), strict=True)]


def _ascii(text: str) -> bytes:
    """``text`` as bytes of the same length; a replaced (non-ASCII) byte becomes NUL, a control character."""
    return (text if text.isascii() else text.replace("\ufffd", "\0")).encode("ascii")


def _plain_lines(b: bytes) -> tuple[np.ndarray, ...]:
    """Per line of ``b`` (whole lines, each ending in a newline): start and end offsets, whether it is
    plain, and where its id text starts and how long it is (meaningful for plain lines only).

    A line is plain when, looking only at its special characters (whitespace, control characters,
    ``! " # R r``), it starts ``<tok> <tok> <id>#`` with one space between non-empty tokens, the id
    has 1 to 8 characters and the frame's next special character after the ``#`` (or after one more
    ``#``, CAN FD) is a space or the line end. Then ``line.split()[2]`` is that frame, its text
    before the first ``#`` is the id, and it holds no ``R``/``r``: :meth:`CandumpReader.line` would
    only add one to the id's count (or reject the line as unreadable, for an id that is not hex),
    which is what ``_lines_to_read`` does in bulk. Anything else is not plain and is read line by line.
    """
    n = len(b)
    v = np.frombuffer(b, np.uint8)
    pos = np.flatnonzero((v <= 35) | ((v | 32) == 114))  # offsets of the special characters
    sym = v[pos]
    eol = np.flatnonzero(sym == 10)  # index in pos of each line's newline
    first = np.zeros(len(eol), np.intp)  # index in pos of each line's first special character
    first[1:] = eol[:-1] + 1
    end = pos[eol]
    start = np.zeros(len(eol), np.intp)
    start[1:] = end[:-1] + 1
    pos = np.concatenate((pos, np.full(4, n)))  # so that first + 4 is an index for every line
    sym = np.concatenate((sym, np.full(4, 10, np.uint8)))
    sp1, sp2, hash_at = pos[first], pos[first + 1], pos[first + 2]
    after, after2 = sym[first + 3], sym[first + 4]
    ids_len = hash_at - sp2 - 1
    frame_end = (after == 32) | (after == 10) | ((after == 35) & ((after2 == 32) | (after2 == 10)))
    plain = ((sym[first] == 32) & (sym[first + 1] == 32) & (sym[first + 2] == 35) & frame_end
             & (sp1 > start) & (sp2 > sp1 + 1) & (ids_len >= 1) & (ids_len <= 8))
    return start, end, plain, sp2 + 1, ids_len


def _pack8(b: bytes, at: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The texts ``b[at:at + length]`` (1 to 8 bytes, none NUL) as little-endian uint64 values."""
    windows = np.lib.stride_tricks.sliding_window_view(np.frombuffer(b + _PAD, np.uint8), 8)
    packed: np.ndarray = windows[at].view("<u8")[:, 0] & _MASKS[length]
    return packed


def _text_chunks(path: Path, progress: Progress | None) -> Iterator[str]:
    """The file's text in chunks of about 1 MB of whole lines, each ending in a newline (one is added
    to a truncated last line), reporting bytes read to ``progress``. Newlines as text mode reads them
    (CR LF and CR become LF); bytes that are not ASCII become U+FFFD."""
    raw, f = open_text(path)
    last = 0
    rest: list[str] = []
    with f:
        while True:
            block = f.read(_CHUNK)
            if progress is not None:
                pos = raw.tell()
                progress(pos - last)
                last = pos
            if not block:
                if rest:
                    yield "".join(rest) + "\n"
                return
            cut = block.rfind("\n") + 1
            if cut == 0:  # no line end in this block (a very long line)
                rest.append(block)
                continue
            rest.append(block[:cut])
            yield "".join(rest)
            rest = [block[cut:]] if cut < len(block) else []
