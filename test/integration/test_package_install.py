"""The package as a ROS 2 user installs it: the installed share/ directory (colcon build), the
Foxglove layout against the topics an output bag really has, and a command without its optional
package (a subprocess). The declared imports: test/unit/test_package.py.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
PACKAGE = "skid_monitor"
LAYOUT = REPO / "config" / "foxglove_layout.json"


def test_a_command_without_its_optional_package_says_which_extra_installs_it(tmp_path):
    """`scenarios` where vehiclemodels is missing: one line naming the extra, exit 2, no traceback."""
    code = ("import sys; sys.modules['vehiclemodels'] = None\n"
            "from skid_monitor.cli import main\n"
            "sys.exit(main(['scenarios', '--only', 'straight*', '--jobs', '1']))")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "skid-monitor scenarios: error: needs vehiclemodels, which is not installed: pip install '.[sim]' "
        "in the checkout (setup.py's extra 'sim')"]


def _layout_paths(layout: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(panel, topic, field path) of every message path in the layout's panels: plot paths and the
    single ``path`` / ``topicPath`` / ``topicToRender`` (e.g. '/skid_state.status[0].level')."""
    out = []
    for panel, config in layout["configById"].items():
        paths = [p["value"] for p in config.get("paths", [])]
        paths += [config[k] for k in ("path", "topicPath", "topicToRender") if k in config]
        for p in paths:
            m = re.fullmatch(r"(/[A-Za-z0-9_/]*[A-Za-z0-9_])((?:\.[A-Za-z_]\w*(?:\[\d+\])?)*)", p)
            assert m, f"{panel}: not a message path this test reads: {p!r}"
            out.append((panel, m.group(1), m.group(2)))
    return out


def _resolve(msg: Any, fields: str) -> Any:
    """``msg`` followed along '.a.b[0].c'."""
    for part in filter(None, fields.split(".")):
        name, _, index = part.partition("[")
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index.rstrip("]"))]
    return msg


def _leaves(tree: Any) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert set(tree) >= {"first", "second", "direction"} and tree["direction"] in ("row", "column"), tree
    return _leaves(tree["first"]) + _leaves(tree["second"])


def test_foxglove_layout_shows_every_topic_a_replay_writes_and_nothing_else(tmp_path, capsys):
    """The layout: valid JSON, every panel placed once; its topics are exactly those of the output
    bag `skid-monitor replay` writes for the sample drive, and each message path resolves on a
    message of that bag (a number where a plot or an indicator reads it)."""
    from rosbags.highlevel import AnyReader

    from skid_monitor.cli import main

    layout = json.loads(LAYOUT.read_text())
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(set(leaves)) == len(leaves)
    assert {"Plot", "Indicator", "DiagnosticSummary"} <= {panel.split("!")[0] for panel in leaves}
    paths = _layout_paths(layout)
    data = REPO / PACKAGE / "data"
    rc = main(["replay", str(data / "sample_drive.mcap"), "--params", str(data / "sample_drive.yaml"),
               "--out", str(tmp_path), "--no-plot"])
    assert rc == 0, capsys.readouterr()
    last: dict[str, Any] = {}
    with AnyReader([tmp_path / "output_bag"]) as reader:
        written = {c.topic for c in reader.connections if c.msgcount > 0}
        for conn, _, raw in reader.messages():
            last[conn.topic] = reader.deserialize(raw, conn.msgtype)
    shown = {topic for _, topic, _ in paths}
    assert shown <= written, f"the layout names topics the output bag does not have: {sorted(shown - written)}"
    assert written <= shown, f"output topics the layout does not show: {sorted(written - shown)}"
    for panel, topic, fields in paths:
        value = _resolve(last[topic], fields)
        if panel.startswith(("Plot!", "Indicator!")):
            assert isinstance(value, bool | int | float), f"{panel}: {topic}{fields} is {value!r}"
    plot_paths = [p for c in layout["configById"].values() for p in c.get("paths", [])]
    for p in plot_paths:  # a header stamp only where the message has a header
        if p["timestampMethod"] == "headerStamp":
            assert hasattr(last[p["value"].split(".")[0]], "header"), p
    plotted = {p["value"] for p in plot_paths}
    assert {"/epsilon_z.data", "/v_xstab.data", "/sideslip_angle.data", "/slip_ratio.data"} <= plotted


def test_colcon_install_has_the_bag_config_launch_file_layout_and_package_xml(colcon_install):
    """share/skid_monitor after `colcon build`: what `ros2 bag play --clock`, `ros2 launch` and
    Foxglove are pointed at by the README, identical to the sources."""
    share = colcon_install.share()
    files = {
        "package.xml": REPO / "package.xml",
        "config/skid_monitor.yaml": REPO / "config" / "skid_monitor.yaml",
        "config/foxglove_layout.json": LAYOUT,
        "launch/skid_monitor.launch.xml": REPO / "launch" / "skid_monitor.launch.xml",
        "data/sample_drive.mcap": REPO / PACKAGE / "data" / "sample_drive.mcap",
        "data/sample_drive.yaml": REPO / PACKAGE / "data" / "sample_drive.yaml",
    }
    missing = [name for name in files if not (share / name).is_file()]
    assert not missing, f"not installed under {share}: {missing}"
    differ = [name for name, src in files.items() if (share / name).read_bytes() != src.read_bytes()]
    assert not differ, differ
    from rosbags.highlevel import AnyReader

    with AnyReader([share / "data" / "sample_drive.mcap"]) as reader:  # a bag player opens it alone
        topics = {c.topic for c in reader.connections}
    assert {"/wheel_speeds", "/imu", "/steering_angle"} <= topics
