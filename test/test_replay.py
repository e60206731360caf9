"""``skid-monitor replay``: a simulated drive as samples and as bags (mcap, sqlite3, ROS 1) gives the
same cycles and skid-risk events; broken bags give a clear report, never a traceback."""

from __future__ import annotations

import math
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from skid_monitor import ros_io
from skid_monitor.bag.inputbag import as_read_back, write_input_bag
from skid_monitor.bag.replay import replay_bag
from skid_monitor.cli import main
from skid_monitor.monitor import run_offline
from skid_monitor.params import validate
from skid_monitor.results import events, read_csv
from skid_monitor.samples import Steering, WheelSpeeds

T0 = 1_767_225_600.0


def _key(r) -> tuple:
    """A cycle as comparable values (nan-safe)."""
    def f(x: float) -> object:
        return "nan" if isinstance(x, float) and math.isnan(x) else x
    return (f(r.t), f(r.v_x), f(r.omega_z), f(r.slip_ratio), f(r.front_slip_angle), f(r.epsilon_z),
            f(r.v_xstab), r.skid_risk, r.raw_risk, r.status)


@pytest.fixture(scope="module")
def drive():
    from skid_monitor import sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    params = validate(run.params())
    offline = list(run_offline(as_read_back(samples), params))
    assert any(r.skid_risk for r in offline), "the drive must contain a skid-risk event"
    return samples, params, offline


def _bag_name(tmp: Path, fmt: str) -> Path:
    return tmp / ("drive.bag" if fmt == "ros1" else f"drive_{fmt}")


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3", "ros1"])
def test_bag_replay_is_identical_to_samples(drive, tmp_path, fmt):
    samples, params, offline = drive
    bag = write_input_bag(_bag_name(tmp_path, fmt), samples, fmt)
    rep = replay_bag(bag, tmp_path / "out", params, keep_results=True, plot=False)
    assert [_key(r) for r in rep.results] == [_key(r) for r in offline]
    assert rep.events == events(offline) and rep.events
    rows = read_csv(tmp_path / "out" / "result.csv")
    assert len(rows) == len(offline)
    assert [int(r["skid_risk"]) for r in rows] == [int(r.skid_risk) for r in offline]


def test_output_bag_has_outputs_and_diagnostics_at_cycle_times(drive, tmp_path):
    from rosbags.highlevel import AnyReader

    samples, params, offline = drive
    bag = write_input_bag(tmp_path / "in", samples, "mcap")
    rep = replay_bag(bag, tmp_path / "out", params, plot=False)
    with AnyReader([tmp_path / "out" / "output_bag"]) as reader:
        topics = reader.topics
        assert set(topics) == {"/" + n for n in ros_io.OUTPUT_TOPICS} | {ros_io.DIAGNOSTICS_TOPIC}
        assert all(info.msgcount == rep.cycles for info in topics.values())
        risk = [(t, reader.deserialize(raw, c.msgtype).data) for c, t, raw in reader.messages()
                if c.topic == "/skid_risk"]
        diag = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()
                if c.topic == ros_io.DIAGNOSTICS_TOPIC]
    assert [t for t, _ in risk] == [round(r.t * 1e9) for r in offline]
    assert [v for _, v in risk] == [r.skid_risk for r in offline]
    i = next(k for k, r in enumerate(offline) if r.skid_risk)
    st = diag[i][1].status[0]
    assert st.name == ros_io.DIAGNOSTIC_NAME and st.message == ros_io.diagnostic_message(offline[i])
    assert [(kv.key, kv.value) for kv in st.values] == ros_io.diagnostic_values(offline[i])


def test_cli_prints_events_and_accounting(drive, tmp_path, capsys):
    samples, params, offline = drive
    bag = write_input_bag(tmp_path / "in", samples, "mcap")
    yaml = tmp_path / "p.yaml"
    body = "\n".join(f"    {k}: {v!r}" if not isinstance(v, str) else f"    {k}: {v}"
                     for k, v in params.items() if k.startswith(("vehicle.", "phi", "drive")))
    yaml.write_text("skid_monitor:\n  ros__parameters:\n" + body + "\n")
    assert main(["replay", str(bag), "--out", str(tmp_path / "o"), "--params", str(yaml), "--no-plot"]) == 0
    out = capsys.readouterr().out
    n = len(events(offline))
    assert f"{n} skid-risk event(s)" in out
    n_wheels = sum(isinstance(s, WheelSpeeds) for s in samples)
    assert f"/wheel_speeds (wheel_speeds): read {n_wheels}, converted {n_wheels}" in out
    assert "wrote result table" in out and "wrote output bag" in out


def test_namespaced_topics_and_remapping(drive, tmp_path, capsys):
    samples, params, offline = drive
    bag = write_input_bag(tmp_path / "ns", samples, "mcap", namespace="car1")
    rep = replay_bag(bag, tmp_path / "o1", params, plot=False, write_bag=False, keep_results=True)
    assert rep.events == events(offline)
    # two cars in one bag: the replay must be told which one
    other = write_input_bag(tmp_path / "two", samples[:50], "mcap", namespace="car2")
    shutil.rmtree(other)
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    with Writer(tmp_path / "two", version=9) as w:
        for car in ("car1", "car2"):
            c = w.add_connection(f"/{car}/steering_angle", "std_msgs/msg/Float64", typestore=ts)
            w.write(c, int(T0 * 1e9), ts.serialize_cdr(ts.types["std_msgs/msg/Float64"](data=0.0),
                                                       "std_msgs/msg/Float64"))
    assert main(["replay", str(tmp_path / "two"), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert "several bag topics match input 'steering_angle'" in err and "--topic" in err
    assert len(err.strip().splitlines()) == 1
    assert main(["replay", str(tmp_path / "two"), "--out", str(tmp_path / "o3"), "--no-plot",
                 "--topic", "steering_angle=/car2/steering_angle"]) == 0
    assert "/car2/steering_angle (steering_angle): read 1, converted 1" in capsys.readouterr().out


def test_missing_topic_is_reported_and_inputs_go_stale(drive, tmp_path, capsys):
    samples = drive[0]
    bag = write_input_bag(tmp_path / "nosteer", [s for s in samples if not isinstance(s, Steering)], "sqlite3")
    assert main(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "problem: steering_angle: no topic 'steering_angle' in the bag (missing)" in out
    rows = read_csv(tmp_path / "o" / "result.csv")
    assert rows and all(r["skid_risk"] == "0" for r in rows)
    assert {r["status"] for r in rows} <= {"stale", "no_data"}


def test_wrong_type_and_backwards_stamps_are_counted(drive, tmp_path, capsys):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    samples = drive[0]
    bag = write_input_bag(tmp_path / "b", [s for s in samples if not isinstance(s, Steering)], "mcap")
    # copy it, with the payloads of imu messages 100 and 101 swapped (record times stay in order,
    # so one header stamp goes backwards), and a steering_angle topic of the wrong type (Float32)
    ts = get_typestore(Stores.ROS2_KILTED)
    wrong = tmp_path / "wrong"
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader, Writer(wrong, version=9) as w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts) for c in reader.connections}
        msgs = list(reader.messages())
        imu = [i for i, (c, _, _) in enumerate(msgs) if c.topic == "/imu"]
        a, b = imu[100], imu[101]
        msgs[a], msgs[b] = (msgs[a][0], msgs[a][1], msgs[b][2]), (msgs[b][0], msgs[b][1], msgs[a][2])
        for c, t, raw in msgs:
            w.write(conns[c.id], t, raw)
        c32 = w.add_connection("/steering_angle", "std_msgs/msg/Float32", typestore=ts)
        for k in range(7):
            w.write(c32, int((T0 + k * 0.01) * 1e9),
                    ts.serialize_cdr(ts.types["std_msgs/msg/Float32"](data=0.0), "std_msgs/msg/Float32"))
    assert main(["replay", str(wrong), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert ("steering_angle: topic /steering_angle has type std_msgs/msg/Float32, expected "
            "std_msgs/msg/Float64; skipped 7 message(s)") in out
    assert "stamp_backwards 1" in out


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3", "ros1"])
def test_truncated_bag_is_one_line(drive, tmp_path, capsys, fmt):
    samples, _, _ = drive
    bag = write_input_bag(_bag_name(tmp_path, fmt), samples, fmt)
    files = [bag] if bag.is_file() else [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    size = files[0].stat().st_size
    with open(files[0], "r+b") as f:
        f.truncate(size // 2)
    code = main(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-plot"])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if code != 0:  # could not be opened: one clear line
        assert code == 2 and len(captured.err.strip().splitlines()) == 1
        assert str(bag) in captured.err
    else:  # what was readable was replayed and the truncation is reported
        assert "truncated" in captured.out


def test_empty_bag_and_no_input_topics_are_one_line(tmp_path, capsys):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    with Writer(tmp_path / "empty", version=9) as w:
        w.add_connection("/wheel_speeds", "sensor_msgs/msg/JointState", typestore=ts)
    assert main(["replay", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("contains no messages") and len(err.splitlines()) == 1
    with Writer(tmp_path / "other", version=9) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/Float64", typestore=ts)
        w.write(c, 1, ts.serialize_cdr(ts.types["std_msgs/msg/Float64"](data=1.0), "std_msgs/msg/Float64"))
    assert main(["replay", str(tmp_path / "other"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "has none of the input topics" in err and "/chatter" in err and len(err.splitlines()) == 1
    assert main(["replay", str(tmp_path / "nothere"), "--out", str(tmp_path / "o")]) == 2
    assert "bag not found" in capsys.readouterr().err


def test_interrupt_keeps_csv_and_bag_valid(drive, tmp_path):
    from rosbags.highlevel import AnyReader

    samples, params, _ = drive
    bag = write_input_bag(tmp_path / "in", samples, "mcap")
    seen = []

    def stop_after_100(r):
        seen.append(r)
        if len(seen) == 100:
            raise KeyboardInterrupt

    rep = replay_bag(bag, tmp_path / "out", params, plot=False, on_result=stop_after_100)
    assert rep.interrupted and rep.cycles == 100
    assert len(read_csv(tmp_path / "out" / "result.csv")) == 100
    with AnyReader([tmp_path / "out" / "output_bag"]) as reader:
        assert reader.topics["/skid_risk"].msgcount == 100
    assert any("interrupted" in line for line in rep.lines())
