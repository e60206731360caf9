"""The rclpy classes of input types from packages a ROS machine may lack (Autoware's reports),
imported by name when an input or a played topic has one: ``optional_type``, for the node and the
DDS playback. The conversions of every input type are ``skid_monitor.io.messages`` (no ROS)."""

from __future__ import annotations

import importlib
import os
from typing import Any

from skid_monitor.errors import UserError

__all__ = ["OPTIONAL_TYPES", "optional_type"]

# Input types of packages a ROS machine may lack: the Python module and class to import when one is
# selected, and the apt package (<distro>: $ROS_DISTRO; autoware_vehicle_msgs is released for Humble
# to Rolling). Offline the bag reader has them from the shipped definitions (bag.msgtypes).
OPTIONAL_TYPES: dict[str, tuple[str, str, str]] = {
    "autoware_vehicle_msgs/msg/SteeringReport": ("autoware_vehicle_msgs.msg", "SteeringReport",
                                                 "ros-<distro>-autoware-vehicle-msgs"),
    "autoware_vehicle_msgs/msg/VelocityReport": ("autoware_vehicle_msgs.msg", "VelocityReport",
                                                 "ros-<distro>-autoware-vehicle-msgs"),
}


def optional_type(typ: str) -> Any:
    """The class of ``typ``, a message of an optional package (``OPTIONAL_TYPES``), imported by name;
    UserError naming what to install when that package is not installed."""
    module, attr, install = OPTIONAL_TYPES[typ]
    try:
        return getattr(importlib.import_module(module), attr)  # a module of the fixed table
    except (ImportError, AttributeError):
        apt = install.replace("<distro>", os.environ.get("ROS_DISTRO") or "<distro>")
        raise UserError(f"{typ} is not installed (no {module.split('.')[0]} package: install {apt} or "
                        "source a workspace that has it)") from None
