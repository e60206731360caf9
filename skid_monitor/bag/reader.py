"""Read a bag's input topics as monitor samples (rosbag2 sqlite3/mcap and ROS 1, via rosbags).

An indexed mcap file (alone or as a bag folder's one file) whose chunks do not interleave in time
is read chunk by chunk here (:func:`mcap_messages`: rosbags opens it, finds and decompresses the
chunks; the records are cut from each chunk with ``struct``), the same messages in the same order
as rosbags' ``messages()``, which reads every other bag.

The conversions are those of the node (``skid_monitor.io.messages``). A sample's time is the message's
header stamp, or the bag's record time when the stamp is zero or the message has no header: the
node uses the receive time there, and a bag's record time is the recorder's receive time.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import struct
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skid_monitor.core.params import Value
from skid_monitor.core.samples import Sample
from skid_monitor.errors import InputFileError, NoInputTopicsError, UserError
from skid_monitor.io import messages as ros_io
from skid_monitor.io.text_files import load_yaml

REQUIRED_INPUTS: tuple[str, ...] = ("wheel_speeds", "imu", "steering_angle")
"""Inputs without which the monitor cannot judge (road_friction is optional)."""

Converter = Callable[[Any, float], "Sample | list[Sample] | str"]


def normalize_topic(name: str) -> str:
    """'/a/b' for 'a/b', '/a/b/' or '/a/b'."""
    return "/" + name.strip().strip("/")


def parse_topic_args(pairs: Sequence[str] | None, map_file: str | None) -> dict[str, str]:
    """Input name → bag topic from ``--topic-map MAP.yaml`` and ``--topic NAME=/bag/topic`` (wins)."""
    out: dict[str, str] = {}
    if map_file:
        doc = load_yaml(map_file, "topic map")
        if isinstance(doc, Mapping) and isinstance(doc.get("topics"), Mapping):
            doc = doc["topics"]
        if not isinstance(doc, Mapping) or not all(isinstance(v, str) for v in doc.values()):
            raise InputFileError(f"topic map {map_file}: expected a mapping 'input_name: /bag/topic'")
        out.update({str(k).strip("/"): v for k, v in doc.items()})
    for pair in pairs or ():
        name, sep, topic = pair.partition("=")
        if not sep or not name.strip() or not topic.strip():
            raise UserError(f"--topic {pair!r}: expected NAME=/bag/topic, e.g. wheel_speeds=/car/wheel_speeds")
        out[name.strip().strip("/")] = topic
    unknown = sorted(set(out) - set(ros_io.INPUT_TOPICS))
    if unknown:
        raise UserError(f"unknown input name(s) in topic mapping: {', '.join(unknown)} "
                        f"(inputs: {', '.join(ros_io.INPUT_TOPICS)})")
    return {k: normalize_topic(v) for k, v in out.items()}


@dataclass(slots=True)
class Resolved:
    """One input topic found in the bag."""

    name: str  # input name (INTERFACE.md), e.g. 'wheel_speeds'
    topic: str  # topic name in the bag
    msgtype: str
    connections: list[Any]
    count: int  # messages in the bag's index


@dataclass(slots=True)
class _Conn:
    """Hot-path state of one bag connection."""

    topic: str
    convert: Converter
    fast: Callable[[bytes], Any] | None = None  # direct CDR decoder (io.cdr), else rosbags
    read: int = 0
    converted: int = 0
    backwards: int = 0
    record_time: int = 0
    fallback: int = 0  # messages the direct decoder did not take (rosbags decoded them)
    last_t: float = -math.inf
    rejected: dict[str, int] = field(default_factory=dict)


def _match(name: str, topics: Sequence[str]) -> list[str]:
    """Bag topics that are the input ``name``: '/name' or any '/<ns>/name'."""
    exact = [t for t in topics if t.strip("/") == name]
    if exact:
        return exact
    return [t for t in topics if t.endswith("/" + name)]


class BagInput:
    """An open bag whose input topics are resolved; iterate :meth:`samples` once.

    Use as a context manager. Problems that do not stop the replay (missing topics, wrong types,
    a truncated file, stamps going backwards) are collected in :attr:`problems` and the counts.
    """

    def __init__(self, path: str | Path, params: Mapping[str, Value],
                 topic_map: Mapping[str, str] | None = None, fast: bool = True) -> None:
        self.path = Path(path)
        self.fast = fast  # decode the input types directly (io.cdr) where the bag is ROS 2 CDR
        self.params = params
        self.topic_map = {k: normalize_topic(v) for k, v in (topic_map or {}).items()}
        self.reader: Any = None
        self.resolved: dict[str, Resolved] = {}
        self.problems: list[str] = []
        self.truncated: str | None = None
        self.start_ns = 0
        self.end_ns = 0
        self._conns: dict[int, _Conn] = {}

    # -- opening -----------------------------------------------------------------------------
    def __enter__(self) -> BagInput:
        if self.reader is None:  # opened already: by ``fleet.sources.open_source``
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        from rosbags.highlevel import AnyReader

        from skid_monitor.bag.msgtypes import input_typestore

        if not self.path.exists():
            raise InputFileError(f"bag not found: {self.path}")
        paths = [self.path]
        if self.path.is_dir() and not (self.path / "metadata.yaml").exists():
            ros1 = sorted(self.path.glob("*.bag"))
            if not ros1:
                raise InputFileError(f"{self.path}: neither a rosbag2 directory (no metadata.yaml) nor ROS 1 bags")
            paths = ros1
        try:
            # Kilted's types and the shipped ones (Autoware's reports) for a bag without definitions
            reader = AnyReader(paths, default_typestore=input_typestore())
            reader.open()
        except Exception as exc:  # rosbags' readers raise many kinds (their own, struct, zstd, yaml) on broken files
            reader = self._salvage(exc)
        self.reader = reader
        try:
            self._resolve()
        except BaseException:
            self.close()
            raise

    def _salvage(self, exc: Exception) -> Any:
        """A truncated mcap (no summary at its end): scan what is there, or raise the one-line error."""
        from skid_monitor.bag.salvage import SalvageReader

        why = _one_line(exc)
        files = [self.path] if self.path.is_file() else sorted(self.path.glob("*.mcap"))
        if files and all(f.suffix == ".mcap" for f in files):
            try:
                reader = SalvageReader(files)
            except Exception:  # a file the scan cannot even start on: the error of rosbags stands
                reader = None
            if reader is not None and reader.topics and reader.start_time:
                self.truncated = reader.reason or why
                return reader
            why += " (the file is truncated: no readable messages)"
        elif "malformed" in why or "damaged" in why:
            why += " (truncated or corrupt file)"
        raise InputFileError(f"cannot open bag {self.path}: {why}") from None

    def close(self) -> None:
        if self.reader is not None:
            reader, self.reader = self.reader, None
            with contextlib.suppress(Exception):  # closing a broken file must not hide the report
                reader.close()

    def _resolve(self) -> None:
        reader = self.reader
        topics = reader.topics
        total = sum(info.msgcount for info in topics.values())
        if not topics or total == 0:
            raise InputFileError(f"bag {self.path} contains no messages")
        self.start_ns, self.end_ns = reader.start_time, reader.end_time
        names = sorted(topics)
        for name in ros_io.INPUT_TOPICS:
            if name in self.topic_map:
                topic = self.topic_map[name]
                if topic not in topics:
                    self.problems.append(f"{name}: mapped topic {topic} is not in the bag")
                    continue
            else:
                found = _match(name, names)
                if not found:
                    if name in REQUIRED_INPUTS:
                        self.problems.append(f"{name}: no topic '{name}' in the bag (missing)")
                    continue
                if len(found) > 1:
                    raise UserError(f"several bag topics match input '{name}': {', '.join(found)}; "
                                    f"choose one with --topic {name}={found[0]}")
                topic = found[0]
            info = topics[topic]
            msgtype = info.msgtype or "(mixed types)"
            if msgtype not in ros_io.accepted_types(name):
                want = " or ".join(ros_io.accepted_types(name))
                self.problems.append(f"{name}: topic {topic} has type {msgtype}, expected {want}; "
                                     f"skipped {info.msgcount} message(s)")
                continue
            self.resolved[name] = Resolved(name, topic, msgtype, list(info.connections), info.msgcount)
        if "vehicle_speed" in self.resolved and "wheel_speeds" not in self.resolved:
            self.problems.append("wheel_speeds: none read; V comes from vehicle_speed alone and the drive "
                                 "slip S_x is unknown (taken as 0), status speed_only")
        if not self.resolved:
            have = ", ".join(f"{t} ({topics[t].msgtype})" for t in names[:8])
            more = f" and {len(names) - 8} more" if len(names) > 8 else ""
            can = sorted(t for t in names if topics[t].msgtype == "can_msgs/msg/Frame")  # raw CAN (ros2_socketcan)
            hint = (f"; {', '.join(can)} is raw CAN: decode it with --profile NAME or --dbc FILE --signals MAP"
                    if can else "")
            raise NoInputTopicsError(f"bag {self.path} has none of the input topics "
                                     f"({', '.join(ros_io.INPUT_TOPICS)} with their types); it has {have}{more}; "
                                     f"map them with --topic NAME=/bag/topic{hint}",
                                     {t: topics[t].msgtype or "(mixed types)" for t in names})
        from skid_monitor.io.cdr import DECODERS

        self._conns = {}
        for res in self.resolved.values():
            convert = ros_io.input_converter(res.name, res.msgtype, self.params)
            for conn in res.connections:
                fast = DECODERS.get(res.msgtype) if self.fast and reader.is2 else None
                self._conns[id(conn)] = _Conn(res.topic, convert, fast)

    # -- reading -----------------------------------------------------------------------------
    @property
    def total_messages(self) -> int:
        """Messages on the resolved input topics (the bag index's count)."""
        return sum(r.count for r in self.resolved.values())

    def raw_messages(self) -> Iterator[tuple[Resolved, Any, int, bytes]]:
        """(input, connection, record time ns, raw data) in record order; stops at a truncation."""
        by_conn = {id(c): r for r in self.resolved.values() for c in r.connections}
        for conn, t_ns, raw in self._records():
            yield by_conn[id(conn)], conn, t_ns, raw

    def _records(self) -> Iterator[tuple[Any, int, bytes]]:
        """(connection, record time ns, raw data) of the input topics; stops at a truncation."""
        conns = [c for r in self.resolved.values() for c in r.connections]
        it = (mcap_messages(conns) if self.fast else None) or self.reader.messages(connections=conns)
        while True:
            try:
                yield next(it)
            except StopIteration:
                return
            except Exception as exc:  # a truncated or corrupt file: keep what was read
                self.truncated = _one_line(exc)
                return

    def samples(self) -> Iterator[Sample]:
        """The bag's input messages as samples, in record order (the order the node receives them)."""
        reader = self.reader
        deserialize = reader.typestore.deserialize_cdr if reader.is2 else reader.typestore.deserialize_ros1
        conns = self._conns
        for conn, t_ns, raw in self._records():
            c = conns[id(conn)]
            c.read += 1
            msg: Any = None
            declined = False
            decode = c.fast
            if decode is not None and len(raw) > 1 and raw[1] == 1:  # little-endian CDR
                try:
                    msg = decode(raw)
                except (struct.error, ValueError, IndexError):  # what the direct decoders raise on odd bytes
                    declined = True  # rosbags judges it
            if msg is None:
                try:
                    msg = deserialize(raw, conn.msgtype)
                except Exception:  # rosbags' deserializer on bytes that do not parse: many kinds
                    c.rejected["not_deserializable"] = c.rejected.get("not_deserializable", 0) + 1
                    continue
                c.fallback += declined
            t = ros_io.message_stamp(msg)  # the node's rule (ros_io): header.stamp, or a stamp field
            if t is None:  # no stamp or a zero one: the record time, as the node's receive time
                t = t_ns // 1_000_000_000 + (t_ns % 1_000_000_000) * 1e-9
                c.record_time += hasattr(msg, "header") or hasattr(msg, "stamp")
            if t < c.last_t:
                c.backwards += 1
            c.last_t = t
            out = c.convert(msg, t)
            if isinstance(out, str):
                c.rejected[out] = c.rejected.get(out, 0) + 1
            elif isinstance(out, list):
                c.converted += 1
                yield from out
            else:
                c.converted += 1
                yield out

    # -- io.drive.Source ----------------------------------------------------------------------
    kind = "bag"  # a bag of input topics (io.drive.Source)

    @property
    def start_time(self) -> float:
        """s, the bag's start (record time of its first message)."""
        return self.start_ns * 1e-9

    @property
    def end_time(self) -> float:
        """s, the record time of the bag's last message."""
        return self.end_ns * 1e-9

    def accounting(self) -> dict[str, int]:
        """The input counts flat, ``<topic>.<count>`` (e.g. ``/imu.read``), for the fleet's drives table."""
        return {f"{topic}.{k}": int(v) for topic, c in sorted(self.counts().as_dict().items()) for k, v in c.items()}

    # -- report ------------------------------------------------------------------------------
    def counts(self) -> ros_io.InputCounts:
        """Per bag topic: read, converted, rejected_<reason>, stamp_from_record_time, stamp_backwards,
        decoded_by_rosbags (the direct CDR decoder declined: unusual encoding)."""
        counts = ros_io.InputCounts()
        for c in self._conns.values():
            counts.add(c.topic, "read", c.read)
            counts.add(c.topic, "converted", c.converted)
            for reason, n in c.rejected.items():
                counts.add(c.topic, f"rejected_{reason}", n)
            if c.record_time:
                counts.add(c.topic, "stamp_from_record_time", c.record_time)
            if c.backwards:
                counts.add(c.topic, "stamp_backwards", c.backwards)
            if c.fallback:
                counts.add(c.topic, "decoded_by_rosbags", c.fallback)
        return counts

    def report_lines(self) -> list[str]:
        """Input accounting, one line per topic, then the problems."""
        lines = []
        for topic, c in sorted(self.counts().as_dict().items()):
            name = next((r.name for r in self.resolved.values() if r.topic == topic), topic)
            extra = ", ".join(f"{k} {v}" for k, v in sorted(c.items()) if k not in ("read", "converted"))
            lines.append(f"  {topic} ({name}): read {c.get('read', 0)}, converted {c.get('converted', 0)}"
                         + (f", {extra}" if extra else ""))
        for p in self.problems:
            lines.append(f"  problem: {p}")
        if self.truncated:
            lines.append(f"  problem: the bag ends early (truncated or corrupt), read stopped: {self.truncated}")
        return lines


_MCAP_RECORD = struct.Struct("<BQ")  # opcode, record length
_MCAP_MESSAGE = struct.Struct("<HIQ")  # Message record: channel id, sequence, log time


def mcap_messages(connections: Sequence[Any]) -> Iterator[tuple[Any, int, bytes]] | None:
    """What rosbags' ``messages(connections=...)`` yields for one indexed mcap file whose chunks do
    not overlap in time — (connection, log time ns, data) in log-time order — read faster: each
    chunk decompressed by rosbags, its Message records cut from the buffer with ``struct``. None
    (read with rosbags) for anything else: several files, an unindexed file, overlapping chunks,
    a storage that is not rosbags' ``McapReader`` as this code knows it."""
    try:
        from rosbags.rosbag2.reader import DirectoryReader
        from rosbags.rosbag2.storage_mcap import ChunkInfo, McapReader, decompress
    except ImportError:
        return None
    owners = {id(o): o for o in (getattr(c, "owner", None) for c in connections)}
    if len(owners) != 1 or None in owners.values():  # (a salvaged file's connections have none)
        return None
    (st,) = owners.values()
    if type(st) is DirectoryReader:  # a bag folder of one mcap file: its connections by the file's ids
        storages: list[Any] = list(getattr(st, "storages", ()))
        if len(storages) != 1 or getattr(getattr(st, "metadata", None), "compression_mode", "message") != "":
            return None
        (st,) = storages
        by_id: dict[int, Any] = {}
        for x in getattr(st, "connections", ()):  # as DirectoryReader.messages matches them
            conn = next((y for y in connections if y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                         and (not x.digest or not y.digest or y.digest == x.digest)), None)
            if conn is not None:
                by_id[x.id] = conn
    else:
        by_id = {c.id: c for c in connections}
    chunks = getattr(st, "chunks", None)
    if type(st) is not McapReader or not chunks or getattr(st, "bio", None) is None \
            or not all(type(x) is ChunkInfo for x in chunks):
        return None
    chunks = [x for x in chunks if any(x.channel_count.get(cid, 0) for cid in by_id)]
    if any(a.chunk_start_offset >= b.chunk_start_offset or b.message_start_time < a.message_end_time
           for a, b in itertools.pairwise(chunks)):
        return None  # chunks that interleave in time: rosbags merges them
    return _mcap_chunks(st.bio, chunks, by_id, decompress)


def _mcap_chunks(bio: Any, chunks: Sequence[Any], by_id: Mapping[int, Any],
                 decompress: Callable[[bytes, str, int, int], bytes]) -> Iterator[tuple[Any, int, bytes]]:
    """The messages of ``chunks`` (rosbags' ``ChunkInfo``) on the channels of ``by_id``, as
    rosbags' ``msgsrc`` reads each chunk (its CRC checked by ``decompress``), in log-time order."""
    record, message = _MCAP_RECORD.unpack_from, _MCAP_MESSAGE.unpack_from
    for chunk in chunks:
        bio.seek(chunk.chunk_start_offset + 9 + 24)
        (crc,) = struct.unpack("<I", bio.read(4))
        bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
        data = bio.read(chunk.compressed_size)
        if len(data) != chunk.compressed_size:
            raise InputFileError("chunk cut short (truncated mcap file)")
        buf = decompress(data, chunk.compression, chunk.uncompressed_size, crc)
        out = []
        pos, end = 0, len(buf)
        while pos < end:
            op, size = record(buf, pos)
            body = pos + 9
            if op == 5:
                cid, _, t = message(buf, body)
                conn = by_id.get(cid)
                if conn is not None:
                    out.append((conn, t, buf[body + 22:body + size]))
            pos = body + size
        if pos != end:
            raise InputFileError("chunk record past the chunk's end (corrupt mcap file)")
        out.sort(key=_log_time)  # stable, as rosbags' sorted()
        yield from out


def _log_time(m: tuple[Any, int, bytes]) -> int:
    return m[1]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
