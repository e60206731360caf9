"""The one choice of how a drive is read: a bag of input topics, a bag of CAN frames, or a CAN log.

:func:`open_source` returns an opened ``io.drive.Source`` for ``io.drive.run_drive``. It lives in
``fleet/`` because this room may import both readers (``bag`` and ``can``); ``replay``, ``canlog``,
``fleet`` and ``demo`` all open their drives here. The choice is made on the file and on the typed
error of the bag reader (``errors.NoInputTopicsError``), never on an error's text.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from skid_monitor.core.params import Value, defaults
from skid_monitor.errors import NoInputTopicsError

if TYPE_CHECKING:
    from skid_monitor.can.config import CanSetup
    from skid_monitor.can.logs import Progress
    from skid_monitor.io.drive import Source

__all__ = ["open_source"]


def open_source(path: str | Path, params: Mapping[str, Value] | None = None,
                can_setup: CanSetup | Callable[[], CanSetup] | None = None, *,
                topic_map: Mapping[str, str] | None = None, raw_can: bool = False, can_topic: str | None = None,
                fast: bool = True, progress: Progress | None = None) -> Source:
    """The drive at ``path``, opened (close it, or use it in ``with``):

    - a bag (a rosbag2 folder, ``.mcap``, ``.db3``, ROS 1 ``.bag``): its input topics
      (``bag.reader.BagInput`` with ``params`` and ``topic_map``); when it has none of them
      (``NoInputTopicsError``) and ``can_setup`` is given, its ``can_msgs/msg/Frame`` topic decoded
      with the setup (``can.source.CanLogSource``); ``raw_can``: the Frame topic without trying the
      input topics (``replay --profile``, ``canlog``);
    - anything else: a CAN log (``CanLogSource``) with ``can_setup``; without one, the bag reader
      says why the file is not a bag (``--profile NAME``, ``--dbc``/``--signals`` name a setup).

    ``can_setup`` may be a function, called only when the CAN path is taken (a configuration error
    of a CAN setup does not fail a bag of input topics). Errors: ``InputFileError`` (and its
    ``NoInputTopicsError``), ``UserError``.
    """
    from skid_monitor.can.logs import is_bag

    p = Path(path)
    if raw_can or (can_setup is not None and not is_bag(p)):
        return _can(p, can_setup, fast, progress, can_topic)
    from skid_monitor.bag.reader import BagInput

    source = BagInput(p, defaults() if params is None else params, topic_map)
    try:
        source.open()
    except NoInputTopicsError:
        if can_setup is None:
            raise
        return _can(p, can_setup, fast, progress, can_topic)
    return source


def _can(path: Path, can_setup: CanSetup | Callable[[], CanSetup] | None, fast: bool, progress: Progress | None,
         can_topic: str | None) -> Source:
    from skid_monitor.can.config import CanSetup, resolve
    from skid_monitor.can.source import CanLogSource

    if can_setup is None:
        setup = resolve("", "", "")  # the one-line error that names the options
    elif isinstance(can_setup, CanSetup):
        setup = can_setup
    else:
        setup = can_setup()
    return CanLogSource(path, setup, fast=fast, progress=progress, can_topic=can_topic).open()
