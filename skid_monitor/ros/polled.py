"""Input subscriptions that the node reads once per cycle instead of one executor wake-up per message.

rclpy's executor rebuilds its wait set and runs Python for every message; at 1 kHz wheel speeds and
IMU that alone costs most of a core (bench/node.py). A ``PolledSubscription`` is a real subscription
of the node (rcl expands and remaps its name; it shows in the graph) that is not registered with the
executor: messages wait in the reader's history and the cycle timer takes them all. Given a
decoder (``bag.fastcdr``), it takes the serialized message and decodes only the fields the node
reads, a third of the cost of rclpy building the full message; anything the decoder refuses is
deserialized by rclpy.

``timer_callback`` makes the cheapest timer callback for rclpy's executors (see there).
"""

from __future__ import annotations

import inspect
import struct
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

INPUT_DEPTH = 100  # history of each input reader: read once per cycle, so ≥ input rate / rate_hz
CDR_LE = b"\x00\x01"  # encapsulation of plain little-endian CDR, what bag.fastcdr decodes


def no_sub_event_callbacks() -> SubscriptionEventCallbacks:
    # No QoS-event waitables: each would be checked on every executor wake-up. Inputs are best
    # effort/volatile and outputs reliable/volatile: a peer is incompatible only if it asks for more
    # (e.g. transient_local), and then its own side reports it.
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def no_pub_event_callbacks() -> PublisherEventCallbacks:
    return PublisherEventCallbacks(use_default_callbacks=False)


def timer_callback(fn: Callable[[], None], node: Node) -> Callable[[], None]:
    """``fn`` as a timer callback that is cheap for rclpy to call and quiet at shutdown.

    rclpy's executors (the EventsExecutor too) take ``inspect.signature`` of a timer callback on
    every fire, to decide whether to pass a ``TimerInfo``; for a bound method that costs ~30 µs
    on the benchmark machine, 0.3 % of a core at 100 Hz. A plain function with ``__signature__``
    set answers at once. An exception raised because SIGINT/SIGTERM shut the context down while
    ``fn`` ran (a publish on a dead context) ends the callback quietly: the executor then stops;
    the EventsExecutor would otherwise log it as a fatal callback error.
    """

    def callback() -> None:
        try:
            fn()
        except Exception:
            if node.context.ok():
                raise

    callback.__signature__ = inspect.Signature()  # type: ignore[attr-defined]
    return callback


class PolledSubscription:
    """A subscription of ``node`` that the executor never waits on; ``drain()`` takes what arrived.

    Built like ``Node.create_subscription`` builds its handle (rcl expands and remaps the name),
    but not registered with the node's executor. Messages wait in the reader's history
    (``qos.depth``) until the next cycle reads them.
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile, handler: Any,
                 decode: Callable[[bytes], Any] | None = None,
                 undecodable: Callable[[], None] | None = None) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(msg_type)  # also loads the type support
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile(), None)
        self.msg_type, self.handler, self.topic, self.decode = msg_type, handler, topic, decode
        self.undecodable = undecodable  # called for a message neither decoder can read (then dropped)
        self.limit = 10 * qos.depth

    def drain(self) -> int:
        """Take and handle every message waiting (at most ``limit``); returns how many."""
        take, msg_type, handler, decode = self.handle.take_message, self.msg_type, self.handler, self.decode
        raw = decode is not None
        n = 0
        while n < self.limit:
            try:
                got = take(msg_type, raw)
            except Exception:
                if raw:  # taking bytes does not decode: this is no message error
                    raise
                got = (None,)  # rclpy deserialized (raw False) and refused bytes that are no such message
            if got is None:
                break
            n += 1
            msg = self._decoded(got[0]) if raw else got[0]  # None: unreadable
            if msg is None:
                if self.undecodable is not None:
                    self.undecodable()
                continue
            handler(msg)
        return n

    def _decoded(self, data: bytes) -> Any:
        """The message, or None when neither the direct decoder nor rclpy can read the bytes."""
        if data[:2] == CDR_LE:
            try:
                return self.decode(data)  # type: ignore[misc]
            except (ValueError, IndexError, UnicodeDecodeError, struct.error):
                pass
        try:
            return deserialize_message(data, self.msg_type)  # another encoding (big-endian, XCDR2)
        except Exception:  # rclpy's RMWError: bytes from the network that are no such message
            return None

    def destroy(self) -> None:
        self.handle.destroy_when_not_in_use()
