"""``skid-monitor replay``: a simulated drive as samples and as bags (mcap, sqlite3, ROS 1) gives the
same cycles and skid-risk events; broken bags give a clear report, never a traceback."""

from __future__ import annotations

import itertools
import math
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from interface_doc import diagnostics_keys

from skid_monitor.bag.inputbag import as_read_back, write_input_bag
from skid_monitor.bag.replay import replay_bag
from skid_monitor.cli import main
from skid_monitor.core.monitor import run_offline
from skid_monitor.core.params import validate
from skid_monitor.core.result import Level
from skid_monitor.core.samples import Steering, WheelSpeeds
from skid_monitor.io import messages as ros_io
from skid_monitor.io import outputs
from skid_monitor.io.events import events
from skid_monitor.io.table import read_csv

T0 = 1_767_225_600.0


def _key(r) -> tuple:
    """A cycle as comparable values (nan-safe)."""
    def f(x: float) -> object:
        return "nan" if isinstance(x, float) and math.isnan(x) else x
    return (f(r.t), f(r.v_x), f(r.omega_z), f(r.slip_ratio), f(r.front_slip_angle), f(r.epsilon_z),
            f(r.v_xstab), r.skid_risk, r.raw_risk, r.status)


@pytest.fixture(scope="module")
def drive():
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    params = validate(run.params())
    offline = list(run_offline(as_read_back(samples), params))
    assert any(r.skid_risk for r in offline), "the drive must contain a skid-risk event"
    return samples, params, offline


# docs/INTERFACE.md's /diagnostics keys → the cycle's value they carry (the doc's meaning of each name)
_DIAG_FIELD = {"V [m/s]": "v_x", "V_Xstab [m/s]": "v_xstab", "epsilon_z [rad/s^2]": "epsilon_z",
               "omega_z [rad/s]": "omega_z", "S_x": "slip_ratio", "delta1 [rad]": "front_slip_angle",
               "rear slip angle [rad]": "rear_slip_angle", "beta [rad]": "sideslip_angle", "phi": "phi"}


def _same_number(text: str, x: float) -> bool:
    """The key value ``text`` is the number ``x`` (to the 6 significant digits a status shows)."""
    y = float(text)
    return (math.isnan(x) and math.isnan(y)) or y == x or abs(y - x) <= 5e-6 * abs(x)


def _documented_float(r, name: str) -> tuple[bool, float]:
    """(sent, value) of Float64 output ``name`` for cycle ``r`` by INTERFACE.md's "Valid and blind": a valid
    cycle (level OK or WARN) sends the value unless it is nan (not sent); a blind one sends NaN."""
    if r.level not in (Level.OK, Level.WARN):
        return True, math.nan
    x = getattr(r, name)
    return not math.isnan(x), x


def _bag_name(tmp: Path, fmt: str) -> Path:
    return tmp / ("drive.bag" if fmt == "ros1" else f"drive_{fmt}")


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3", "ros1"])
def test_bag_replay_is_identical_to_samples(drive, tmp_path, fmt):
    samples, params, offline = drive
    bag = write_input_bag(_bag_name(tmp_path, fmt), samples, fmt)
    rep = replay_bag(bag, tmp_path / "out", params, keep_results=True, plot=False)
    assert [_key(r) for r in rep.results] == [_key(r) for r in offline]
    assert rep.events == events(offline) and rep.events
    assert not any("decoded_by_rosbags" in line for line in rep.input_lines)  # the direct decoders took all
    rows = read_csv(tmp_path / "out" / "result.csv")
    assert len(rows) == len(offline)
    assert [int(r["skid_risk"]) for r in rows] == [int(r.skid_risk) for r in offline]


def test_output_bag_has_what_the_node_publishes_at_cycle_times(drive, tmp_path):
    from rosbags.highlevel import AnyReader

    samples, params, offline = drive
    bag = write_input_bag(tmp_path / "in", samples, "mcap")
    rep = replay_bag(bag, tmp_path / "out", params, plot=False)
    by_ns = {round(r.t * 1e9): r for r in offline}
    with AnyReader([tmp_path / "out" / "output_bag"]) as reader:
        topics = reader.topics
        assert set(topics) == ({"/" + n for n in ros_io.OUTPUT_TOPICS} | {"/" + n for n in outputs.STAMPED_TOPICS}
                               | {ros_io.DIAGNOSTICS_TOPIC})
        got: dict[str, list] = {t: [] for t in topics}
        for c, t, raw in reader.messages():
            got[c.topic].append((t, reader.deserialize(raw, c.msgtype)))
    # skid_risk every valid cycle; a Float64 output NaN while blind, else only when it has a value (as
    # the node); skid_state and velocity_estimate every cycle, stamped with it
    assert rep.cycles == len(offline)
    assert [(t, m.data) for t, m in got["/skid_risk"]] == [(round(r.t * 1e9), r.skid_risk) for r in offline
                                                           if outputs.is_valid(r)]
    for name in outputs.FLOAT_OUTPUTS:
        want = [(round(r.t * 1e9), repr(float(x))) for r in offline for sent, x in [_documented_float(r, name)]
                if sent]
        assert [(t, repr(m.data)) for t, m in got["/" + name]] == want, name
    # V_Xstab unbounded (no speed in range unstable) is published as +inf, not dropped
    inf_at = [round(r.t * 1e9) for r in offline if math.isinf(r.v_xstab) and r.level == Level.OK]
    assert inf_at and [t for t, m in got["/v_xstab"] if m.data == math.inf] == inf_at
    for topic in ("/skid_state", "/velocity_estimate"):
        assert [(t, m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) for t, m in got[topic]] == [
            (round(r.t * 1e9), round(r.t * 1e9)) for r in offline]
    assert [dict((kv.key, kv.value) for kv in m.status[0].values)["valid"] for _, m in got["/skid_state"]] == [
        "1" if outputs.is_valid(r) else "0" for r in offline]
    # /diagnostics (diagnostics.period 1 s): the first cycle, then 1 s after the last report, or at a
    # level change once 0.1 s have passed since the last report (never faster than 10 Hz)
    diag = got[ros_io.DIAGNOSTICS_TOPIC]
    stamps = [t for t, _ in diag]
    want, last, last_level = [], None, None
    for r in offline:
        ns = round(r.t * 1e9)
        if last is None or ns - last >= 1_000_000_000 - 1000 or (r.level != last_level
                                                                 and ns - last >= 100_000_000 - 1000):
            want.append(ns)
            last, last_level = ns, r.level
    assert stamps == want and len(diag) < len(offline) / 5
    assert min(b - a for a, b in itertools.pairwise(stamps)) >= 100_000_000 - 1000
    # the status: named '<node>: skid risk', the cycle's level, a reason, and the documented key values
    base, estimator, _conditional = diagnostics_keys()
    with_estimator = 0
    for t, arr in diag:
        r = by_ns[t]
        st = arr.status[0]
        assert arr.header.stamp.sec * 1_000_000_000 + arr.header.stamp.nanosec == t
        assert (st.level, st.name) == (int(r.level), "/skid_monitor: skid risk")
        assert st.message and (st.message == r.message or not r.message)
        kv = {k.key: k.value for k in st.values}
        moving = math.isfinite(r.v_x) and r.v_x > 0
        assert [k.key for k in st.values] == base + (estimator if moving else []), r.status
        with_estimator += moving
        assert kv["status"] == r.status and kv["stale inputs"] == ",".join(r.stale)
        assert (kv["skid_risk"], kv["raw_risk"]) == (str(r.skid_risk).lower(), str(r.raw_risk).lower())
        for key, name in _DIAG_FIELD.items():
            assert _same_number(kv[key], getattr(r, name)), (key, kv[key], getattr(r, name))
        for key in estimator if moving else ():
            assert _same_number(kv[key], r.extras[key]), (key, kv[key], r.extras[key])
    assert with_estimator > 0


def test_packed_cdr_is_what_rosbags_serializes():
    from rosbags.typesys import Stores, get_typestore

    from skid_monitor.bag.writer import BOOL_CDR, float64_cdr

    ts = get_typestore(Stores.ROS2_KILTED)
    for x in (0.0, -1.5, 1e300, math.inf):
        assert float64_cdr(x) == bytes(ts.serialize_cdr(ts.types["std_msgs/msg/Float64"](data=x),
                                                        "std_msgs/msg/Float64"))
    for b in (False, True):
        assert BOOL_CDR[b] == bytes(ts.serialize_cdr(ts.types["std_msgs/msg/Bool"](data=b), "std_msgs/msg/Bool"))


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
    # (the bag holds steering only: the other inputs never arrive, exit 1 says so)
    assert main(["replay", str(tmp_path / "two"), "--out", str(tmp_path / "o3"), "--no-plot",
                 "--topic", "steering_angle=/car2/steering_angle"]) == 1
    assert "/car2/steering_angle (steering_angle): read 1, converted 1" in capsys.readouterr().out
    tmap = tmp_path / "map.yaml"
    tmap.write_text("steering_angle: car1/steering_angle\n")
    assert main(["replay", str(tmp_path / "two"), "--out", str(tmp_path / "o4"), "--no-plot",
                 "--topic-map", str(tmap), "--phi", "0.4"]) == 1
    assert "/car1/steering_angle (steering_angle): read 1, converted 1" in capsys.readouterr().out
    assert read_csv(tmp_path / "o4" / "result.csv")[0]["phi"] == "0.4"
    assert main(["replay", str(tmp_path / "two"), "--out", str(tmp_path / "o5"), "--topic", "yaw=/x"]) == 2
    assert "unknown input name(s) in topic mapping: yaw" in capsys.readouterr().err


def test_missing_topic_is_reported_and_inputs_go_stale(drive, tmp_path, capsys):
    samples = drive[0]
    bag = write_input_bag(tmp_path / "nosteer", [s for s in samples if not isinstance(s, Steering)], "sqlite3")
    assert main(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-plot"]) == 1
    out, err = capsys.readouterr()
    assert "problem: steering_angle: no topic 'steering_angle' in the bag (missing)" in out
    assert err == "skid-monitor replay: error: required input(s) never arrived: steering_angle (see inputs above)\n"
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
    assert main(["replay", str(wrong), "--out", str(tmp_path / "o"), "--no-plot"]) == 1  # no steering read
    out = capsys.readouterr().out
    assert ("steering_angle: topic /steering_angle has type std_msgs/msg/Float32, expected "
            "std_msgs/msg/Float64 or sensor_msgs/msg/JointState or autoware_vehicle_msgs/msg/SteeringReport; "
            "skipped 7 message(s)") in out
    assert "stamp_backwards 1" in out


@pytest.mark.parametrize("fmt", ["sqlite3", "ros1"])
def test_truncated_bag_is_one_line(drive, tmp_path, capsys, fmt):
    samples, _, _ = drive
    bag = write_input_bag(_bag_name(tmp_path, fmt), samples, fmt)
    files = [bag] if bag.is_file() else [p for p in bag.iterdir() if p.suffix == ".db3"]
    with open(files[0], "r+b") as f:
        f.truncate(files[0].stat().st_size // 2)
    assert main(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"cannot open bag {bag}" in err and "(truncated or corrupt file)" in err


@pytest.mark.parametrize("compress", [False, True])
def test_truncated_mcap_replays_what_is_left(drive, tmp_path, capsys, compress):
    """A recorder killed mid-write leaves an mcap without its summary: the complete records count."""
    samples, params, offline = drive
    bag = write_input_bag(tmp_path / "cut", samples, "mcap", compress=compress)
    mcap = next(bag.glob("*.mcap"))
    with open(mcap, "r+b") as f:
        f.truncate(mcap.stat().st_size // 3)
    rep = replay_bag(mcap, tmp_path / "o", params, plot=False, keep_results=True)
    assert 0 < rep.cycles < len(offline)
    assert any("the bag ends early (truncated or corrupt)" in line and "cut off after" in line
               for line in rep.input_lines)
    # what was read is replayed exactly as the complete bag would be, up to the cut
    n = rep.cycles - 30  # the last cycles miss the messages that were cut off
    assert [_key(r) for r in rep.results[:n]] == [_key(r) for r in offline[:n]]
    assert main(["replay", str(mcap), "--out", str(tmp_path / "o2"), "--no-plot"]) == 0
    assert "read stopped" in capsys.readouterr().out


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
    for rate in ("2", "0"):  # 0 too: a value given, not an option left out
        assert main(["replay", str(tmp_path / "other"), "--out", str(tmp_path / "o"), "--rate", rate]) == 2
        assert capsys.readouterr().err.strip() == "skid-monitor replay: error: --rate: only with --live"


@pytest.mark.parametrize("command", ["replay", "demo", "canlog", "fig2"])
def test_unwritable_output_is_one_line(tmp_path, capsys, command):
    """An --out that cannot be a directory, or an output file that cannot be written, is one line."""
    from skid_monitor.cli.demo import SAMPLE_BAG

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    log = tmp_path / "x.log"  # canlog checks its logs before the output directory
    log.write_text("(1.000000) can0 123#00\n")
    inputs = {"replay": [str(SAMPLE_BAG)], "demo": ["--offline"], "fig2": [],
              "canlog": [str(log), "--profile", "toyota"]}[command]
    assert main([command, *inputs, "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"skid-monitor {command}: error: cannot create the output directory {blocker / 'out'}: " \
                      "Not a directory", err
    assert not any("Traceback" in line for line in err)
    if command == "replay":  # the directory exists, but a file in it cannot be written
        (tmp_path / "o" / "result.csv").mkdir(parents=True)
        assert main([command, *inputs, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"skid-monitor replay: error: {tmp_path / 'o' / 'result.csv'}: Is a directory"], err
        if Path("/dev/full").exists():  # a full disk: the buffered write fails without naming its file
            (tmp_path / "full").mkdir()
            (tmp_path / "full" / "result.csv").symlink_to("/dev/full")
            assert main([command, *inputs, "--out", str(tmp_path / "full")]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert err == ["skid-monitor replay: error: writing the outputs: No space left on device"], err


def test_interrupt_keeps_csv_and_bag_valid(drive, tmp_path):
    from rosbags.highlevel import AnyReader

    samples, params, _ = drive
    bag = write_input_bag(tmp_path / "in", samples, "mcap")
    seen = []

    def stop_after_100(r):
        seen.append(r)
        if len(seen) == 100:
            raise KeyboardInterrupt

    rep = replay_bag(bag, tmp_path / "out", params, on_result=stop_after_100)
    assert rep.interrupted and rep.cycles == 100
    assert not (tmp_path / "out" / "timeline.png").exists()
    assert any(line.startswith("timeline not drawn: interrupted") for line in rep.lines())
    assert len(read_csv(tmp_path / "out" / "result.csv")) == 100
    with AnyReader([tmp_path / "out" / "output_bag"]) as reader:
        assert reader.topics["/skid_risk"].msgcount == 100
    assert any("interrupted" in line for line in rep.lines())


@pytest.mark.parametrize("frame", ["", "a", "imu_link", "base_link_long_7"])
def test_direct_cdr_decoders_match_rosbags(frame):
    """The replay's direct decoders read the same values as rosbags, whatever the string alignment."""
    import numpy as np
    from rosbags.typesys import Stores, get_typestore

    from skid_monitor.io.cdr import decode_float64, decode_imu, decode_joint_state

    ts = get_typestore(Stores.ROS2_KILTED)
    T = ts.types
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1767225600, nanosec=123456789),
                                   frame_id=frame)
    V3 = T["geometry_msgs/msg/Vector3"]
    cov = np.arange(9, dtype=np.float64) + 0.5
    imu = T["sensor_msgs/msg/Imu"](
        header=hdr, orientation=T["geometry_msgs/msg/Quaternion"](x=0.1, y=0.2, z=0.3, w=0.9),
        orientation_covariance=cov * 3, angular_velocity=V3(x=1.0, y=2.0, z=-0.37), angular_velocity_covariance=-cov,
        linear_acceleration=V3(x=4.5, y=-6.25, z=9.81), linear_acceleration_covariance=cov * 7)
    m = decode_imu(bytes(ts.serialize_cdr(imu, "sensor_msgs/msg/Imu")))
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1767225600, 123456789)
    assert (m.angular_velocity.z, m.angular_velocity_covariance[0]) == (-0.37, -0.5)
    assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration_covariance[0]) == (4.5, -6.25, 3.5)
    for names in ([], ["w"], ["wheel_fl", "wheel_fr", "x", "wheel_rl_longer_name", "wheel_rr"]):
        vel = np.linspace(-3.0, 7.0, len(names))
        js = T["sensor_msgs/msg/JointState"](header=hdr, name=names, position=np.ones(len(names)) * 2,
                                             velocity=vel, effort=np.zeros(0))
        m = decode_joint_state(bytes(ts.serialize_cdr(js, "sensor_msgs/msg/JointState")))
        assert m.name == names and list(m.velocity) == list(vel)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1767225600, 123456789)
    f = T["std_msgs/msg/Float64"](data=-0.0123)
    assert decode_float64(bytes(ts.serialize_cdr(f, "std_msgs/msg/Float64"))).data == -0.0123


def test_direct_cdr_decoders_equal_rosbags_deserializer_on_the_bundled_drive():
    """Every input message of the bundled drive read by the direct decoders (``io.cdr``) and by
    rosbags' ``deserialize_cdr``: the same fields, and the reader gives the same samples and counts."""
    from rosbags.highlevel import AnyReader

    import skid_monitor
    from skid_monitor.bag.reader import BagInput
    from skid_monitor.io.cdr import DECODERS
    from skid_monitor.io.param_files import load_params_file

    data = Path(skid_monitor.__file__).parent / "data"
    bag, params = data / "sample_drive.mcap", load_params_file(data / "sample_drive.yaml")
    fields = {"sensor_msgs/msg/Imu": lambda m: [float(x) for x in (
                  m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z, m.angular_velocity_covariance[0],
                  m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z,
                  m.linear_acceleration_covariance[0])],
              "sensor_msgs/msg/JointState": lambda m: (list(m.name), [float(v) for v in m.velocity]),
              "std_msgs/msg/Float64": lambda m: [float(m.data)]}
    checked = dict.fromkeys(DECODERS, 0)
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            decode = DECODERS.get(conn.msgtype)
            if decode is None:
                continue
            ours, ref = decode(raw), reader.deserialize(raw, conn.msgtype)
            if hasattr(ref, "header"):
                assert (ours.header.stamp.sec, ours.header.stamp.nanosec) == (ref.header.stamp.sec,
                                                                             ref.header.stamp.nanosec)
            assert repr(fields[conn.msgtype](ours)) == repr(fields[conn.msgtype](ref))
            checked[conn.msgtype] += 1
    assert all(n > 100 for n in checked.values()), checked
    got = {}
    for fast in (True, False):
        with BagInput(bag, params, fast=fast) as source:
            got[fast] = ([repr(s) for s in source.samples()], source.counts().as_dict())
    assert got[True] == got[False] and len(got[True][0]) > 5000
