"""CAN input: DBC + YAML signal map → samples, from a live python-can bus or from log files.

- ``config``: which DBC and signal map, with their parameters (:class:`CanSetup`, :func:`resolve`);
- ``signal_map``, ``profiles``: the YAML signal map and the shipped profiles (``profiles/*.yaml``);
- ``decoder``: frames → samples, with exact frame accounting (:class:`Decoder`, :class:`Accounting`);
- ``dbc_cache``: the parsed DBC as the decoder reads it, cached on disk (no cantools import);
- ``logs``: one reader class per log format behind one registry (:func:`read_samples`);
- ``source``: a log (or a bag's Frame topic) as an ``io.drive.Source`` (:class:`CanLogSource`);
- ``offline``: one log through the monitor (``canlog``: :func:`process_log`, :func:`write_outputs`);
- ``live``: the node's receive-only bus reader (:class:`CanInput`); ``encode``: samples → frames (tests).

The node only listens, never transmits.
"""

from skid_monitor.can.config import CanSetup, profile_overlay, resolve, setup_from_params
from skid_monitor.can.decoder import Accounting, Decoder
from skid_monitor.can.logs import READERS, check_log, read_samples
from skid_monitor.can.offline import LogRun, process_log, write_outputs

__all__ = [
    "READERS",
    "Accounting",
    "CanSetup",
    "Decoder",
    "LogRun",
    "check_log",
    "process_log",
    "profile_overlay",
    "read_samples",
    "resolve",
    "setup_from_params",
    "write_outputs",
]
