"""``skid-monitor demo``: the bundled drive, offline and live through the installed node."""

from __future__ import annotations

import subprocess
import sys

import pytest

from skid_monitor.cli import main
from skid_monitor.cli.demo import SAMPLE_BAG, SAMPLE_PARAMS


def test_bundled_drive_is_small_and_has_the_inputs():
    from rosbags.highlevel import AnyReader

    assert SAMPLE_BAG.stat().st_size < 1_000_000
    with AnyReader([SAMPLE_BAG]) as reader:
        topics = {t: i.msgcount for t, i in reader.topics.items()}
        seconds = reader.duration * 1e-9
    assert set(topics) == {"/wheel_speeds", "/imu", "/steering_angle", "/road_friction"}
    assert 20 <= seconds <= 30
    assert abs(topics["/wheel_speeds"] / seconds - 50) < 1 and abs(topics["/imu"] / seconds - 100) < 1
    assert "ros__parameters" in SAMPLE_PARAMS.read_text()


def test_demo_offline(tmp_path, capsys):
    assert main(["demo", "--offline", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "demo: offline (the node is not started: --offline)" in out
    assert "1 skid-risk event(s):" in out
    for name in ("result.csv", "timeline.png", "output_bag"):
        assert (tmp_path / name).exists()
        assert f"{tmp_path / name}" in out


@pytest.mark.parametrize(("option", "value"), [("--rate", "0"), ("--rate", "-2"), ("--timeout", "0"),
                                             ("--timeout", "-1"), ("--timeout", "nan")])
def test_demo_refuses_a_rate_or_timeout_not_above_0_in_one_line(option, value, tmp_path, capsys):
    """Exit 2 and one line naming the option, before anything is started or written."""
    assert main(["demo", option, value, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{option} must be > 0" in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.dds
def test_demo_live_through_installed_node(colcon_install, ros_domain, tmp_path):
    # the installed package (PYTHONPATH from install/setup.sh), as after `source install/setup.sh`
    env = dict(colcon_install.env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    code = "import sys; from skid_monitor.cli import main; sys.exit(main())"
    done = subprocess.run([sys.executable, "-c", code, "demo", "--out", str(tmp_path), "--domain", str(ros_domain),
                           "--rate", "4"], env=env, capture_output=True, text=True, timeout=90, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout
    assert "demo: live: installed node" in out, out
    assert "node stopped cleanly" in out
    assert "live and offline agree: 1 event(s)" in out, out
    assert (tmp_path / "live_outputs" / "metadata.yaml").exists() and (tmp_path / "timeline.png").exists()
    # its wall time is a figure, not a check: benchmarks/node.py ("demo --rate 4, wall time")
    # the demo's node process is gone
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.splitlines()
    assert not [line for line in ps if str(colcon_install.prefix) in line and "sample_drive.yaml" in line]
