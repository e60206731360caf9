"""Where the ROS 2 distros' rclpy differ (Humble, Jazzy, Kilted, Rolling), and what the node does there.

Each difference is a ``Feature``: the rclpy names it needs (``guards``), how it is probed, and the
fallback that behaves the same where the names are missing. Each is chosen once, at first use in the
process, and :func:`summary` names every choice for the node's start-up log.
``SKID_MONITOR_FALLBACKS`` (a comma-separated list of ``FEATURES`` keys, or ``all``) takes the
fallback even where rclpy has the feature: the tests run each fallback that way on every distro,
and ``test/unit/test_rclpy_api.py`` checks that every rclpy name the package uses is in Humble's
and Jazzy's rclpy or guarded here.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import TYPE_CHECKING, Any

from skid_monitor.errors import UserError

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = [
    "FALLBACKS_ENV",
    "FEATURES",
    "Feature",
    "add_set_parameters_callbacks",
    "distro",
    "event_callbacks",
    "forced",
    "summary",
    "use",
]

FALLBACKS_ENV = "SKID_MONITOR_FALLBACKS"
RCLPY_MAJOR_DISTRO = {3: "humble", 7: "jazzy", 9: "kilted"}  # rclpy's major version per distro; later: rolling


@dataclass(frozen=True)
class Feature:
    """An rclpy feature that not every distro has; ``guards``: the rclpy names only it uses."""

    role: str  # what it is for, in the start-up log
    guards: tuple[str, ...]  # rclpy names ("module.Name", "module.Class.method") used only behind the probe
    lacking: str  # the distros without it
    uses: str  # what the node uses where it is there
    instead: str  # the fallback that behaves the same
    test: str  # the test that runs the fallback (file::function), checked by test_rclpy_api
    fallback_uses: tuple[str, ...] = ()  # rclpy names only the fallback uses: needed where a guard is missing
    module: str = "skid_monitor/ros/compat.py"  # the only file that may use the guarded names (behind the probe)


FEATURES: dict[str, Feature] = {
    "events_executor": Feature(
        role="executor",
        guards=("rclpy.experimental.events_executor", "rclpy.experimental.events_executor.EventsExecutor"),
        lacking="Humble (and an rclpy built without it)",
        uses="EventsExecutor (rclpy.experimental)", instead="SingleThreadedExecutor",
        module="skid_monitor/ros/executor.py",
        test="test/dds/test_executors.py::test_every_executor_and_fallback_gives_the_same_outputs"),
    "polled_inputs": Feature(
        role="inputs", guards=("rclpy.qos_overriding_options._declare_qos_parameters",),
        lacking="an rclpy whose internal subscription API differs (checked when the inputs are made)",
        uses="polled subscriptions (read once per cycle)", module="skid_monitor/ros/polled.py",
        instead="subscription callbacks (kept for the cycle)",
        test="test/dds/test_executors.py::test_every_executor_and_fallback_gives_the_same_outputs"),
    "set_parameters_callbacks": Feature(
        role="parameter callbacks",
        guards=("rclpy.node.Node.add_pre_set_parameters_callback", "rclpy.node.Node.add_post_set_parameters_callback"),
        lacking="Humble", uses="pre-set, on-set, post-set",
        instead="on-set, with pre-set and post-set around Node.set_parameters[_atomically]",
        test="test/dds/test_executors.py::test_every_executor_and_fallback_gives_the_same_outputs"),
    "event_handler": Feature(
        role="QoS event callbacks", guards=("rclpy.event_handler", "rclpy.event_handler.PublisherEventCallbacks",
                "rclpy.event_handler.SubscriptionEventCallbacks"),
        lacking="Humble (rclpy.qos_event there)", uses="rclpy.event_handler", instead="rclpy.qos_event",
        fallback_uses=("rclpy.qos_event", "rclpy.qos_event.PublisherEventCallbacks",
                       "rclpy.qos_event.SubscriptionEventCallbacks"),
        test="test/dds/test_executors.py::test_every_executor_and_fallback_gives_the_same_outputs"),
}

_chosen: dict[str, bool] = {}  # feature → True: the feature, False: its fallback


def forced() -> frozenset[str]:
    """The features whose fallback ``SKID_MONITOR_FALLBACKS`` asks for; UserError for an unknown name."""
    raw = os.environ.get(FALLBACKS_ENV, "").strip()
    if raw == "all":
        return frozenset(FEATURES)
    names = frozenset(n.strip() for n in raw.split(",") if n.strip())
    unknown = sorted(names - set(FEATURES))
    if unknown:
        raise UserError(f"{FALLBACKS_ENV}: unknown feature(s) {', '.join(unknown)}; "
                         f"known: all, {', '.join(FEATURES)}")
    return names


def use(feature: str, probe: Callable[[], bool]) -> bool:
    """True to use ``feature``; False for its fallback (forced, or ``probe()`` says rclpy lacks it).

    Decided once per process: the first call's answer stands.
    """
    if feature not in _chosen:
        _chosen[feature] = feature not in forced() and probe()
    return _chosen[feature]


def fallback_taken(feature: str) -> None:
    """Record that ``feature`` turned out unusable where it was tried (``use`` said yes)."""
    _chosen[feature] = False


@functools.cache
def distro() -> tuple[str, str]:
    """(rclpy version, distro): ROS_DISTRO when a distro is sourced, else from rclpy's major version."""
    version = ""
    for dist in ("ros-rclpy", "rclpy"):
        try:
            version = metadata.version(dist)
            break
        except metadata.PackageNotFoundError:
            continue
    name = os.environ.get("ROS_DISTRO", "")
    if not name and version:
        major = int(version.split(".")[0]) if version.split(".")[0].isdigit() else 0
        name = RCLPY_MAJOR_DISTRO.get(major, "rolling" if major > max(RCLPY_MAJOR_DISTRO) else "unknown")
    return version or "unknown", name or "unknown"


def summary(executor: str) -> str:
    """One line for the start-up log: rclpy, the distro, the ``executor``, each feature's choice so
    far (``role: what is used``) and the fallbacks taken, e.g. ``rclpy 7.1.6 (ROS 2 jazzy): executor
    EventsExecutor; inputs: polled subscriptions; ...; fallbacks: none``."""
    version, name = distro()
    parts = [f"executor {executor}"]
    parts += [f"{FEATURES[f].role}: {FEATURES[f].uses if ok else FEATURES[f].instead}"
              for f, ok in _chosen.items() if f != "events_executor"]
    taken = [f for f, ok in _chosen.items() if not ok]
    parts.append("fallbacks: " + (", ".join(taken) or "none"))
    return f"rclpy {version} (ROS 2 {name}): " + "; ".join(parts)


# ---- the features -------------------------------------------------------------------------------

def _has_event_handler() -> bool:
    try:
        import rclpy.event_handler  # noqa: F401
    except ImportError:
        return False
    return True


def event_callbacks() -> tuple[Any, Any]:
    """(PublisherEventCallbacks, SubscriptionEventCallbacks): rclpy.event_handler's, else rclpy.qos_event's."""
    if use("event_handler", _has_event_handler):
        from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    else:
        import warnings

        with warnings.catch_warnings():  # Jazzy and later: "importing 'qos_event' is deprecated"
            warnings.simplefilter("ignore")
            from rclpy.qos_event import PublisherEventCallbacks, SubscriptionEventCallbacks
    return PublisherEventCallbacks, SubscriptionEventCallbacks


def add_set_parameters_callbacks(node: Node, pre: Callable[[list[Any]], list[Any]], on: Callable[[list[Any]], Any],
                                 post: Callable[[list[Any]], None]) -> None:
    """Registers ``pre`` (may change the list), ``on`` (validates) and ``post`` (after a set) on ``node``.

    Where rclpy has no pre-/post-set callbacks (Humble), ``node.set_parameters`` and
    ``node.set_parameters_atomically`` (what the parameter services call) are wrapped: ``pre``,
    then rclpy's set (which calls ``on``), then ``post`` when it succeeded; ``set_parameters`` sets
    each parameter on its own, as rclpy does.
    """
    from rcl_interfaces.msg import SetParametersResult

    if use("set_parameters_callbacks", lambda: hasattr(node, "add_pre_set_parameters_callback")
           and hasattr(node, "add_post_set_parameters_callback")):
        node.add_pre_set_parameters_callback(pre)
        node.add_on_set_parameters_callback(on)
        node.add_post_set_parameters_callback(post)
        return
    node.add_on_set_parameters_callback(on)
    atomically = node.set_parameters_atomically

    def set_parameters_atomically(parameter_list: list[Any]) -> Any:
        params = pre(list(parameter_list))
        if not params:  # as rclpy answers a pre-set callback that empties the list
            return SetParametersResult(successful=False, reason="parameter list cannot be empty")
        result = atomically(params)
        if result.successful:
            post(params)
        return result

    def set_parameters(parameter_list: list[Any]) -> list[Any]:
        return [set_parameters_atomically([p]) for p in parameter_list]

    setattr(node, "set_parameters_atomically", set_parameters_atomically)  # noqa: B010 (what the services call)
    setattr(node, "set_parameters", set_parameters)  # noqa: B010
