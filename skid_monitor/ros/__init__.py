"""The ROS 2 room: the node ``skid_monitor`` around the core's ``Monitor``.

- ``msgtypes``: the rclpy classes of the optional input types (Autoware's), imported by name; the
  conversions of every message are ``skid_monitor.io.messages`` (no ROS; bag/ uses them too).
- ``params``: parameter descriptors, overrides and start-up checks; ``NodeConfig``.
- ``polled``: input subscriptions read once per cycle.
- ``executor``: the executor that spins the node, ``spin`` and ``StopSignals`` (SIGINT, SIGTERM).
- ``compat``: where the distros' rclpy differ (Humble, Jazzy, Kilted, Rolling), and the fallbacks.
- ``node``: ``SkidMonitorNode`` and ``main`` (``ros2 run skid_monitor node``).
- ``lifecycle_node``: ``SkidMonitorLifecycleNode``, the managed node (``ros2 run skid_monitor lifecycle_node``).

Importing this package imports no ROS; the node's names load rclpy when first used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skid_monitor.ros.executor import make_executor, spin
    from skid_monitor.ros.node import SkidMonitorNode, main
    from skid_monitor.ros.params import NodeConfig

__all__ = ["NodeConfig", "SkidMonitorNode", "main", "make_executor", "spin"]

_WHERE = {"NodeConfig": "params", "SkidMonitorNode": "node", "main": "node", "make_executor": "executor",
          "spin": "executor"}


def __getattr__(name: str) -> Any:
    """The names of ``__all__``, imported from their module on first use."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
