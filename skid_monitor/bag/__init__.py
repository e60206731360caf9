"""Rosbag adapters: read a bag's input topics as samples, write the monitor's outputs as a bag,
and replay a bag through the monitor (playing one over DDS is ``skid_monitor.ros.playback``).

- ``reader``: :class:`BagInput` (rosbag2 sqlite3/mcap and ROS 1, via rosbags), ``salvage``: a cut-off mcap;
- ``writer``: :class:`OutputBag`, the node's output topics and /diagnostics as an mcap rosbag2;
- ``replay``: :func:`replay_bag` (``skid-monitor replay``): CSV, output bag, timeline, events;
- ``inputbag``: :func:`write_input_bag`, samples as an input bag (the sample drive, tests);
"""

from skid_monitor.bag.inputbag import write_input_bag
from skid_monitor.bag.reader import BagInput
from skid_monitor.bag.replay import ReplayReport, replay_bag
from skid_monitor.bag.writer import OutputBag

__all__ = ["BagInput", "OutputBag", "ReplayReport", "replay_bag", "write_input_bag"]
