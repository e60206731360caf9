"""Write the monitor's outputs as a rosbag2 (mcap): the node's output topics and /diagnostics.

What the node publishes, recorded at the cycle's time on the input clock: every cycle
``skid_risk`` (std_msgs/Bool) and each Float64 output whose value exists (a ``nan`` is not sent,
as in the node); /diagnostics (DiagnosticArray, ros_io's status and key values) at the first cycle,
whenever level, status or the stale inputs change, and otherwise once per second of input time
(the node: 1 Hz and at once on a change).

All messages are packed directly as little-endian CDR (the bytes rosbags' serializer gives,
checked by the tests). rosbags' Writer opens the bag, registers the connections and closes it
(summary, metadata.yaml); the per-message records go straight into its pending mcap chunk with
one ``struct.pack`` each, exactly as ``McapWriter.write`` lays them out (the tests compare the
files with those written through ``Writer.write``). If the rosbags internals are not the expected
ones, every message goes through ``Writer.write``.
"""

from __future__ import annotations

import math
import shutil
import struct
from pathlib import Path
from typing import Any

from skid_monitor.core.result import CycleResult
from skid_monitor.errors import OutputError
from skid_monitor.ros import messages as ros_io

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: CDR, little endian
BOOL_CDR = (CDR_LE + b"\x00", CDR_LE + b"\x01")
DIAG_PERIOD = 1.0  # s of input time between /diagnostics without a change
DIAG_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
_pack_double = struct.Struct("<d").pack
_pack_u32 = struct.Struct("<I").pack
_MCAP_CHUNK_LIMIT = 2**20  # McapWriter closes the pending chunk once it is larger
# mcap Message record: opcode, record length, channel id, sequence, log time, publish time, data
_MSG_HEAD = struct.Struct("<BQHIQQ")
_MSG_F64 = struct.Struct("<BQHIQQ4sd")  # ... with Float64 CDR as the data
_MSG_HEAD_LEN = 2 + 4 + 8 + 8
_typestore: Any = None


def float64_cdr(x: float) -> bytes:
    """std_msgs/Float64 serialized (CDR, little endian)."""
    return CDR_LE + _pack_double(x)


def _cdr_string(buf: bytearray, s: str) -> None:
    """Append a CDR string (4-aligned uint32 length incl. the NUL, bytes, NUL); ``buf`` starts at
    the encapsulation header, which is 4 bytes, so alignment from the buffer start is the same."""
    data = s.encode()
    buf += b"\x00" * (-len(buf) % 4)
    buf += _pack_u32(len(data) + 1)
    buf += data
    buf += b"\x00"


def diagnostic_array_cdr(r: CycleResult, t_ns: int) -> bytes:
    """The DiagnosticArray of :func:`diagnostic_array`, serialized (CDR, little endian)."""
    buf = bytearray(CDR_LE)
    buf += struct.pack("<iI", t_ns // 1_000_000_000, t_ns % 1_000_000_000)
    _cdr_string(buf, "")  # header.frame_id
    buf += b"\x00" * (-len(buf) % 4)
    buf += _pack_u32(1)  # one status
    buf.append(int(r.level))
    _cdr_string(buf, ros_io.DIAGNOSTIC_NAME)
    _cdr_string(buf, ros_io.diagnostic_message(r))
    _cdr_string(buf, ros_io.HARDWARE_ID)
    values = ros_io.diagnostic_values(r)
    buf += b"\x00" * (-len(buf) % 4)
    buf += _pack_u32(len(values))
    for k, v in values:
        _cdr_string(buf, k)
        _cdr_string(buf, v)
    return bytes(buf)


def diagnostic_array(types: dict[str, Any], r: CycleResult, t_ns: int) -> Any:
    """The DiagnosticArray the node publishes for cycle ``r`` (rosbags message classes)."""
    Time = types["builtin_interfaces/msg/Time"]
    Header = types["std_msgs/msg/Header"]
    Status = types["diagnostic_msgs/msg/DiagnosticStatus"]
    KeyValue = types["diagnostic_msgs/msg/KeyValue"]
    status = Status(level=int(r.level), name=ros_io.DIAGNOSTIC_NAME, message=ros_io.diagnostic_message(r),
                    hardware_id=ros_io.HARDWARE_ID,
                    values=[KeyValue(key=k, value=v) for k, v in ros_io.diagnostic_values(r)])
    stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
    return types[DIAG_TYPE](header=Header(stamp=stamp, frame_id=""), status=[status])


def typestore() -> Any:
    """rosbags' Kilted typestore, made once per process (a new one regenerates its code)."""
    global _typestore
    if _typestore is None:
        from rosbags.typesys import Stores, get_typestore

        _typestore = get_typestore(Stores.ROS2_KILTED)
    return _typestore


class OutputBag:
    """An mcap rosbag2 being written; :meth:`close` (or the context manager) finalises it.

    ``namespace`` is prefixed to the relative output topic names ('' → '/skid_risk', ...).
    An existing output bag at ``path`` (a directory with metadata.yaml) is replaced.
    ``fast`` False: every message through rosbags (``serialize_cdr`` for /diagnostics and
    ``Writer.write``) — the reference the tests compare the fast path with.
    """

    def __init__(self, path: str | Path, namespace: str = "", *, fast: bool = True) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            if self.path.is_dir() and (self.path / "metadata.yaml").exists():
                shutil.rmtree(self.path)
            else:
                raise OutputError(f"{self.path} exists and is not a bag written by a previous replay")
        self.typestore = typestore()
        self._writer: Any = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        ns = namespace.strip("/")
        prefix = f"/{ns}/" if ns else "/"
        self._outputs = [(name, self._writer.add_connection(prefix + name, typ, typestore=self.typestore), typ)
                         for name, typ in ros_io.OUTPUT_TOPICS.items()]
        self._diag = self._writer.add_connection(ros_io.DIAGNOSTICS_TOPIC, DIAG_TYPE, typestore=self.typestore)
        self._risk = next(conn for name, conn, _ in self._outputs if name == "skid_risk")
        self._floats = [(name, conn) for name, conn, _ in self._outputs if name != "skid_risk"]
        self._float_ids = [(name, conn.id) for name, conn in self._floats]
        self._diag_key: tuple[object, ...] | None = None
        self._diag_t = -math.inf
        self.messages = 0
        self.fast = fast and self._storage_is_known()
        self._last_ns: int | None = None

    def _storage_is_known(self) -> bool:
        """Whether the writer's storage is the rosbags McapWriter this module packs records for."""
        try:
            from rosbags.rosbag2.storage_mcap import McapWriter
        except ImportError:
            return False
        st = getattr(self._writer, "storage", None)
        chunk = getattr(st, "chunk", None)
        return (type(st) is McapWriter and self._writer.compression_mode.name == "NONE"
                and all(hasattr(chunk, a) for a in ("bio", "msgs", "message_start_time", "message_end_time"))
                and all(hasattr(st, a) for a in ("message_start_time", "message_end_time", "channel_stats",
                                                 "close_chunk"))
                and all(hasattr(self._writer, a) for a in ("counts", "min_timestamp", "max_timestamp")))

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, r: CycleResult) -> None:
        """Record cycle ``r`` at its time ``r.t`` (s)."""
        t_ns = round(r.t * 1e9)
        key = (r.level, r.status, r.stale)
        diag = key != self._diag_key or r.t - self._diag_t >= DIAG_PERIOD or r.t < self._diag_t
        if diag:
            self._diag_key, self._diag_t = key, r.t
        if self.fast:
            self._write_fast(r, t_ns, diag)
            return
        w = self._writer.write
        w(self._risk, t_ns, BOOL_CDR[bool(r.skid_risk)])
        n = 1
        for name, conn in self._floats:
            x = getattr(r, name)
            if not math.isnan(x):
                w(conn, t_ns, float64_cdr(x))
                n += 1
        if diag:
            w(self._diag, t_ns, self.typestore.serialize_cdr(diagnostic_array(self.typestore.types, r, t_ns),
                                                             DIAG_TYPE))
            n += 1
        self.messages += n

    def _write_fast(self, r: CycleResult, t_ns: int, diag: bool) -> None:
        """What ``Writer.write`` does for each message of the cycle (all at ``t_ns``), in bulk."""
        wr = self._writer
        st = wr.storage
        counts = wr.counts
        stats = st.channel_stats
        if t_ns != self._last_ns:  # the bag's time bounds change only with the time
            self._last_ns = t_ns
            wr.min_timestamp = min(t_ns, wr.min_timestamp)
            wr.max_timestamp = max(t_ns, wr.max_timestamp)
            st.message_start_time = min(t_ns, st.message_start_time)
            st.message_end_time = max(t_ns, st.message_end_time)
        # (channel id, mcap Message record) in the order Writer.write would get them
        risk = self._risk.id
        recs = [(risk, _MSG_HEAD.pack(5, _MSG_HEAD_LEN + 5, risk, 0, t_ns, t_ns) + BOOL_CDR[bool(r.skid_risk)])]
        for name, cid in self._float_ids:
            x = getattr(r, name)
            if x == x:  # not nan
                recs.append((cid, _MSG_F64.pack(5, _MSG_HEAD_LEN + 12, cid, 0, t_ns, t_ns, CDR_LE, x)))
        if diag:
            data = diagnostic_array_cdr(r, t_ns)
            cid = self._diag.id
            recs.append((cid, _MSG_HEAD.pack(5, _MSG_HEAD_LEN + len(data), cid, 0, t_ns, t_ns) + data))
        chunk = st.chunk
        bio = chunk.bio
        pos = bio.tell()
        block = b"".join([rec for _, rec in recs])
        if pos + len(block) <= _MCAP_CHUNK_LIMIT:  # the usual case: all in the pending chunk
            if t_ns < chunk.message_start_time:
                chunk.message_start_time = t_ns
            if t_ns > chunk.message_end_time:
                chunk.message_end_time = t_ns
            msgs = chunk.msgs
            for cid, rec in recs:
                msgs[cid].append((t_ns, pos))
                pos += len(rec)
                counts[cid] += 1
                stats[cid] += 1
            bio.write(block)
        else:  # the chunk fills up within this cycle: message by message, as McapWriter.write
            for cid, rec in recs:
                chunk = st.chunk
                chunk.message_start_time = min(t_ns, chunk.message_start_time)
                chunk.message_end_time = max(t_ns, chunk.message_end_time)
                chunk.msgs[cid].append((t_ns, chunk.bio.tell()))
                chunk.bio.write(rec)
                counts[cid] += 1
                stats[cid] += 1
                if chunk.bio.tell() > _MCAP_CHUNK_LIMIT:
                    st.close_chunk()
        self.messages += len(recs)

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
