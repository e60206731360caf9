"""The installed ``node``: parameter descriptors, refusals at start-up and at runtime, parameter
files, and a clean exit on SIGINT / SIGTERM. Real processes, real DDS (loopback), real services."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from skid_monitor.core.params import PARAMS
from skid_monitor.io.param_files import load_params_file

pytestmark = pytest.mark.dds
NODE = "/skid_monitor"


def _param_msg(name, value):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value).to_parameter_msg()


def set_param(peer, name, value):
    from rcl_interfaces.srv import SetParameters

    req = SetParameters.Request(parameters=[_param_msg(name, value)])
    res = peer.call(SetParameters, f"{NODE}/set_parameters", req)
    return res.results[0]


def get_params(peer, names):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    res = peer.call(GetParameters, f"{NODE}/get_parameters", GetParameters.Request(names=list(names)))
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values, strict=True)}


def wait_started(node, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if "monitoring at" in node.stderr():
            return
        assert node.alive(), f"node exited {node.proc.returncode}: {node.stderr()}"
        time.sleep(0.05)
    raise AssertionError(f"node did not start: {node.stderr()}")


def one_error_line(node) -> str:
    """The node's stderr must be one line and no traceback; returns it."""
    err = node.stderr().strip()
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_descriptors_visible(start_node, dds_peer, ros_domain):
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    node = start_node(ros_domain)
    peer = dds_peer(ros_domain)
    listed = peer.call(ListParameters, f"{NODE}/list_parameters", ListParameters.Request()).result.names
    assert {p.name for p in PARAMS} <= set(listed)
    names = ["phi", "rate_hz", "drive", "qos.inputs", "can.bitrate", "vehicle.mass", "input_timeout"]
    ds = {d.name: d for d in peer.call(DescribeParameters, f"{NODE}/describe_parameters",
                                       DescribeParameters.Request(names=names)).descriptors}
    assert ds["rate_hz"].floating_point_range[0].from_value == 1.0
    assert ds["rate_hz"].floating_point_range[0].to_value == 1000.0
    assert "[Hz]" in ds["rate_hz"].description
    assert "[kg]" in ds["vehicle.mass"].description and "> 0" in ds["vehicle.mass"].additional_constraints
    assert "rear, front, all" in ds["drive"].additional_constraints
    assert ds["qos.inputs"].read_only and not ds["phi"].read_only
    assert ds["can.bitrate"].integer_range[0].from_value == 10000
    assert "[s]" in ds["input_timeout"].description
    assert node.stop() == 0


def test_runtime_refusal_keeps_old_value(start_node, dds_peer, ros_domain):
    from diagnostic_msgs.msg import DiagnosticArray

    node = start_node(ros_domain)
    peer = dds_peer(ros_domain)
    risk = peer.subscribe(DiagnosticArray, "skid_state", 10)  # every cycle (skid_risk: valid ones only)
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", 100)
    cases = [("phi", 5.0, "phi"), ("phi", 0.0, "phi: must be > 0"), ("vehicle.a", 3.0, "vehicle.wheelbase"),
             ("drive", "middle", "rear, front, all"), ("qos.inputs", "reliable", "read-only"),
             ("phi", "high", "")]
    for name, value, reason in cases:
        r = set_param(peer, name, value)
        assert not r.successful, (name, value)
        assert reason in r.reason, r.reason
    assert get_params(peer, ["phi", "vehicle.a", "drive"]) == {"phi": 0.8, "vehicle.a": 1.2, "drive": "rear"}
    assert set_param(peer, "phi", 0.5).successful
    assert set_param(peer, "phi", 1).successful  # an integer for a double is taken as 1.0
    assert get_params(peer, ["phi"]) == {"phi": 1.0}
    # the accepted value reaches the monitor: /diagnostics reports the φ it used
    assert diag.wait_for(lambda ms: ms and {kv.key: kv.value for kv in ms[-1].status[0].values}.get("phi") == "1",
                         timeout=5), [kv for kv in diag.msgs[-1].status[0].values if kv.key == "phi"]
    assert set_param(peer, "rate_hz", 50.0).successful
    n = len(risk)
    assert risk.wait_count(n + 20, timeout=5), "the node stopped publishing after the parameter changes"
    assert node.alive()
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


BAD_START = [
    (["-p", "phi:=5.0"], "phi"),
    (["-p", "drive:=middle"], "drive"),
    (["-p", "vehicle.a:=3.0"], "vehicle.a"),
    (["-p", "bogus:=1"], "bogus"),
    (["-p", "rate_hz:=fast"], "rate_hz"),
]


def test_bad_values_refused_at_startup(start_node, ros_domain):
    nodes = [(start_node(ros_domain, args), word) for args, word in BAD_START]
    # a ROS_DOMAIN_ID the DDS port mapping cannot take: refused before any DDS participant exists
    nodes.append((start_node(300, []), "ROS_DOMAIN_ID=300: must be from 0 to 232"))
    for node, word in nodes:
        assert node.wait(timeout=30) == 2, node.stderr()
        line = one_error_line(node)
        assert line.startswith("skid_monitor: error:") and word in line, line


def test_params_files(start_node, dds_peer, ros_domain, colcon_install, tmp_path):
    partial = tmp_path / "partial.yaml"
    # 1.2e3: a float to rcl, a string to YAML 1.1 (PyYAML); the offline loader must read it as rcl does
    partial.write_text("/**:\n  ros__parameters:\n    phi: 0.3\n    vehicle:\n      mass: 1.2e3\n")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("skid_monitor:\n  ros__parameters: {phi: [\n")
    no_section = tmp_path / "nosection.yaml"
    no_section.write_text("skid_monitor:\n  phi: 0.3\n")
    out_of_range = tmp_path / "range.yaml"
    out_of_range.write_text("skid_monitor:\n  ros__parameters:\n    input_timeout: -1.0\n")
    bad = [(["--params-file", str(tmp_path / "missing.yaml")], "missing.yaml: no such file"),
           (["--params-file", str(bad_yaml)], "bad.yaml: not valid YAML"),
           (["--params-file", str(no_section)], "nosection.yaml"),
           (["--params-file", str(out_of_range)], "input_timeout")]
    failing = [(start_node(ros_domain, args), word) for args, word in bad]

    config = colcon_install.share() / "config" / "skid_monitor.yaml"
    node = start_node(ros_domain, ["--params-file", str(config)])
    peer = dds_peer(ros_domain)
    got = get_params(peer, ["phi", "vehicle.wheelbase", "model.equations"])
    assert got == {"phi": 0.8, "vehicle.wheelbase": 2.5, "model.equations": "corrected"}
    assert node.stop() == 0

    node2 = start_node(ros_domain, ["--params-file", str(partial)])
    assert get_params(peer, ["phi", "vehicle.mass", "rate_hz"]) == {"phi": 0.3, "vehicle.mass": 1200.0,
                                                                    "rate_hz": 100.0}
    offline = load_params_file(partial)  # replay/canlog/fig2 --params: the same values
    assert (offline["phi"], offline["vehicle.mass"], offline["rate_hz"]) == (0.3, 1200.0, 100.0)
    assert node2.stop() == 0

    for p, word in failing:
        assert p.wait(timeout=30) == 2, p.stderr()
        line = one_error_line(p)
        assert word in line, line


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_exits_cleanly(sig, start_node, ros_domain):
    node = start_node(ros_domain)
    wait_started(node)
    time.sleep(0.3)
    assert node.stop(sig) == 0
    assert "Traceback" not in node.stderr() and "Error" not in node.stderr(), node.stderr()


def test_python_dash_m_runs(colcon_install, ros_domain, tmp_path):
    from conftest import die_with_parent, ros_env

    env = ros_env(colcon_install.env, ros_domain, tmp_path / "log")
    proc = subprocess.Popen([sys.executable, "-m", "skid_monitor.ros.node", "--ros-args", "-p", "phi:=9.0"], env=env,
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True, preexec_fn=die_with_parent)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 2 and err.strip().startswith("skid_monitor: error: phi"), err


def test_namespace_moves_all_topics(start_node, dds_peer, ros_domain):
    node = start_node(ros_domain, ["-r", "__ns:=/car1", "-r", "imu:=imu/data"])
    peer = dds_peer(ros_domain)
    wait_started(node)
    deadline = time.monotonic() + 10
    want_subs = ["/car1/wheel_speeds", "/car1/imu/data", "/car1/steering_angle", "/car1/road_friction"]
    want_pubs = ["/car1/skid_risk", "/car1/epsilon_z", "/car1/v_xstab", "/car1/slip_ratio",
                 "/car1/front_slip_angle", "/car1/sideslip_angle", "/diagnostics"]
    while time.monotonic() < deadline:
        subs = [t for t in want_subs if any(i.node_name == "skid_monitor" and i.node_namespace == "/car1"
                                            for i in peer.node.get_subscriptions_info_by_topic(t))]
        pubs = [t for t in want_pubs if peer.node.get_publishers_info_by_topic(t)]
        if subs == want_subs and pubs == want_pubs:
            break
        time.sleep(0.1)
    assert subs == want_subs and pubs == want_pubs, (subs, pubs)
    assert node.stop() == 0


def test_colcon_install_layout(colcon_install):
    """What `ros2 run skid_monitor node` and `--params-file` rely on after `colcon build`."""
    prefix = colcon_install.package_prefix()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "skid_monitor").is_file()
    assert (prefix / "share" / "skid_monitor" / "package.xml").is_file()
    assert (prefix / "share" / "skid_monitor" / "config" / "skid_monitor.yaml").is_file()
    assert colcon_install.executable("node").name == "node"


def test_launch_file_starts_what_colcon_installed(colcon_install):
    """share/skid_monitor/launch/skid_monitor.launch.xml (``ros2 launch`` is not installable here, so
    this checks what the file refers to: the installed executable, the installed default parameters,
    the arguments a user passes)."""
    import xml.etree.ElementTree as ET

    import yaml

    share = colcon_install.share()
    root = ET.parse(share / "launch" / "skid_monitor.launch.xml").getroot()
    args = {a.get("name"): a.get("default") for a in root.iter("arg")}
    inputs = {f"{t}_topic" for t in ("wheel_speeds", "imu", "steering_angle", "vehicle_speed", "road_friction",
                                     "from_can_bus")}  # one remap each (test/unit/test_launch.py)
    assert set(args) == {"params_file", "namespace", "use_sim_time"} | inputs
    assert all(a.get("description") for a in root.iter("arg"))
    (node,) = root.iter("node")
    assert (node.get("pkg"), node.get("name"), node.get("namespace")) == ("skid_monitor", "skid_monitor",
                                                                         "$(var namespace)")
    exe = colcon_install.executable(node.get("exec"))  # lib/skid_monitor/node, as ros2 run/launch find it
    assert exe.parent == colcon_install.package_prefix() / "lib" / "skid_monitor"
    default = Path(args["params_file"].replace("$(find-pkg-share skid_monitor)", str(share)))
    assert default.is_file() and load_params_file(default)["phi"] == 0.8
    # rcl applies a file's `skid_monitor:` entry to /skid_monitor only; the default must hold in any namespace
    assert list(yaml.safe_load(default.read_text(encoding="utf-8"))) == ["/**/skid_monitor"]
    params = [p.attrib for p in node.iter("param")]
    assert params == [{"from": "$(var params_file)"}, {"name": "use_sim_time", "value": "$(var use_sim_time)"}]


def test_qos_override_for_no_topic_warns_once(start_node, ros_domain, tmp_path):
    """INTERFACE.md, "QoS overrides": a ``qos_overrides.*`` name that matches no topic of the node is
    said once in a warning (a typo'd topic would otherwise be silently ignored by rclpy); the ones that
    match are not named."""
    doc = {"/**": {"ros__parameters": {"qos_overrides": {
        "/wheel_speedz": {"subscription": {"reliability": "reliable"}},  # typo: no such topic
        "/wheel_speeds": {"subscription": {"reliability": "reliable"}},
        "/skid_state": {"publisher": {"depth": 100}}}}}}
    path = tmp_path / "qos.yaml"
    path.write_text(yaml.safe_dump(doc))
    node = start_node(ros_domain, ["--params-file", str(path)])
    wait_started(node)
    warnings = [line for line in node.stderr().splitlines() if "qos_overrides for no topic" in line]
    assert len(warnings) == 1 and "[WARN]" in warnings[0], node.stderr()
    assert warnings[0].endswith("(ignored): qos_overrides./wheel_speedz.subscription.reliability"), warnings[0]
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()
