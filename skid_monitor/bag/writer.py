"""Write the monitor's outputs as a rosbag2 (mcap): the node's output topics and /diagnostics.

What the node publishes, recorded at the cycle's time on the input clock: every cycle
``skid_risk`` (std_msgs/Bool) and each Float64 output whose value exists (a ``nan`` is not sent,
as in the node); /diagnostics (DiagnosticArray, ros_io's status and key values) at the first cycle,
whenever level, status or the stale inputs change, and otherwise once per second of input time
(the node: 1 Hz and at once on a change). Bool and Float64 are packed directly as little-endian
CDR (the bytes rosbags' serializer gives, checked by the tests); the DiagnosticArray goes through
rosbags' Kilted typestore.
"""

from __future__ import annotations

import math
import shutil
import struct
from pathlib import Path
from typing import Any

from .. import ros_io
from ..errors import UserError
from ..result import CycleResult

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: CDR, little endian
BOOL_CDR = (CDR_LE + b"\x00", CDR_LE + b"\x01")
DIAG_PERIOD = 1.0  # s of input time between /diagnostics without a change
_pack_double = struct.Struct("<d").pack


def float64_cdr(x: float) -> bytes:
    """std_msgs/Float64 serialized (CDR, little endian)."""
    return CDR_LE + _pack_double(x)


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
    return types["diagnostic_msgs/msg/DiagnosticArray"](header=Header(stamp=stamp, frame_id=""), status=[status])


class OutputBag:
    """An mcap rosbag2 being written; :meth:`close` (or the context manager) finalises it.

    ``namespace`` is prefixed to the relative output topic names ('' → '/skid_risk', ...).
    An existing output bag at ``path`` (a directory with metadata.yaml) is replaced.
    """

    def __init__(self, path: str | Path, namespace: str = "") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            if self.path.is_dir() and (self.path / "metadata.yaml").exists():
                shutil.rmtree(self.path)
            else:
                raise UserError(f"{self.path} exists and is not a bag written by a previous replay")
        self.typestore = get_typestore(Stores.ROS2_KILTED)
        self._types = self.typestore.types
        self._ser = self.typestore.serialize_cdr
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        ns = namespace.strip("/")
        prefix = f"/{ns}/" if ns else "/"
        self._outputs = [(name, self._writer.add_connection(prefix + name, typ, typestore=self.typestore), typ)
                         for name, typ in ros_io.OUTPUT_TOPICS.items()]
        self._diag = self._writer.add_connection(ros_io.DIAGNOSTICS_TOPIC, "diagnostic_msgs/msg/DiagnosticArray",
                                                 typestore=self.typestore)
        self._risk = next(conn for name, conn, _ in self._outputs if name == "skid_risk")
        self._floats = [(name, conn) for name, conn, _ in self._outputs if name != "skid_risk"]
        self._diag_key: tuple | None = None
        self._diag_t = -math.inf
        self.messages = 0

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, r: CycleResult) -> None:
        """Record cycle ``r`` at its time ``r.t`` (s)."""
        t_ns = round(r.t * 1e9)
        w = self._writer.write
        w(self._risk, t_ns, BOOL_CDR[bool(r.skid_risk)])
        n = 1
        for name, conn in self._floats:
            x = getattr(r, name)
            if not math.isnan(x):
                w(conn, t_ns, CDR_LE + _pack_double(x))
                n += 1
        key = (r.level, r.status, r.stale)
        if key != self._diag_key or r.t - self._diag_t >= DIAG_PERIOD or r.t < self._diag_t:
            self._diag_key, self._diag_t = key, r.t
            msg = diagnostic_array(self._types, r, t_ns)
            w(self._diag, t_ns, self._ser(msg, "diagnostic_msgs/msg/DiagnosticArray"))
            n += 1
        self.messages += n

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
