"""Write the monitor's outputs as a rosbag2 (mcap): the node's output topics and /diagnostics.

What the node publishes, recorded at the cycle's time on the input clock (``skid_monitor.io.outputs``
decides each message, for the node and this bag alike): ``skid_risk`` (std_msgs/Bool) every valid
cycle; each Float64 output every cycle, NaN while blind, not sent when its value does not exist in a
valid cycle; ``skid_state`` (DiagnosticArray) and ``velocity_estimate`` (TwistStamped) every
cycle, stamped with the cycle's time; /diagnostics (DiagnosticArray, ros_io's status and key
values) when the node would publish it (``io.diagnostics.DiagnosticsSchedule`` on the input clock):
at the first cycle, once per ``diag_period`` (``diagnostics.period``, 1 s) and at once on a change of
level, never sooner than 0.1 s after the last one.

All messages are packed directly as little-endian CDR (the bytes rosbags' serializer gives,
checked by the tests). rosbags' Writer opens the bag, registers the connections and closes it
(summary, metadata.yaml); the per-message records go straight into its pending mcap chunk, exactly
as ``McapWriter.write`` lays them out, and a full chunk is closed as ``McapWriter.close_chunk``
writes it (the tests compare the files with those written through ``Writer.write``).
:meth:`OutputBag.write_batch` takes many cycles at once (the drive pipeline hands over its batches
of cycles): each fixed-size record (Bool, Float64, TwistStamped) is one ``struct.pack`` of record
head and message, ``skid_state`` one join (``io.outputs.StateEncoder``), and the batch's records
go into the chunk as one write with their message index and counts added per channel. If the
rosbags internals are not the expected ones, every message goes through ``Writer.write``.
"""

from __future__ import annotations

import shutil
import struct
from bisect import bisect_right
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from io import BytesIO
from itertools import accumulate
from pathlib import Path
from typing import Any

from skid_monitor.core.result import CycleResult, Level
from skid_monitor.errors import OutputError
from skid_monitor.io import messages as ros_io
from skid_monitor.io import outputs
from skid_monitor.io.batches import number_texts
from skid_monitor.io.diagnostics import DiagnosticsSchedule
from skid_monitor.io.outputs import BOOL_CDR, CDR_LE, float64_cdr

__all__ = ["BOOL_CDR", "CDR_LE", "OutputBag", "diagnostic_array", "diagnostic_array_cdr", "float64_cdr",
           "typestore"]

DIAG_PERIOD = 1.0  # s of input time between /diagnostics without a level change (diagnostics.period's default)
DIAG_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
_MCAP_CHUNK_LIMIT = 2**20  # McapWriter closes the pending chunk once it is larger
# mcap Message record: opcode, record length, channel id, sequence, log time, publish time, data
_MSG_HEAD = struct.Struct("<BQHIQQ")
_MSG_HEAD_LEN = 2 + 4 + 8 + 8
# whole records of the fixed-size messages: head + CDR (Bool, Float64)
_BOOL_REC = struct.Struct("<BQHIQQ5s")
_F64_REC = struct.Struct("<BQHIQQ4sd")
# a cycle's fixed-size records in one pack: valid (skid_risk and the five Float64), blind (the five, NaN)
_VALID_RECS = struct.Struct("<BQHIQQ5s" + "BQHIQQ4sd" * 5)
_BLIND_RECS = struct.Struct("<" + "BQHIQQ4sd" * 5)
_VALID_LENS = (_BOOL_REC.size,) + (_F64_REC.size,) * 5
_BLIND_LENS = (_F64_REC.size,) * 5
_NAN = float("nan")
_WARN = int(Level.WARN)
_typestore: Any = None


def diagnostic_array_cdr(r: CycleResult, t_ns: int, name: str = ros_io.DIAGNOSTIC_NAME,
                         hardware_id: str = ros_io.HARDWARE_ID) -> bytes:
    """The DiagnosticArray of :func:`diagnostic_array`, serialized (CDR, little endian)."""
    return outputs.diagnostic_array_cdr(t_ns, [(int(r.level), name, ros_io.diagnostic_message(r), hardware_id,
                                                ros_io.diagnostic_values(r))])


def diagnostic_array(types: dict[str, Any], r: CycleResult, t_ns: int, name: str = ros_io.DIAGNOSTIC_NAME,
                     hardware_id: str = ros_io.HARDWARE_ID) -> Any:
    """The DiagnosticArray the node publishes for cycle ``r`` (rosbags message classes)."""
    Time = types["builtin_interfaces/msg/Time"]
    Header = types["std_msgs/msg/Header"]
    Status = types["diagnostic_msgs/msg/DiagnosticStatus"]
    KeyValue = types["diagnostic_msgs/msg/KeyValue"]
    status = Status(level=int(r.level), name=name, message=ros_io.diagnostic_message(r),
                    hardware_id=hardware_id,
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

    ``namespace`` is prefixed to the relative output topic names ('' → '/skid_risk', ...) and names
    the node in the status names ('/skid_monitor: skid risk'); ``hardware_id`` and ``frame_id`` are
    the node's ``diagnostics.hardware_id`` and ``outputs.frame_id``, ``diag_period`` and ``use_fqn``
    its ``diagnostics.period`` and ``diagnostics.use_fqn`` (:meth:`from_params`). An existing output bag at
    ``path`` (a directory with metadata.yaml) is replaced. ``fast`` False: every message through
    rosbags (``serialize_cdr`` for /diagnostics and ``Writer.write``) — the reference the tests
    compare the fast path with.
    """

    def __init__(self, path: str | Path, namespace: str = "", *, fast: bool = True,
                 hardware_id: str = ros_io.HARDWARE_ID, frame_id: str = "base_link",
                 diag_period: float = DIAG_PERIOD, use_fqn: bool = True) -> None:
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
        fqn = outputs.node_fqn(ns)
        self.diag_name = outputs.status_name(fqn, outputs.RISK_TASK, use_fqn)
        self.state_name = outputs.status_name(fqn, outputs.STATE_TASK, use_fqn)
        self.hardware_id, self.frame_id = hardware_id, frame_id
        add = self._writer.add_connection
        self._outputs = [(name, add(prefix + name, typ, typestore=self.typestore), typ)
                         for name, typ in ros_io.OUTPUT_TOPICS.items()]
        self._diag_conn = add(ros_io.DIAGNOSTICS_TOPIC, DIAG_TYPE, typestore=self.typestore)
        # topic (relative) → connection, for io.outputs.cycle_messages
        self._conns = {name: conn for name, conn, _ in self._outputs}
        self._conns.update({name: add(prefix + name, typ, typestore=self.typestore)
                            for name, typ in outputs.STAMPED_TOPICS.items()})
        self._diag = self._diag_conn
        self.schedule = DiagnosticsSchedule(diag_period)
        self.messages = 0
        self.fast = fast and self._storage_is_known()
        self._last_ns: int | None = None
        self._state = outputs.StateEncoder(self.state_name, self.hardware_id)
        # velocity_estimate's record: head, CDR header (stamp, frame_id, padding), 6 doubles
        probe = outputs.twist_stamped_cdr(0, frame_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        frame = probe[12:-48]
        self._twist_rec = struct.Struct(f"<BQHIQQ4siI{len(frame)}s6d")
        self._twist_frame = frame
        self._cid_risk = self._conns["skid_risk"].id
        self._cid_floats = [self._conns[name].id for name in outputs.FLOAT_OUTPUTS]
        self._cid_state = self._conns["skid_state"].id
        self._cid_twist = self._conns["velocity_estimate"].id

    def _cycle_records(self, r: CycleResult, t_ns: int, diag: bool) -> list[tuple[Any, bytes]]:
        """(connection, CDR) of every message of cycle ``r``, in the order the node publishes them."""
        conns = self._conns
        out = [(conns[topic], data) for topic, data in outputs.cycle_messages(
            r, t_ns, self.state_name, ros_io.diagnostic_message(r), self.hardware_id, self.frame_id)]
        if diag:
            if self.fast:
                data = diagnostic_array_cdr(r, t_ns, self.diag_name, self.hardware_id)
            else:
                data = bytes(self.typestore.serialize_cdr(
                    diagnostic_array(self.typestore.types, r, t_ns, self.diag_name, self.hardware_id), DIAG_TYPE))
            out.append((self._diag, data))
        return out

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
                                                 "close_chunk", "bio", "chunks", "compression", "compressor"))
                and all(hasattr(self._writer, a) for a in ("counts", "min_timestamp", "max_timestamp")))

    @classmethod
    def from_params(cls, path: str | Path, params: Mapping[str, Any], namespace: str = "", *,
                    fast: bool = True) -> OutputBag:
        """An output bag named and timed as the node with these (validated) parameters would publish."""
        return cls(path, namespace, fast=fast, hardware_id=str(params["diagnostics.hardware_id"]),
                   frame_id=str(params["outputs.frame_id"]), diag_period=float(params["diagnostics.period"]),
                   use_fqn=bool(params["diagnostics.use_fqn"]))

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, r: CycleResult) -> None:
        """Record cycle ``r`` at its time ``r.t`` (s)."""
        t_ns = round(r.t * 1e9)
        diag = self.schedule.step(r.t, int(r.level))
        recs = self._cycle_records(r, t_ns, diag)
        if self.fast:
            self._write_fast(recs, t_ns)
        else:
            w = self._writer.write
            for conn, data in recs:
                w(conn, t_ns, data)
        self.messages += len(recs)

    def write_batch(self, results: Sequence[CycleResult]) -> None:
        """Record the cycles ``results`` in order, each at its time: the files :meth:`write` of each
        would give (one call per batch of the drive pipeline)."""
        if not self.fast:
            for r in results:
                self.write(r)
            return
        # per record: its channel, time and length; the bytes per cycle in one or a few blocks
        blocks: list[bytes] = []
        cids: list[int] = []
        times: list[int] = []
        lens: list[int] = []
        add, add_cid, add_t, add_len = blocks.append, cids.append, times.append, lens.append
        step = self.schedule.step
        message = ros_io.diagnostic_message
        state = self._state.cdr_texts
        f64, twist, head = _F64_REC.pack, self._twist_rec.pack, _MSG_HEAD.pack
        valid_pack, blind_pack = _VALID_RECS.pack, _BLIND_RECS.pack
        cid_risk, cid_state, cid_twist, cid_diag = self._cid_risk, self._cid_state, self._cid_twist, self._diag.id
        e_id, v_id, s_id, f_id, b_id = cid_floats = self._cid_floats
        valid_cids, blind_cids = (cid_risk, *cid_floats), tuple(cid_floats)
        frame = self._twist_frame
        twist_len = _MSG_HEAD_LEN + 12 + len(frame) + 48
        bool_cdr = BOOL_CDR
        nan = _NAN
        L, B, F = _MSG_HEAD_LEN, _MSG_HEAD_LEN + 5, _MSG_HEAD_LEN + 12
        for r, numbers in zip(results, number_texts(results), strict=True):
            t = round(r.t * 1e9)
            level = int(r.level)
            if r.valid and level <= _WARN:
                e, v, sx, d, b = (float(r.epsilon_z), float(r.v_xstab), float(r.slip_ratio),
                                  float(r.front_slip_angle), float(r.sideslip_angle))
                if e == e and v == v and sx == sx and d == d and b == b:  # all five Float64 outputs exist
                    add(valid_pack(5, B, cid_risk, 0, t, t, bool_cdr[bool(r.skid_risk)],
                                   5, F, e_id, 0, t, t, CDR_LE, e, 5, F, v_id, 0, t, t, CDR_LE, v,
                                   5, F, s_id, 0, t, t, CDR_LE, sx, 5, F, f_id, 0, t, t, CDR_LE, d,
                                   5, F, b_id, 0, t, t, CDR_LE, b))
                    cids += valid_cids
                    lens += _VALID_LENS
                    times += (t, t, t, t, t, t)
                else:
                    add(_BOOL_REC.pack(5, B, cid_risk, 0, t, t, bool_cdr[bool(r.skid_risk)]))
                    add_cid(cid_risk)
                    add_len(B + 1 + 8)
                    add_t(t)
                    for cid, x in zip(cid_floats, (e, v, sx, d, b), strict=True):
                        if x == x:
                            add(f64(5, F, cid, 0, t, t, CDR_LE, x))
                            add_cid(cid)
                            add_len(F + 1 + 8)
                            add_t(t)
                vx, vy, wz = float(r.v_x), float(r.extras.get("v_y", nan)), float(r.omega_z)
            else:  # blind: no skid_risk, every Float64 output NaN
                add(blind_pack(5, F, e_id, 0, t, t, CDR_LE, nan, 5, F, v_id, 0, t, t, CDR_LE, nan,
                               5, F, s_id, 0, t, t, CDR_LE, nan, 5, F, f_id, 0, t, t, CDR_LE, nan,
                               5, F, b_id, 0, t, t, CDR_LE, nan))
                cids += blind_cids
                lens += _BLIND_LENS
                times += (t, t, t, t, t)
                vx = vy = wz = nan
            data = state(r, t, message(r), numbers)
            sec, nsec = divmod(t, 1_000_000_000)
            add(head(5, L + len(data), cid_state, 0, t, t))
            add(data)
            add(twist(5, twist_len, cid_twist, 0, t, t, CDR_LE, sec, nsec, frame, vx, vy, 0.0, 0.0, 0.0, wz))
            cids += (cid_state, cid_twist)
            lens += (L + 9 + len(data), twist_len + 9)
            times += (t, t)
            if step(r.t, level):
                data = diagnostic_array_cdr(r, t, self.diag_name, self.hardware_id)
                add(head(5, L + len(data), cid_diag, 0, t, t))
                add(data)
                add_cid(cid_diag)
                add_len(L + 9 + len(data))
                add_t(t)
        self._append(b"".join(blocks), lens, cids, times)
        self.messages += len(lens)

    def _append(self, data: bytes, lens: list[int], cids: list[int], times: list[int]) -> None:
        """Records ``data`` (of lengths ``lens``, channels ``cids``, at ``times``, ns) into the
        pending chunk, as ``McapWriter.write`` of each would: the chunk closed after the record
        that takes it past its limit."""
        if not lens:
            return
        wr = self._writer
        st = wr.storage
        lo, hi = min(times), max(times)
        wr.min_timestamp = min(lo, wr.min_timestamp)
        wr.max_timestamp = max(hi, wr.max_timestamp)
        st.message_start_time = min(lo, st.message_start_time)
        st.message_end_time = max(hi, st.message_end_time)
        counts, stats = wr.counts, st.channel_stats
        for cid, k in Counter(cids).items():
            counts[cid] += k
            stats[cid] += k
        start, n, at = 0, len(lens), 0  # first record, records, its byte in data
        while start < n:
            chunk = st.chunk
            # starts[k]: the offset of record start + k in the chunk; the chunk closes after record m - 1
            pos = chunk.bio.tell()
            starts = list(accumulate(lens[start:] if start else lens, initial=pos))
            m = min(bisect_right(starts, _MCAP_CHUNK_LIMIT), n - start)
            end = start + m
            seg_c, seg_t = cids[start:end], times[start:end]
            chunk.message_start_time = min(min(seg_t), chunk.message_start_time)
            chunk.message_end_time = max(max(seg_t), chunk.message_end_time)
            msgs = chunk.msgs  # channel → [(time, offset)], channels in the order of their first record
            for cid, entry in zip(seg_c, zip(seg_t, starts[:m], strict=True), strict=True):
                msgs[cid].append(entry)
            size = starts[m] - pos
            chunk.bio.write(data[at:at + size] if at or size < len(data) else data)
            at += size
            if starts[m] > _MCAP_CHUNK_LIMIT:
                _close_chunk(st)
            start = end

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            if self.fast and writer.storage is not None and writer.storage.chunk.bio.tell():
                _close_chunk(writer.storage)  # what storage.close would do first, faster
            writer.close()

    def _write_fast(self, messages: list[tuple[Any, bytes]], t_ns: int) -> None:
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
        pack = _MSG_HEAD.pack
        recs = [(conn.id, pack(5, _MSG_HEAD_LEN + len(data), conn.id, 0, t_ns, t_ns) + data)
                for conn, data in messages]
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


def _close_chunk(st: Any) -> None:
    """``McapWriter.close_chunk`` of storage ``st``: the chunk record, its message indexes and its
    index entry, the same bytes, each message index packed in one call."""
    chunk = st.chunk
    data = chunk.bio.getvalue()
    compressed = st.compressor(data)
    comp = st.compression.encode()
    t0, t1 = chunk.message_start_time, chunk.message_end_time
    body = (struct.pack("<QQQII", t0, t1, len(data), 0, len(comp)) + comp
            + struct.pack("<Q", len(compressed)) + compressed)
    bio = st.bio
    chunk_start = bio.tell()
    bio.write(struct.pack("<BQ", 6, len(body)))
    bio.write(body)
    chunk_end = bio.tell()
    offsets = []
    for cid, msgs in chunk.msgs.items():
        offsets.append(struct.pack("<HQ", cid, bio.tell()))
        n = len(msgs)
        bio.write(struct.pack(f"<BQHI{2 * n}Q", 7, 6 + 16 * n, cid, 16 * n, *[x for m in msgs for x in m]))
    rec = BytesIO()
    rec.write(struct.pack("<QQQQI", t0, t1, chunk_start, chunk_end - chunk_start, len(offsets) * 10))
    rec.write(b"".join(offsets))
    rec.write(struct.pack("<QI", bio.tell() - chunk_end, len(comp)) + comp)
    rec.write(struct.pack("<QQ", len(compressed), len(data)))
    st.chunks.append(rec)
    st.chunk = type(chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
