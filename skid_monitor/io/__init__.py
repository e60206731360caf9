"""File formats, no ROS: the result table (``table``), skid-risk events (``events``), direct CDR
decoding (``cdr``), ROS 2 parameter files (``param_files``), the PNG timeline (``timeline``) and
read-ahead batches (``batches``)."""

from skid_monitor.io.events import Event, EventTracker, events, format_events
from skid_monitor.io.table import COLUMNS, TableWriter, read_csv, write_csv

__all__ = [
    "COLUMNS",
    "Event",
    "EventTracker",
    "TableWriter",
    "events",
    "format_events",
    "read_csv",
    "write_csv",
]
