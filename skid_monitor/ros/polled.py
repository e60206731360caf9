"""Input subscriptions that the cycle reads, instead of one executor wake-up per message.

A ``PolledSubscription`` is a real subscription of the node (rcl expands and remaps its name; it
shows in the graph) that is not registered with the executor: messages wait in the reader's
history (``INPUT_DEPTH``) and ``drain()`` takes them all, serialized, and decodes them with the
given decoder (``io.cdr``), rclpy as the fallback. Why (rclpy's CPU per message at 1 kHz inputs):
docs/ARCHITECTURE.md, "The node at run time". ``timer_callback``: the cheapest timer callback.
"""

from __future__ import annotations

import copy
import inspect
import struct
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message

from skid_monitor.ros import compat

__all__ = [
    "CDR_LE",
    "INPUT_DEPTH",
    "CallbackSubscription",
    "PolledSubscription",
    "no_pub_event_callbacks",
    "no_sub_event_callbacks",
    "timer_callback",
]

INPUT_DEPTH = 100  # messages kept per input reader: ≥ input rate / rate_hz, since it is read once per cycle
CDR_LE = b"\x00\x01"  # encapsulation header of plain little-endian CDR, what io.cdr decodes
DECODE_ERRORS = (ValueError, IndexError, struct.error)  # io.cdr on bytes it cannot read (UnicodeDecodeError too)


def no_sub_event_callbacks() -> Any:
    """No QoS-event waitables on a subscription (each would be checked on every executor wake-up)."""
    return compat.event_callbacks()[1](use_default_callbacks=False)


def no_pub_event_callbacks() -> Any:
    """No QoS-event waitables on a publisher; an incompatible peer is reported on its own side."""
    return compat.event_callbacks()[0](use_default_callbacks=False)


def timer_callback(fn: Callable[[], None], node: Node) -> Callable[[], None]:
    """``fn`` as a timer callback that rclpy calls cheaply and that is quiet at shutdown.

    rclpy takes ``inspect.signature`` of a timer callback on every fire (~30 µs for a bound
    method); a plain function with ``__signature__`` set answers at once. An exception while the
    context is shut down (SIGINT/SIGTERM during a publish) ends the callback quietly; any other
    is raised.
    """

    def callback() -> None:
        try:
            fn()
        except Exception:  # whatever a publish on a dead context raises; while it is alive: re-raised
            if node.context.ok():
                raise

    callback.__signature__ = inspect.Signature()  # type: ignore[attr-defined]
    return callback


class PolledSubscription:
    """A subscription of ``node`` that the executor never waits on; ``drain()`` takes what arrived.

    ``handler(msg)`` gets each message that ``decode(bytes)`` (else, or without one, rclpy) could
    read, with the fields the node reads; ``undecodable()`` is called for one that neither could (it
    is dropped). ``overrides``: the ``qos_overrides.<topic>.subscription.*`` parameters are declared
    and applied to ``qos`` as ``Node.create_subscription`` does (``self.qos``: the QoS in use).
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile, handler: Callable[[Any], None],
                 decode: Callable[[bytes], Any] | None, undecodable: Callable[[], None] | None = None,
                 overrides: QoSOverridingOptions | None = None) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.qos_overriding_options import _declare_qos_parameters
        from rclpy.subscription import Subscription
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(msg_type)  # also loads the type support
        qos = copy.copy(qos)
        if overrides is not None:  # what Node.create_subscription does: qos_overrides.<topic>.subscription.*
            _declare_qos_parameters(Subscription, node, node.resolve_topic_name(topic), qos, overrides)
        self.qos = qos
        with node.handle:  # four arguments: Humble's and Jazzy's C API; Kilted's fifth (a content filter) defaults
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
        self.msg_type, self.handler, self.topic, self.decode = msg_type, handler, topic, decode
        self.undecodable = undecodable
        self.limit = 10 * qos.depth  # messages taken per drain() at most

    def drain(self) -> int:
        """Take and handle every message waiting (at most ``limit``); returns how many were taken."""
        take, msg_type, handler, decoded = self.handle.take_message, self.msg_type, self.handler, self._decoded
        n = 0
        while n < self.limit:
            got = take(msg_type, True)  # serialized: the take itself decodes nothing
            if got is None:
                break
            n += 1
            msg = decoded(got[0])
            if msg is None:
                if self.undecodable is not None:
                    self.undecodable()
                continue
            handler(msg)
        return n

    def _decoded(self, data: bytes) -> Any:
        """The message, or None when neither the direct decoder nor rclpy can read the bytes."""
        if data[:2] == CDR_LE and self.decode is not None:
            try:
                return self.decode(data)
            except DECODE_ERRORS:
                pass
        try:
            return deserialize_message(data, self.msg_type)  # another encoding (big-endian, XCDR2)
        except Exception:  # bytes from the network must not stop the node: RMWError, or its C conversion's
            return None

    def destroy(self) -> None:
        """Destroy the reader once no take is running."""
        self.handle.destroy_when_not_in_use()


class CallbackSubscription:
    """The fallback of ``PolledSubscription`` where rclpy's internals differ: a plain subscription
    whose callback keeps each message (the newest ``qos.depth``, as the reader's history would) for
    ``drain()``, so the cycle handles the inputs as with polling (the same receive stamps)."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile, handler: Callable[[Any], None],
                 overrides: QoSOverridingOptions | None = None) -> None:
        from collections import deque

        self.node, self.handler = node, handler
        self.waiting: deque[Any] = deque(maxlen=qos.depth)
        keep = self.waiting.append

        def callback(msg: Any) -> None:  # a function: rclpy takes the signature of its callbacks
            keep(msg)

        self.subscription = node.create_subscription(msg_type, topic, callback, qos,
                                                     event_callbacks=no_sub_event_callbacks(),
                                                     qos_overriding_options=overrides)

    def drain(self) -> int:
        """Handle every message kept since the last drain; returns how many."""
        waiting, handler = self.waiting, self.handler
        n = 0
        while waiting:
            handler(waiting.popleft())
            n += 1
        return n

    def destroy(self) -> None:
        self.node.destroy_subscription(self.subscription)
