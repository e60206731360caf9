"""Live CAN input for the node: a receive-only python-can bus, a reader thread, status for diagnostics.

The bus is opened with ``can.interface`` / ``can.channel`` / ``can.bitrate``, in the interface's
listen-only mode where python-can offers one (pcan/systec ``state=PASSIVE``, kvaser silent
``driver_mode``, vector ``listen_only``, seeedstudio ``silent``; socketcan and virtual have none), and
is ALWAYS wrapped in ``ReadOnlyBus``, whose ``send`` raises: the monitor never transmits.
Frame timestamps are the interface's (socketcan/virtual: host time, ``time.time()``, the ROS wall
clock); if an interface stamps in another clock (> 10 s off host time) receive time is used
instead and ``status()`` says so. A bus error or a vanished interface is reported in ``status()``
and the bus is reopened with exponential backoff; the thread never dies from it.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from skid_monitor.can.config import CanSetup, setup_from_params
from skid_monitor.core.result import Level
from skid_monitor.core.samples import Sample
from skid_monitor.errors import SourceError

LISTEN_ONLY_KWARGS: dict[str, Callable[[], dict[str, Any]]] = {
    "pcan": lambda: {"state": __import__("can").BusState.PASSIVE},
    "systec": lambda: {"state": __import__("can").BusState.PASSIVE},
    "kvaser": lambda: {"driver_mode": False},  # python-can's DRIVER_MODE_SILENT
    "vector": lambda: {"listen_only": True},
    "seeedstudio": lambda: {"operation_mode": "silent"},
}
CLOCK_TOLERANCE = 10.0  # s: frame stamps further than this from host time are replaced


class SendRefusedError(RuntimeError):
    """Raised by ReadOnlyBus on any attempt to transmit."""


class ReadOnlyBus:
    """Proxy of a python-can bus without transmission: ``send``/``send_periodic`` raise SendRefusedError."""

    def __init__(self, bus: Any) -> None:
        self._bus = bus

    def send(self, msg: Any, timeout: float | None = None) -> None:
        raise SendRefusedError("skid_monitor only listens to the CAN bus; transmitting is disabled")

    def send_periodic(self, *args: Any, **kwargs: Any) -> None:
        raise SendRefusedError("skid_monitor only listens to the CAN bus; transmitting is disabled")

    def recv(self, timeout: float | None = None) -> Any:
        return self._bus.recv(timeout)

    def shutdown(self) -> None:
        self._bus.shutdown()

    def __getattr__(self, name: str) -> Any:
        if "send" in name:
            raise SendRefusedError(f"ReadOnlyBus has no {name}")
        return getattr(self._bus, name)


def open_bus(interface: str, channel: str, bitrate: int) -> ReadOnlyBus:
    """Open a python-can bus for receiving only (listen-only where the interface supports it)."""
    import can

    kwargs: dict[str, Any] = {"interface": interface, "channel": channel or None, "receive_own_messages": False}
    if interface not in ("socketcan", "virtual"):
        kwargs["bitrate"] = bitrate
    extra = LISTEN_ONLY_KWARGS.get(interface)
    if extra is not None:
        kwargs.update(extra())
    return ReadOnlyBus(can.Bus(**kwargs))


class CanInput:
    """Reads the bus in a thread and calls ``sink(sample)`` for every decoded sample (frame timestamp).

    ``params``: the node's effective parameters (``can.interface``, ``can.channel``, ``can.bitrate``,
    ``can.profile`` or ``can.dbc`` + ``can.signals``, ``vehicle.wheel_radius``, ``steering_ratio``).
    ``sink`` runs in the reader thread. ``log`` gets one line per state change (open, error, retry).
    """

    def __init__(self, params: Mapping[str, Any], sink: Callable[[Sample], None], *,
                 log: Callable[[str], None] | None = None, silence_timeout: float = 1.0,
                 backoff: tuple[float, float] = (0.5, 10.0)) -> None:
        self.params = dict(params)
        interface = self.params.get("can.interface")
        if not interface:
            raise SourceError("can.interface is not set")
        import can

        if interface not in can.VALID_INTERFACES:  # a typo, not a bus that may come back: refuse at start
            raise SourceError(f"can.interface: python-can has no interface {interface!r} "
                            f"(it has: {', '.join(sorted(can.VALID_INTERFACES))})")
        self.setup: CanSetup = setup_from_params(self.params)
        self.decoder = self.setup.decoder()
        self.sink = sink
        self._log = log or (lambda _line: None)
        for w in self.decoder.warnings:
            self._log(f"CAN signal map warning: {w}")
        self.silence_timeout = silence_timeout
        self.backoff = backoff
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bus: ReadOnlyBus | None = None
        self._lock = threading.Lock()
        self._state = (Level.STALE, "CAN input not started")
        self._last_frame = self._last_decoded = 0.0
        self._started = 0.0
        self.reconnects = 0
        self.bus_errors = 0
        self.sink_errors = 0
        self.restamped = 0

    # -- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the reader thread (opens the bus there; failures are retried, see status())."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._started = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="skid_monitor-can", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread and shut the bus down."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        self._close()
        self._set(Level.STALE, "CAN input stopped")

    def __enter__(self) -> CanInput:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- status ----------------------------------------------------------------------------
    def status(self) -> tuple[Level, str, dict[str, int]]:
        """(level, message, counts) for the node's diagnostics."""
        acc = self.decoder.acc
        counts = {"frames_read": acc.read, "decoded": acc.decoded, "ignored": acc.ignored,
                  "rejected": acc.total_rejected(), "error_frames": acc.error_frames,
                  "remote_frames": acc.remote_frames, "samples": sum(acc.samples.values()),
                  "reconnects": self.reconnects, "bus_errors": self.bus_errors, "sink_errors": self.sink_errors,
                  "restamped": self.restamped}
        with self._lock:
            level, msg = self._state
        if level == Level.OK:
            now = time.monotonic()
            where = f"{self.params.get('can.interface')}:{self.params.get('can.channel')}"
            if self._last_frame == 0.0:
                if now - self._started > self.silence_timeout:
                    level, msg = Level.WARN, f"CAN {where} open, no frames received yet"
            elif now - self._last_frame > self.silence_timeout:
                level, msg = Level.WARN, f"CAN {where}: no frames for {now - self._last_frame:.1f} s"
            elif self._last_decoded == 0.0 or now - self._last_decoded > self.silence_timeout:
                level, msg = Level.WARN, (f"CAN {where}: frames arrive but none of the mapped ids "
                                          f"({self.setup.source}) for {self.silence_timeout:g} s")
            if self.restamped and level == Level.OK:
                level, msg = Level.WARN, msg + "; interface timestamps are not host time, receive time used"
        return level, msg, counts

    # -- internals -------------------------------------------------------------------------
    def _set(self, level: Level, msg: str) -> None:
        with self._lock:
            changed = self._state != (level, msg)
            self._state = (level, msg)
        if changed:
            self._log(msg)

    def _close(self) -> None:
        bus, self._bus = self._bus, None
        if bus is not None:
            with contextlib.suppress(Exception):  # a dead interface may fail to shut down
                bus.shutdown()

    def _open(self) -> bool:
        p = self.params
        where = f"{p['can.interface']}:{p.get('can.channel', '')}"
        try:
            self._bus = open_bus(str(p["can.interface"]), str(p.get("can.channel", "")),
                                 int(p.get("can.bitrate", 500000)))
        except Exception as exc:  # python-can raises many types (CanError, OSError, ImportError, ValueError)
            self.bus_errors += 1
            self._set(Level.ERROR, f"cannot open CAN {where}: {_first_line(exc)}")
            return False
        self._set(Level.OK, f"CAN {where} open (listen only), signals from {self.setup.source}")
        return True

    def _run(self) -> None:
        delay = self.backoff[0]
        dec = self.decoder
        while not self._stop.is_set():
            if self._bus is None:
                if not self._open():
                    with self._lock:
                        level, msg = self._state
                    self._set(level, f"{msg.split('; retry')[0]}; retry in {delay:.1f} s")
                    if self._stop.wait(delay):
                        break
                    delay = min(delay * 2.0, self.backoff[1])
                    self.reconnects += 1
                    continue
                delay = self.backoff[0]
            bus = self._bus
            if bus is None:  # closed by stop() meanwhile
                continue
            try:
                msg = bus.recv(0.1)
            except Exception as exc:  # bus error, interface gone
                self.bus_errors += 1
                self._set(Level.ERROR, f"CAN receive failed: {_first_line(exc)}; reopening")
                self._close()
                if self._stop.wait(delay):
                    break
                delay = min(delay * 2.0, self.backoff[1])
                self.reconnects += 1
                continue
            if msg is None:
                continue
            self._last_frame = time.monotonic()
            now = time.time()
            if not abs(msg.timestamp - now) <= CLOCK_TOLERANCE:
                msg.timestamp = now
                self.restamped += 1
            samples = dec.message(msg)
            if not samples:
                continue
            self._last_decoded = self._last_frame
            for s in samples:
                try:
                    self.sink(s)
                except Exception as exc:  # the node's problem, but never the end of the reader
                    self.sink_errors += 1
                    self._log(f"CAN sample sink failed: {_first_line(exc)}")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return (text.splitlines()[0] if text else "") or type(exc).__name__
