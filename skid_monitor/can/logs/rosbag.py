"""A rosbag's raw CAN (``can_msgs/msg/Frame``, as ros2_socketcan records it) as one more CAN log format.

The bag (rosbag2 directory, ``.mcap`` or ``.db3`` file, ROS 1 ``.bag``) is opened with rosbags; the
Frame type is registered from its definition (:mod:`skid_monitor.can.frames`) where the bag carries
none. Every message of the Frame topic goes through :func:`~skid_monitor.can.frames.frame_to_message`
and ``Decoder.message``, the decoder and accounting of every log: error and remote frames are
counted, never decoded; a message that does not deserialize is one ``rejected['unreadable']`` and
reading goes on; a bag cut off inside is noted and what came before is used.

Time: the header stamp, or the bag's record time when the stamp is zero (counted in the notes), as
:func:`~skid_monitor.can.frames.frame_time` has it.
:class:`FrameBagReader` decodes little-endian CDR directly; :class:`RosbagsFrameReader`, its
reference, deserializes every message with rosbags (ROS 1 and big-endian bags always go that way).
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from skid_monitor.can.decoder import Decoder
from skid_monitor.can.frames import (
    DEFAULT_TOPIC,
    FRAME_TYPE,
    CanFrame,
    frame_time,
    frame_to_message,
    frame_typestore,
    ns_seconds,
)
from skid_monitor.can.logs.base import LogFileReader, Progress, first_line
from skid_monitor.core.samples import Sample
from skid_monitor.errors import InputFileError, UserError

BAG_SUFFIXES: tuple[str, ...] = (".mcap", ".db3", ".bag")
_HEAD = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, length of frame_id (with its NUL)
_BODY = struct.Struct("<I???B8s")  # id, is_rtr, is_extended, is_error, dlc, data
_PROGRESS_EVERY = 4096


def is_bag(path: str | Path) -> bool:
    """``path`` looks like a bag: a directory, or a file ending in .mcap, .db3 or .bag."""
    p = Path(path)
    return p.is_dir() or p.suffix.lower() in BAG_SUFFIXES


def _bag_paths(path: Path) -> list[Path]:
    if not path.exists():
        raise InputFileError(f"bag not found: {path}")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        ros1 = sorted(path.glob("*.bag"))
        if not ros1:
            raise InputFileError(f"{path}: neither a rosbag2 directory (no metadata.yaml) nor ROS 1 bags")
        return ros1
    return [path]


class FrameBagReader(LogFileReader):
    """The ``can_msgs/msg/Frame`` topic of a bag → samples. ``topic``: the Frame topic; None: ``/from_can_bus``
    if the bag has it, else its one Frame topic."""

    direct = True  # decode little-endian CDR here; False: every message through rosbags

    def __init__(self, path: Path, decoder: Decoder, progress: Progress | None = None,
                 topic: str | None = None) -> None:
        super().__init__(path, decoder, progress)
        self.topic = topic
        self.record_time = 0  # frames stamped with the record time (zero header stamp)

    @classmethod
    def check(cls, path: Path) -> None:
        _bag_paths(path)

    def _open(self) -> Any:
        from rosbags.highlevel import AnyReader

        paths = _bag_paths(self.path)
        try:
            reader = AnyReader(paths, default_typestore=frame_typestore())
            reader.open()
        except Exception as exc:  # rosbags' readers raise many kinds (their own, struct, zstd, yaml) on broken files
            raise InputFileError(f"cannot open bag {self.path}: {first_line(exc)}") from None
        return reader

    def _connections(self, reader: Any) -> tuple[str, list[Any]]:
        """The Frame topic's name and connections (UserError naming the choices when there is none or several)."""
        topics = reader.topics
        frames = sorted(t for t, info in topics.items() if info.msgtype == FRAME_TYPE)
        if self.topic is not None:
            want = "/" + self.topic.strip().strip("/")
            if want not in topics:
                have = ", ".join(frames) or "none"
                raise UserError(f"{self.path}: no topic {want} in the bag (its {FRAME_TYPE} topics: {have})")
            if topics[want].msgtype != FRAME_TYPE:
                raise UserError(f"{self.path}: topic {want} has type {topics[want].msgtype}, expected {FRAME_TYPE}")
            topic = want
        elif DEFAULT_TOPIC in frames or len(frames) == 1:
            topic = DEFAULT_TOPIC if DEFAULT_TOPIC in frames else frames[0]
        elif frames:
            raise UserError(f"{self.path}: several {FRAME_TYPE} topics ({', '.join(frames)}); "
                            f"choose one with --can-topic {frames[0]}")
        else:
            names = sorted(topics)
            have = ", ".join(f"{t} ({topics[t].msgtype})" for t in names[:8]) or "no topics"
            more = f" and {len(names) - 8} more" if len(names) > 8 else ""
            raise InputFileError(f"{self.path}: no {FRAME_TYPE} topic in the bag (it has {have}{more})")
        return topic, list(topics[topic].connections)

    def samples(self) -> Iterator[Sample]:
        dec, progress = self.decoder, self.progress
        acc = dec.acc
        message = dec.message
        reader = self._open()
        try:
            topic, conns = self._connections(reader)
            is2 = reader.is2
            deserialize = reader.typestore.deserialize_cdr if is2 else reader.typestore.deserialize_ros1
            direct = self.direct and is2
            it = reader.messages(connections=conns)
            n = 0
            while True:
                try:
                    conn, t_ns, raw = next(it)
                except StopIteration:
                    break
                except Exception as exc:  # a truncated or corrupt bag: what came before is used
                    acc.reject(None, "unreadable")
                    acc.notes.append(f"{self.path.name}: unreadable after frame {acc.read - 1}: {first_line(exc)}")
                    break
                n += 1
                if progress is not None and n % _PROGRESS_EVERY == 0:
                    progress(_PROGRESS_EVERY)
                record_t = ns_seconds(t_ns)
                got = _cdr_frame(raw, record_t) if direct else None
                if got is None:
                    try:
                        msg = deserialize(raw, conn.msgtype)
                    except Exception:  # rosbags' deserializer on bytes that do not parse: many kinds
                        acc.reject(None, "unreadable")
                        continue
                    stamp = msg.header.stamp
                    got = frame_to_message(msg, frame_time(msg, record_t)), stamp.sec == 0 and stamp.nanosec == 0
                frame, unstamped = got
                self.record_time += unstamped
                out = message(frame)
                if out:
                    yield from out
            if progress is not None:
                progress(n % _PROGRESS_EVERY)
            if self.record_time:
                acc.notes.append(f"{topic}: {self.record_time} frame(s) with a zero header stamp: "
                                 "stamped with the bag's record time")
        finally:
            with contextlib.suppress(Exception):  # closing a broken file must not hide the report
                reader.close()


class RosbagsFrameReader(FrameBagReader):
    """:class:`FrameBagReader` with every message deserialized by rosbags (the reference)."""

    direct = False


FrameBagReader.reference = RosbagsFrameReader


def _cdr_frame(raw: bytes | memoryview, record_t: float) -> tuple[CanFrame, bool] | None:
    """A little-endian CDR ``can_msgs/msg/Frame`` as :func:`frame_to_message` makes it, and whether its
    stamp was zero (``record_t`` used); None for bytes this does not take (another encoding, a size
    that does not fit): rosbags decides on those."""
    if len(raw) < 4 + 12 + 16 or raw[1] != 1:
        return None
    sec, nsec, n = _HEAD.unpack_from(raw, 4)
    pos = 4 + ((12 + n + 3) & ~3)
    if pos + 16 != len(raw) or n == 0:
        return None
    can_id, rtr, ext, err, dlc, data = _BODY.unpack_from(raw, pos)
    if sec == 0 and nsec == 0:
        return CanFrame(record_t, can_id, ext, rtr, err, data[:dlc]), True
    return CanFrame(ns_seconds(sec * 1_000_000_000 + nsec), can_id, ext, rtr, err, data[:dlc]), False
