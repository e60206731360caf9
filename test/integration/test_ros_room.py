"""The ROS room's public surface and start-up checks, in-process (no DDS participant is created)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from skid_monitor.core.params import validate
from skid_monitor.errors import UserError


def test_importing_the_package_and_messages_imports_no_ros():
    code = ("import sys, skid_monitor.ros, skid_monitor.ros.msgtypes, skid_monitor.io.messages; "
            "print(sorted(m for m in ('rclpy', 'std_msgs', 'sensor_msgs') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_public_names_resolve():
    import skid_monitor.ros as ros
    from skid_monitor.ros import executor, node, params

    assert ros.SkidMonitorNode is node.SkidMonitorNode and ros.main is node.main
    assert ros.make_executor is executor.make_executor and ros.spin is executor.spin
    assert ros.NodeConfig is params.NodeConfig
    with pytest.raises(AttributeError):
        _ = ros.no_such_name


def test_node_config_is_typed_from_validated_values():
    from skid_monitor.ros.params import NodeConfig

    cfg = NodeConfig.from_params(validate({"rate_hz": 50, "joints.rl": "left_rear", "imu.use_acceleration": False,
                                           "qos.inputs": "reliable"}))
    assert cfg.rate_hz == 50.0 and isinstance(cfg.rate_hz, float)
    assert cfg.joints == ("wheel_fl", "wheel_fr", "left_rear", "wheel_rr")
    assert cfg.use_acceleration is False and cfg.qos_inputs == "reliable" and cfg.can_interface == ""


@pytest.mark.parametrize(("text", "says"), [
    (None, "no such file"),
    ("skid_monitor:\n  ros__parameters: {phi: [\n", "not valid YAML at line 3"),
    ("skid_monitor:\n  phi: 0.3\n", "entry 'phi' must contain ros__parameters"),
    ("- 1\n", "expected a mapping of node names to ros__parameters"),
])
def test_params_file_problems_are_one_line(tmp_path, text, says):
    from skid_monitor.ros.params import check_params_files

    path = tmp_path / "p.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(UserError) as err:
        check_params_files(["node", "--ros-args", "--params-file", str(path)])
    assert str(err.value) == f"cannot load parameters: {path}: {says}"
    ok = tmp_path / "ok.yaml"
    ok.write_text("skid_monitor:\n  ros__parameters:\n    phi: 0.3\n")
    check_params_files(["node", "--ros-args", "--params-file", str(ok), "--", "--params-file", str(path)])


def test_arguments_rcl_refuses_are_one_line(capsys):
    from skid_monitor.ros.node import main

    assert main(["node", "--ros-args", "--foo"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["skid_monitor: error: cannot start: ['--foo']"]
    assert main(["node", "--ros-args", "-p"]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("skid_monitor: error: cannot start: failed to initialize rcl: Couldn't parse trailing -p")
    assert "\n" not in line and "/project/" not in line
