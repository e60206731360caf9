"""File formats, no ROS: the result table (``table``), skid-risk events and understeer episodes (``events``), direct CDR
decoding (``cdr``), ROS messages ↔ samples and diagnostics, duck-typed on field names (``messages``), ROS 2
parameter files (``param_files``), the PNG timeline (``timeline``), read-ahead batches (``batches``), and the
one drive pipeline: sources → monitor → sinks (``drive``)."""

from skid_monitor.io.events import Episode, Event, EventTracker, events, format_events, understeer_episodes
from skid_monitor.io.table import COLUMNS, TableWriter, read_csv, write_csv

__all__ = [
    "COLUMNS",
    "Episode",
    "Event",
    "EventTracker",
    "TableWriter",
    "events",
    "format_events",
    "read_csv",
    "understeer_episodes",
    "write_csv",
]
