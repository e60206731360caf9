"""The executor that spins the node, and a ``spin`` that SIGINT and SIGTERM stop (``StopSignals``).

``SKID_MONITOR_EXECUTOR`` selects it: ``auto`` (default: rclpy's C++ EventsExecutor on the wall
clock, the SingleThreadedExecutor under ``use_sim_time``), ``events``, ``single`` or ``multi``.
Why the EventsExecutor and why it spins in a thread: docs/ARCHITECTURE.md, "The node at run time".
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Any

from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.task import Future

from skid_monitor.errors import UserError
from skid_monitor.ros import compat

__all__ = ["EXECUTORS", "StopSignals", "describe", "executor_kind", "make_executor", "spin"]

EXECUTORS = ("auto", "events", "single", "multi")  # SKID_MONITOR_EXECUTOR; the first is the default
EXECUTOR_ENV = "SKID_MONITOR_EXECUTOR"
STEP = 0.2  # s, the longest an executor spins before it looks at the stop event
STOP_TIMEOUT = 1.0  # s, the longest the EventsExecutor's thread may take to end after a stop
MULTI_THREADS = 2  # the MultiThreadedExecutor's threads: the cycle and the diagnostics timer may overlap


def _has_events_executor() -> bool:
    try:
        from rclpy.experimental.events_executor import EventsExecutor  # noqa: F401
    except ImportError:
        return False
    return True


def executor_kind(kind: str | None = None) -> str:
    """``kind``, else env SKID_MONITOR_EXECUTOR, else ``auto``; UserError for another name."""
    kind = kind or os.environ.get(EXECUTOR_ENV) or EXECUTORS[0]
    if kind not in EXECUTORS:
        raise UserError(f"{EXECUTOR_ENV}={kind}: expected one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(kind: str | None = None, sim_time: bool = False) -> Any:
    """The executor named ``kind`` (:func:`executor_kind`).

    - ``auto``: ``single`` when the node runs on ``sim_time`` (``use_sim_time``), else ``events``.
      rclpy's EventsExecutor dispatches a sim-time timer twice when two /clock messages arrive back
      to back and the second makes it due; the second call finds the clock unchanged, runs no
      cycle, but moves the timer a period on, so the next cycle is skipped (seen under a burst of
      /clock on a loaded machine; the SingleThreadedExecutor reads the clock once per dispatch).

    - ``events``: ``rclpy.experimental.EventsExecutor``; where rclpy has none (Humble), the
      ``SingleThreadedExecutor`` (``compat`` feature ``events_executor``). Spin it with :func:`spin`.
    - ``single``: ``SingleThreadedExecutor``, the reference.
    - ``multi``: ``MultiThreadedExecutor`` (``MULTI_THREADS``).

    UserError for another name.
    """
    kind = executor_kind(kind)
    if kind == "auto":
        kind = "single" if sim_time else "events"
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=MULTI_THREADS)
    if kind == "events" and compat.use("events_executor", _has_events_executor):
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def describe(executor: Any) -> str:
    """The executor's name for the start-up log, e.g. ``EventsExecutor``."""
    name = type(executor).__name__
    return f"{name} ({MULTI_THREADS} threads)" if isinstance(executor, MultiThreadedExecutor) else name


class StopSignals:
    """SIGINT and SIGTERM set ``event`` (the node stops after the callback in progress), installed
    for a ``with`` block in the main thread; a context-manager so the previous handlers come back.

    ``received``: the name of the first signal, for the last report.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.event = threading.Event()
        self.received = ""
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, _frame: Any) -> None:
        if not self.received:
            self.received = signal.Signals(signum).name
        self.event.set()

    def __enter__(self) -> StopSignals:
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *_: object) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


def spin(executor: Any, stop: threading.Event | None = None) -> None:
    """Spin ``executor`` until ``stop`` is set (``StopSignals``) or its context is shut down.

    Every executor spins in steps of at most ``STEP`` s, so a stop takes effect within one step
    after the callback in progress: no cycle is cut off halfway through its outputs. The
    SingleThreadedExecutor spins here; the EventsExecutor and the MultiThreadedExecutor (whose
    callbacks in its pool would otherwise outlive a stop between two ``spin_once``) spin in a
    thread while this one (where Python runs signal handlers) waits; an exception of that thread
    is raised here.
    """
    stop = stop if stop is not None else threading.Event()
    context = executor.context
    if isinstance(executor, SingleThreadedExecutor):
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=STEP)
        return
    failed: list[BaseException] = []
    done = threading.Event()

    def run() -> None:
        try:
            never: Future[None] = Future()  # rclpy's; Jazzy's EventsExecutor has no create_future()
            while not stop.is_set() and context.ok():
                executor.spin_until_future_complete(never, timeout_sec=STEP)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # not lost in the thread: raised by spin() below
            failed.append(exc)
        finally:
            done.set()

    # daemon: an executor stuck in C++ cannot keep the process from exiting
    thread = threading.Thread(target=run, name="executor", daemon=True)
    thread.start()
    # Events with timeouts, not thread.join(): in Python 3.11 a KeyboardInterrupt that interrupts
    # join() marks the still running thread as stopped, and the process would exit under its feet.
    try:
        while not done.wait(STEP):
            if stop.is_set():
                break
    finally:
        stop.set()
        if not done.wait(STOP_TIMEOUT):
            raise RuntimeError(f"the executor did not stop within {STOP_TIMEOUT:g} s")
    if failed:
        raise failed[0]
