"""Message types the input bags may hold that rosbags' Kilted typestore lacks, registered from their
``.msg`` definitions shipped in the package (``skid_monitor/data/msgs/<package>/msg/<Name>.msg``).

Today Autoware's vehicle interface reports, ``autoware_vehicle_msgs/msg/SteeringReport`` and
``VelocityReport`` (Apache-2.0, the licence notice beside them). A bag written with them (rosbag2
mcap stores the definition) or without their definitions (sqlite3 of older distros) reads the same:
the replay's typestore has them (:func:`input_typestore`), so no Autoware package is needed offline.
``can_msgs/msg/Frame`` has its own registration (``skid_monitor.can.frames``).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

__all__ = ["EXTRA_TYPES", "input_typestore", "msg_text", "register_input_types"]

# type name → (package folder, file) under skid_monitor/data/msgs
EXTRA_TYPES: dict[str, tuple[str, str]] = {
    "autoware_vehicle_msgs/msg/SteeringReport": ("autoware_vehicle_msgs", "SteeringReport.msg"),
    "autoware_vehicle_msgs/msg/VelocityReport": ("autoware_vehicle_msgs", "VelocityReport.msg"),
}
_typestore: Any = None


def msg_text(msgtype: str) -> str:
    """The shipped ``.msg`` definition of ``msgtype`` (one of ``EXTRA_TYPES``)."""
    package, name = EXTRA_TYPES[msgtype]
    return (resources.files("skid_monitor") / "data" / "msgs" / package / "msg" / name).read_text(encoding="utf-8")


def register_input_types(typestore: Any) -> Any:
    """Register every ``EXTRA_TYPES`` entry missing from a rosbags ``typestore``; returns it."""
    from rosbags.typesys import get_types_from_msg

    types: dict[str, Any] = {}
    for msgtype in EXTRA_TYPES:
        if msgtype not in typestore.fielddefs:
            types.update(get_types_from_msg(msg_text(msgtype), msgtype))
    if types:
        typestore.register(types)
    return typestore


def input_typestore() -> Any:
    """rosbags' ROS 2 Kilted typestore with ``EXTRA_TYPES`` registered, made once per process."""
    global _typestore
    if _typestore is None:
        from rosbags.typesys import Stores, get_typestore

        _typestore = register_input_types(get_typestore(Stores.ROS2_KILTED))
    return _typestore
