"""The executor that spins the node, and a ``spin`` that SIGINT and SIGTERM stop.

``SKID_MONITOR_EXECUTOR`` selects it: ``events`` (default; rclpy's C++ EventsExecutor), ``single``
or ``multi`` (rclpy's Python executors). Why the EventsExecutor and why it spins in a thread:
docs/ARCHITECTURE.md, "The node at run time".
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any

from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

from skid_monitor.core.params import NODE_NAME

__all__ = ["EXECUTORS", "make_executor", "spin"]

EXECUTORS = ("events", "single", "multi")  # SKID_MONITOR_EXECUTOR; the first is the default


def make_executor(kind: str | None = None) -> Any:
    """The executor named ``kind``, else by env SKID_MONITOR_EXECUTOR, else ``events``.

    - ``events``: ``rclpy.experimental.EventsExecutor``; ``single`` (with a warning on stderr)
      where rclpy has none. Spin it with :func:`spin`.
    - ``single`` (and any other value): ``SingleThreadedExecutor``, the reference.
    - ``multi``: ``MultiThreadedExecutor(num_threads=2)``.
    """
    kind = kind or os.environ.get("SKID_MONITOR_EXECUTOR") or EXECUTORS[0]
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=2)
    if kind == "events":
        try:
            from rclpy.experimental.events_executor import EventsExecutor
        except ImportError as exc:
            print(f"{NODE_NAME}: warning: EventsExecutor unavailable ({exc}); using single", file=sys.stderr)
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


def spin(executor: Any) -> None:
    """Spin ``executor`` until its context is shut down (SIGINT raises KeyboardInterrupt here).

    A Python executor spins here (its ``spin()``). The EventsExecutor spins in a thread, in steps
    of at most 1 s while its context is ok, and this thread (where Python runs signal handlers)
    waits; an exception of that thread is raised here.
    """
    if isinstance(executor, Executor):
        executor.spin()
        return
    failed: list[BaseException] = []
    done = threading.Event()

    def run() -> None:
        never = executor.create_future()
        try:
            while executor.context.ok():
                executor.spin_until_future_complete(never, timeout_sec=1.0)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # not lost in the thread: raised by spin() below
            failed.append(exc)
        finally:
            done.set()

    thread = threading.Thread(target=run, name="executor")
    thread.start()
    # An Event, not thread.join(): in Python 3.11 a KeyboardInterrupt that interrupts join() marks
    # the still running thread as stopped, and the process would exit under its feet.
    try:
        done.wait()
    finally:
        if not done.is_set():  # KeyboardInterrupt (SIGINT): the thread ends with the context
            executor.context.try_shutdown()  # already done by rclpy's signal handler, if installed
            done.wait()
        thread.join()
    if failed:
        raise failed[0]
