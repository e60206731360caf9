"""Parameter files as fleets keep them, through the installed node and rcl's own parameter-file
parsing (``--params-file``): other nodes' keys under ``/**:`` are ignored with one warning naming
them; an unknown key under the node's own section is still one error line and exit 2; the shipped
files apply under any namespace; the launch file's remaps name the node's real input topics.
Real processes, real DDS (loopback)."""

from __future__ import annotations

import re
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from skid_monitor.io.param_files import Section

pytestmark = pytest.mark.dds
REPO = Path(__file__).resolve().parents[2]

FLEET = """\
/**:
  ros__parameters:
    wheel_radius: 0.35
    vehicle_name: car1
    use_sim_time: false
/**/skid_monitor:
  ros__parameters:
    phi: 0.45
"""


def wait_started(node, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if "monitoring at" in node.stderr():
            return
        assert node.alive(), f"node exited {node.proc.returncode}: {node.stderr()}"
        time.sleep(0.05)
    raise AssertionError(f"node did not start: {node.stderr()}")


def get_params(peer, fqn, names):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    res = peer.call(GetParameters, f"{fqn}/get_parameters", GetParameters.Request(names=list(names)))
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values, strict=True)}


def test_other_nodes_keys_under_any_node_are_one_warning_and_the_own_section_applies(
        start_node, dds_peer, ros_domain, tmp_path):
    path = tmp_path / "vehicle_info.yaml"
    path.write_text(FLEET)
    node = start_node(ros_domain, ["--params-file", str(path), "-r", "__ns:=/car1"])
    wait_started(node)
    peer = dds_peer(ros_domain)
    assert get_params(peer, "/car1/skid_monitor", ["phi"]) == {"phi": 0.45}
    warnings = [line for line in node.stderr().splitlines() if "WARN" in line]
    assert len(warnings) == 1, node.stderr()
    assert warnings[0].endswith(f"[car1.skid_monitor]: {path}: ignored vehicle_name, wheel_radius under '/**': "
                                "not parameters of skid_monitor (other nodes' keys in a section for every node)")
    assert node.stop() == 0


@pytest.mark.parametrize("section", ["skid_monitor", "/**/skid_monitor"])
def test_an_unknown_key_in_the_own_section_is_one_error_line(start_node, ros_domain, tmp_path, section):
    path = tmp_path / "typo.yaml"
    path.write_text(f"/**:\n  ros__parameters:\n    vehicle_name: car1\n{section}:\n  ros__parameters:\n"
                    "    wheel_radius: 0.3\n")
    node = start_node(ros_domain, ["--params-file", str(path)])
    assert node.wait(timeout=30) == 2, node.stderr()
    err = node.stderr().strip()
    assert "Traceback" not in err
    assert err.splitlines()[-1] == "skid_monitor: error: unknown parameter 'wheel_radius'"


def test_the_sample_drive_parameters_apply_under_a_namespace(start_node, dds_peer, ros_domain, colcon_install):
    sample = colcon_install.share() / "data" / "sample_drive.yaml"
    (section,) = yaml.safe_load(sample.read_text(encoding="utf-8")).values()
    mass = section["ros__parameters"]["vehicle"]["mass"]
    node = start_node(ros_domain, ["--params-file", str(sample), "-r", "__ns:=/car1"])
    wait_started(node)
    got = get_params(dds_peer(ros_domain), "/car1/skid_monitor", ["vehicle.mass"])
    assert got == {"vehicle.mass": mass} and mass != 1500.0
    assert node.stop() == 0


PATTERNS = ["/**", "/**/skid_monitor", "skid_monitor", "/skid_monitor", "car1/skid_monitor", "/car1/skid_monitor",
            "/*/skid_monitor", "/car1/*", "/*", "/**/*", "/a/**/skid_monitor", "/**/car1/*"]


def test_our_section_matching_is_rcl_s(ros_domain, tmp_path):
    """rclpy's parameter overrides of nodes in three namespaces against ``Section.matches``: the
    offline tools and the node's warning pick the sections rcl applies."""
    import rclpy
    from rclpy.node import Node

    path = tmp_path / "patterns.yaml"
    path.write_text("".join(f"{p}:\n  ros__parameters:\n    p{i}: 1\n" for i, p in enumerate(PATTERNS)))
    context = rclpy.Context()
    rclpy.init(args=["x", "--ros-args", "--params-file", str(path)], context=context, domain_id=ros_domain)
    try:
        for ns in ("/", "/car1", "/a/b"):
            node = Node("skid_monitor", namespace=ns, context=context)
            try:
                fqn = node.get_fully_qualified_name()
                rcl = {int(n[1:]) for n in node._parameter_overrides if re.fullmatch(r"p\d+", n)}
            finally:
                node.destroy_node()
            ours = {i for i, p in enumerate(PATTERNS) if Section(p, {}).matches(fqn)}
            assert ours == rcl, (fqn, sorted(PATTERNS[i] for i in ours ^ rcl))
    finally:
        rclpy.shutdown(context=context)


def test_the_launch_remaps_name_the_node_s_input_topics(start_node, dds_peer, ros_domain):
    """The remaps of launch/skid_monitor.launch.xml given to the real node (as ros2 launch does with
    ``-r from:=to``): it subscribes to the remapped names, so each ``from`` is a topic it reads."""
    root = ET.parse(REPO / "launch" / "skid_monitor.launch.xml").getroot()
    (launch_node,) = root.iter("node")
    maps = {r.get("from"): f"/remapped/{r.get('from')}" for r in launch_node.iter("remap")}
    ros_args = [a for src, dst in maps.items() for a in ("-r", f"{src}:={dst}")]
    node = start_node(ros_domain, ros_args)
    wait_started(node)
    peer = dds_peer(ros_domain)
    want = sorted(dst for src, dst in maps.items() if src != "from_can_bus")  # that one needs can.from_topic
    deadline = time.monotonic() + 10
    subs: list[str] = []
    while time.monotonic() < deadline:
        subs = sorted(t for t in want if any(i.node_name == "skid_monitor"
                                             for i in peer.node.get_subscriptions_info_by_topic(t)))
        if subs == want:
            break
        time.sleep(0.1)
    assert subs == want and len(want) == 5
    assert node.stop() == 0
