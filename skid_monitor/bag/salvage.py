"""Read what is left of a truncated mcap file (recorder killed, disk full, copy cut short).

rosbags needs an mcap's summary at the end of the file; without it nothing can be read. This scans
the records from the start instead (Schema, Channel, Message, and Chunks with their zstd/lz4
content) and stops at the first record that is cut off or corrupt. It offers the small part of the
AnyReader interface that the replay uses, with rosbags' Kilted typestore for the messages.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02
_u16, _u32, _u64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class TruncatedError(Exception):
    """The data ends inside a record."""


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _u32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise TruncatedError("string runs past the end")
    return bytes(buf[pos + 4:end]).decode("utf-8"), end


@dataclass(slots=True)
class SalvagedConnection:
    id: int
    topic: str
    msgtype: str


@dataclass(slots=True)
class SalvagedTopic:
    msgtype: str
    msgcount: int = 0
    connections: list[SalvagedConnection] = field(default_factory=list)


def _zstd() -> Any:
    try:
        from compression import zstd  # type: ignore[import-not-found]
    except ImportError:
        from backports import zstd  # type: ignore[import-not-found,no-redef]
    return zstd


def _decompress(data: bytes, compression: str, partial: bool = False) -> bytes:
    """A chunk's records; ``partial``: as much as a cut-off compressed stream gives."""
    if compression == "":
        return data
    if compression == "zstd":
        zstd = _zstd()
        return zstd.ZstdDecompressor().decompress(data) if partial else zstd.decompress(data)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        if partial:
            return lz4.frame.LZ4FrameDecompressor().decompress(data)
        return lz4.frame.decompress(data)
    raise TruncatedError(f"unknown chunk compression {compression!r}")


class SalvageReader:
    """Sequential scan of one or more mcap files; ``reason`` says where and why the scan stopped."""

    is2 = True

    def __init__(self, paths: Sequence[Path]) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.typestore = get_typestore(Stores.ROS2_KILTED)
        self.reason = ""
        self._schemas: dict[int, str] = {}
        self._channels: dict[int, SalvagedConnection] = {}
        self._messages: list[tuple[int, int, bytes]] = []  # (log_time, channel id, data)
        for path in paths:
            self._scan(path)
            if self.reason:
                break
        self._messages.sort(key=lambda m: m[0])
        self.topics: dict[str, SalvagedTopic] = {}
        for conn in self._channels.values():
            info = self.topics.setdefault(conn.topic, SalvagedTopic(conn.msgtype))
            info.connections.append(conn)
        for _, cid, _ in self._messages:
            self.topics[self._channels[cid].topic].msgcount += 1

    @property
    def start_time(self) -> int:
        return self._messages[0][0] if self._messages else 0

    @property
    def end_time(self) -> int:
        return self._messages[-1][0] + 1 if self._messages else 0

    def close(self) -> None:
        self._messages = []

    def messages(self, connections: Sequence[Any] = ()) -> Iterator[tuple[SalvagedConnection, int, bytes]]:
        wanted = {c.id for c in connections} if connections else None
        channels = self._channels
        for t, cid, data in self._messages:
            if wanted is None or cid in wanted:
                yield channels[cid], t, data

    # -- scanning -----------------------------------------------------------------------------
    def _scan(self, path: Path) -> None:
        data = path.read_bytes()
        if not data.startswith(MAGIC):
            self.reason = f"{path.name}: not an mcap file"
            return
        try:
            self._records(memoryview(data), len(MAGIC), top=True)
        except TruncatedError as exc:
            done = len(self._messages)
            self.reason = f"{path.name} is cut off after {done} message(s) ({exc})"
        except (struct.error, UnicodeDecodeError, ValueError, OSError) as exc:
            self.reason = f"{path.name} is corrupt after {len(self._messages)} message(s) ({exc})"

    def _records(self, buf: memoryview, pos: int, top: bool) -> None:
        end = len(buf)
        while pos < end:
            if pos + 9 > end:
                raise TruncatedError("record header cut off")
            op = buf[pos]
            (length,) = _u64.unpack_from(buf, pos + 1)
            body_start, body_end = pos + 9, pos + 9 + length
            if body_end > end:
                if op == OP_CHUNK and top:  # keep the complete records of a cut-off chunk
                    self._partial_chunk(buf[body_start:end])
                raise TruncatedError("record cut off")
            body = buf[body_start:body_end]
            if op == OP_FOOTER and top:
                return  # a complete file after all
            if op == OP_SCHEMA:
                (sid,) = _u16.unpack_from(body, 0)
                name, _ = _string(body, 2)
                self._schemas[sid] = name
            elif op == OP_CHANNEL:
                cid, sid = _u16.unpack_from(body, 0)[0], _u16.unpack_from(body, 2)[0]
                topic, _ = _string(body, 4)
                self._channels[cid] = SalvagedConnection(cid, topic, self._schemas.get(sid, ""))
            elif op == OP_MESSAGE:
                (cid,) = _u16.unpack_from(body, 0)
                (log_time,) = _u64.unpack_from(body, 6)
                if cid in self._channels:
                    self._messages.append((log_time, cid, bytes(body[22:])))
            elif op == OP_CHUNK and top:
                compression, p = _string(body, 28)
                (n,) = _u64.unpack_from(body, p)
                raw = bytes(body[p + 8:p + 8 + n])
                self._records(memoryview(_decompress(raw, compression)), 0, top=False)
            pos = body_end

    def _partial_chunk(self, body: memoryview) -> None:
        """The complete records at the start of a chunk whose end is missing."""
        try:
            compression, p = _string(body, 28)
            data = _decompress(bytes(body[p + 8:]), compression, partial=True)
            self._records(memoryview(data), 0, top=False)
        except Exception:  # the cut-off end (any decompressor's error): the records before it are in,
            pass  # the caller reports the truncation
