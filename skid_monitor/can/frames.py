"""ROS 2 ``can_msgs/msg/Frame`` (ros2_socketcan's raw CAN on ``/from_can_bus``) → the decoder's input.

One function, :func:`frame_to_message`, turns a duck-typed Frame (rosbags or rclpy message alike:
fields ``id``, ``is_extended``, ``is_rtr``, ``is_error``, ``dlc``, ``data``) into the frame the
:class:`~skid_monitor.can.decoder.Decoder` takes (:class:`CanFrame`, python-can ``Message``'s
attribute names), so a Frame bag, a Frame topic and a CAN log go through ``Decoder.message`` and
its accounting alike: an error frame is one ``error_frames``, a remote (RTR) frame one
``remote_frames``, counted and never decoded. The payload is ``data[:dlc]`` (a DLC of 9 to 15
means 8 bytes, ISO 11898-1).

Time: :func:`frame_time` is the header stamp, or the given receive time when the stamp is zero (the
node's rule for every input; in a bag the receive time is the record time). A stamp in s is
:func:`ns_seconds`: the exact nanoseconds rounded once to a float (``sec + nanosec * 1e-9`` rounds
twice and can be one float step, ~2e-7 s at epoch times, away), so that a log written as a Frame bag
(:func:`write_frame_bag`) gives back the log's float times bit for bit.

The type itself is registered from its definition (:data:`FRAME_MSG`) with rosbags, so no
``can_msgs`` package is needed offline (:func:`register_frame_type`, :func:`frame_typestore`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_TOPIC",
    "FRAME_MSG",
    "FRAME_TYPE",
    "CanFrame",
    "frame_time",
    "frame_to_message",
    "frame_typestore",
    "ns_seconds",
    "register_frame_type",
    "seconds_ns",
    "write_frame_bag",
]

FRAME_TYPE = "can_msgs/msg/Frame"
DEFAULT_TOPIC = "/from_can_bus"  # ros2_socketcan's socket_can_receiver publishes the bus here
# The ROS 2 definition, ros-industrial ros_canopen (ros2 branch) can_msgs/msg/Frame.msg, the type
# ros2_socketcan publishes: header, id, is_rtr, is_extended, is_error, dlc, data (8 bytes, fixed).
FRAME_MSG = """\
std_msgs/Header header
uint32 id
bool is_rtr
bool is_extended
bool is_error
uint8 dlc
uint8[8] data
"""


class CanFrame:
    """One CAN frame with python-can ``Message``'s attribute names (what ``Decoder.message`` reads)."""

    __slots__ = ("arbitration_id", "data", "dlc", "is_error_frame", "is_extended_id", "is_remote_frame",
                 "timestamp")

    def __init__(self, timestamp: float, arbitration_id: int, is_extended_id: bool, is_remote_frame: bool,
                 is_error_frame: bool, data: bytes) -> None:
        self.timestamp = timestamp  # s
        self.arbitration_id = arbitration_id
        self.is_extended_id = is_extended_id
        self.is_remote_frame = is_remote_frame
        self.is_error_frame = is_error_frame
        self.data = data
        self.dlc = len(data)

    def __repr__(self) -> str:
        flags = "".join(c for c, on in (("x", self.is_extended_id), ("R", self.is_remote_frame),
                                        ("E", self.is_error_frame)) if on)
        return f"CanFrame({self.timestamp:.6f}, 0x{self.arbitration_id:X}{flags}, {self.data.hex()})"


def ns_seconds(ns: int) -> float:
    """Integer nanoseconds → s, correctly rounded (Python's int / int is)."""
    return ns / 1_000_000_000


def seconds_ns(t: float) -> int:
    """s → the integer nanoseconds nearest to the float ``t`` (its exact value, not ``t * 1e9``, which
    at epoch times is ~256 ns coarse); ``ns_seconds(seconds_ns(t)) == t`` for any epoch-time ``t``."""
    sec = math.floor(t)
    return sec * 1_000_000_000 + round((t - sec) * 1e9)  # t - sec is exact


def frame_time(frame: Any, receive_t: float) -> float:
    """The frame's time in s: its header stamp, or ``receive_t`` (s) when the stamp is zero."""
    stamp = frame.header.stamp
    sec, nsec = int(stamp.sec), int(stamp.nanosec)
    if sec == 0 and nsec == 0:
        return receive_t
    return ns_seconds(sec * 1_000_000_000 + nsec)


def frame_to_message(frame: Any, t: float) -> CanFrame:
    """A ``can_msgs/msg/Frame`` (duck-typed) at time ``t`` (s, see :func:`frame_time`) as the decoder's
    input: pass it to ``Decoder.message``. The id is taken as it is (an id wider than its frame format
    matches no mapped message and is counted as ignored)."""
    data = frame.data  # uint8[8]: a numpy array (rosbags, rclpy), bytes or a list of ints
    raw = bytes(data) if getattr(data, "itemsize", 1) == 1 else bytes(int(x) for x in data)
    return CanFrame(t, int(frame.id), bool(frame.is_extended), bool(frame.is_rtr), bool(frame.is_error),
                    raw[: int(frame.dlc)])


def register_frame_type(typestore: Any) -> Any:
    """Register ``can_msgs/msg/Frame`` in a rosbags ``typestore`` (no-op when it is there); returns it."""
    if FRAME_TYPE not in typestore.fielddefs:
        from rosbags.typesys import get_types_from_msg

        typestore.register(get_types_from_msg(FRAME_MSG, FRAME_TYPE))
    return typestore


def frame_typestore() -> Any:
    """A rosbags typestore of ROS 2 Kilted's types with ``can_msgs/msg/Frame`` registered."""
    from rosbags.typesys import Stores, get_typestore

    return register_frame_type(get_typestore(Stores.ROS2_KILTED))


def write_frame_bag(path: str | Path, messages: Iterable[Any], storage: str = "mcap", *,
                    topic: str = DEFAULT_TOPIC, stamped: bool = True) -> Path:
    """Write python-can Messages as a bag of ``can_msgs/msg/Frame`` on ``topic``, as ros2_socketcan records
    a bus: ``storage`` mcap or sqlite3 (a rosbag2 directory at ``path``) or ros1 (a ``.bag`` file);
    record time = header stamp = the message's timestamp (ns); ``stamped`` False leaves the header
    stamps zero. For tests, benchmarks and demos."""
    import numpy as np
    from rosbags.typesys import Stores, get_typestore

    if storage not in ("mcap", "sqlite3", "ros1"):
        raise ValueError(f"storage must be 'mcap', 'sqlite3' or 'ros1', got {storage!r}")
    ros1 = storage == "ros1"
    ts = register_frame_type(get_typestore(Stores.ROS1_NOETIC)) if ros1 else frame_typestore()
    T = ts.types
    Frame, Header, Time = T[FRAME_TYPE], T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    path = Path(path)

    def records(add: Any) -> Iterator[tuple[Any, int, bytes]]:
        conn = add(topic, FRAME_TYPE, typestore=ts)
        for seq, m in enumerate(messages):
            ns = seconds_ns(m.timestamp)
            sec, nsec = (ns // 1_000_000_000, ns % 1_000_000_000) if stamped else (0, 0)
            stamp = Time(sec=sec, nanosec=nsec)
            frame_id = str(m.channel or "can0")
            header = Header(seq=seq, stamp=stamp, frame_id=frame_id) if ros1 else Header(stamp=stamp, frame_id=frame_id)
            data = np.zeros(8, dtype=np.uint8)
            payload = bytes(m.data)[:8]
            data[: len(payload)] = np.frombuffer(payload, dtype=np.uint8)
            frame = Frame(header=header, id=int(m.arbitration_id), is_rtr=bool(m.is_remote_frame),
                          is_extended=bool(m.is_extended_id), is_error=bool(m.is_error_frame), dlc=int(m.dlc),
                          data=data)
            yield conn, ns, serialize(frame, FRAME_TYPE)

    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        with Writer1(path) as w1:
            for conn, ns, raw in records(w1.add_connection):
                w1.write(conn, ns, raw)
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        for conn, ns, raw in records(w.add_connection):
            w.write(conn, ns, raw)
    return path
