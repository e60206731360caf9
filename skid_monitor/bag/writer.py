"""Write the monitor's outputs as a rosbag2 (mcap): the node's output topics and /diagnostics.

Each cycle becomes one message per output topic (std_msgs Bool/Float64) and one DiagnosticArray,
all recorded at the cycle's time on the input clock, serialized with rosbags' Kilted typestore.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from .. import ros_io
from ..errors import UserError
from ..result import CycleResult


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
        self._Float64 = self._types["std_msgs/msg/Float64"]
        self._Bool = self._types["std_msgs/msg/Bool"]
        self.messages = 0

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, r: CycleResult) -> None:
        """Record cycle ``r`` at its time ``r.t`` (s)."""
        t_ns = round(r.t * 1e9)
        w, ser, F = self._writer.write, self._ser, self._Float64
        for name, conn, typ in self._outputs:
            if name == "skid_risk":
                w(conn, t_ns, ser(self._Bool(data=bool(r.skid_risk)), typ))
            else:
                w(conn, t_ns, ser(F(data=float(getattr(r, name))), typ))
        w(self._diag, t_ns, ser(diagnostic_array(self._types, r, t_ns), "diagnostic_msgs/msg/DiagnosticArray"))
        self.messages += len(self._outputs) + 1

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
