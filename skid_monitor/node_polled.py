"""Input subscriptions that the node reads once per cycle instead of one executor wake-up per message.

rclpy's executor rebuilds its wait set and runs Python for every message; at 1 kHz wheel speeds and
IMU that alone costs most of a core (bench/node.py). A ``PolledSubscription`` is a real subscription
of the node (rcl expands and remaps its name; it shows in the graph) that is not registered with the
executor: messages wait in the reader's history and the cycle timer takes them all.
"""

from __future__ import annotations

from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile

INPUT_DEPTH = 100  # history of each input reader: read once per cycle, so ≥ input rate / rate_hz


def no_sub_event_callbacks() -> SubscriptionEventCallbacks:
    # No QoS-event waitables: each would be checked on every executor wake-up. Inputs are best
    # effort/volatile and outputs reliable/volatile: a peer is incompatible only if it asks for more
    # (e.g. transient_local), and then its own side reports it.
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def no_pub_event_callbacks() -> PublisherEventCallbacks:
    return PublisherEventCallbacks(use_default_callbacks=False)


class PolledSubscription:
    """A subscription of ``node`` that the executor never waits on; ``drain()`` takes what arrived.

    Built like ``Node.create_subscription`` builds its handle (rcl expands and remaps the name),
    but not registered with the node's executor. Messages wait in the reader's history
    (``qos.depth``) until the next cycle reads them.
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile, handler: Any) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(msg_type)  # also loads the type support
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile(), None)
        self.msg_type, self.handler, self.topic = msg_type, handler, topic
        self.limit = 10 * qos.depth

    def drain(self) -> int:
        take, msg_type, handler = self.handle.take_message, self.msg_type, self.handler
        n = 0
        while n < self.limit:
            got = take(msg_type, False)
            if got is None:
                break
            handler(got[0])
            n += 1
        return n

    def destroy(self) -> None:
        self.handle.destroy_when_not_in_use()
