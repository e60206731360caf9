"""launch/skid_monitor.launch.xml: one argument per input topic that remaps it, its default the
topic's own name. ros2launch has no PyPI wheel, so the XML is read as `ros2 launch` reads it
(arguments, ``$(var ...)``, ``<remap>``); test/dds/test_node_param_files.py starts the real node with
the remaps it gives."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch" / "skid_monitor.launch.xml"
INTERFACE = REPO / "docs" / "INTERFACE.md"


def interface_inputs() -> list[str]:
    """The topic names of the "Inputs" table of docs/INTERFACE.md (first column, in backticks)."""
    text = INTERFACE.read_text(encoding="utf-8")
    section = text.split("### Inputs", 1)[1].split("\n### ", 1)[0]
    topics = []
    for line in section.splitlines():
        m = re.match(r"\|\s*`([a-z_][a-z0-9_/]*)`\s*\|", line)
        if m and m.group(1) not in topics:
            topics.append(m.group(1))
    return topics


def launch_args(root: ET.Element) -> dict[str, str | None]:
    return {a.get("name", ""): a.get("default") for a in root.iter("arg")}


def remaps(root: ET.Element) -> dict[str, str]:
    (node,) = root.iter("node")
    return {r.get("from", ""): r.get("to", "") for r in node.iter("remap")}


def missing_remaps(root: ET.Element, topics: list[str]) -> list[str]:
    """Each topic needs ``<arg name="T_topic" default="T">`` and ``<remap from="T" to="$(var T_topic)">``."""
    args, maps, out = launch_args(root), remaps(root), []
    for topic in topics:
        arg = f"{topic}_topic"
        if args.get(arg) != topic:
            out.append(f"{topic}: no <arg name={arg!r} default={topic!r}>")
        if maps.get(topic) != f"$(var {arg})":
            out.append(f"{topic}: no <remap from={topic!r} to='$(var {arg})'>")
    return out


def test_the_interface_lists_the_inputs():
    topics = interface_inputs()
    assert {"wheel_speeds", "imu", "steering_angle", "vehicle_speed", "road_friction", "from_can_bus"} <= set(topics)


def test_each_input_topic_of_the_interface_has_a_remapping_argument():
    root = ET.parse(LAUNCH).getroot()
    assert missing_remaps(root, interface_inputs()) == []
    assert all(a.get("description") for a in root.iter("arg"))
    (node,) = root.iter("node")
    assert (node.get("pkg"), node.get("exec"), node.get("name")) == ("skid_monitor", "node", "skid_monitor")


def test_the_code_s_input_topics_are_those_of_the_interface():
    from skid_monitor.io import messages
    from skid_monitor.ros.node import CAN_TOPIC

    assert set(messages.INPUT_TOPICS) | {CAN_TOPIC} == set(interface_inputs())


def test_the_check_names_an_input_without_its_argument():
    root = ET.fromstring('<launch><arg name="imu_topic" default="imu" description="x"/>'
                         '<node pkg="skid_monitor" exec="node" name="skid_monitor">'
                         '<remap from="imu" to="$(var imu_topic)"/></node></launch>')
    assert missing_remaps(root, ["imu", "wheel_speeds"]) == [
        "wheel_speeds: no <arg name='wheel_speeds_topic' default='wheel_speeds'>",
        "wheel_speeds: no <remap from='wheel_speeds' to='$(var wheel_speeds_topic)'>"]
