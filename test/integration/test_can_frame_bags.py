"""Raw CAN in rosbags (``can_msgs/msg/Frame`` on /from_can_bus, as ros2_socketcan records it): the same
frames as a candump log and as a bag give the same accounting, cycles, v_x and skid flags, through
``canlog BAG`` and ``replay BAG --profile`` alike; the real RAV4 drive too (skipped when absent)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import can
import pytest

from skid_monitor.can.config import resolve
from skid_monitor.can.frames import FRAME_MSG, frame_time, frame_to_message, frame_typestore, write_frame_bag
from skid_monitor.can.logs import FrameBagReader, RosbagsFrameReader, read_samples, reader_for
from skid_monitor.can.offline import process_log
from skid_monitor.cli import main
from skid_monitor.io.table import read_csv
from skid_monitor.sim.can_drive import simulated_drive

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "toyota_rav4_2020_city_drive.log"


def _key(r) -> tuple:
    return tuple("nan" if isinstance(x, float) and math.isnan(x) else x
                 for x in (r.t, r.v_x, r.omega_z, r.slip_ratio, r.rear_slip_angle, r.epsilon_z, r.v_xstab,
                           r.skid_risk, r.raw_risk, r.status))


def _same_run(a, b) -> None:
    """Cycle by cycle the same times, v_x, slip, flags and statuses (bit for bit: the bag's integer-ns
    stamps give back the log's float times), and the same frame accounting and events."""
    assert len(a.results) == len(b.results) > 100
    assert [_key(r) for r in a.results] == [_key(r) for r in b.results]
    assert a.accounting.as_dict() == b.accounting.as_dict() and a.events == b.events


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A simulated power oversteer on the BMW profile as a candump log (with other traffic, a remote
    frame, an error frame and a short frame of a mapped id) and the same frames read back from it."""
    d = tmp_path_factory.mktemp("framebag")
    _, _, frames = simulated_drive("bmw_e9x", seed=3, traffic_hz=200.0)
    t = frames[100].timestamp
    odd = [can.Message(timestamp=t + 1e-4, arbitration_id=0xCE, is_remote_frame=True, is_extended_id=False),
           can.Message(timestamp=t + 2e-4, arbitration_id=0, is_error_frame=True, dlc=0),
           can.Message(timestamp=t + 3e-4, arbitration_id=0xCE, data=b"\1\2\3\4", is_extended_id=False)]
    log = d / "drive.log"
    with can.Logger(str(log)) as w:
        for m in sorted(frames + odd, key=lambda m: m.timestamp):
            w.on_message_received(m)
    with can.LogReader(str(log)) as r:
        read_back = list(r)  # the log's own stamps (µs), so that both hold the same frames
    return d, log, read_back


def test_frame_to_message_counts_error_and_remote_frames_and_takes_dlc_bytes():
    """A duck-typed Frame (as rclpy or rosbags gives it): data[:dlc]; error and RTR frames are counted,
    never decoded; a zero stamp takes the receive time."""
    setup = resolve(profile="bmw_e9x")
    dec = setup.decoder()

    def frame(**kw):
        f = dict(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0)), id=0xCE, is_rtr=False,
                 is_extended=False, is_error=False, dlc=8, data=[0] * 8)
        f.update(kw)
        return SimpleNamespace(**f)

    short = frame(dlc=3, data=[1, 2, 3, 4, 5, 6, 7, 8])
    assert frame_to_message(short, 1.0).data == b"\1\2\3" and frame_time(short, 7.5) == 7.5
    stamped = frame(header=SimpleNamespace(stamp=SimpleNamespace(sec=12, nanosec=500_000_000)))
    assert frame_time(stamped, 7.5) == 12.5
    for f in (short, frame(is_rtr=True), frame(is_error=True), frame(), frame(id=0x7A0)):
        dec.message(frame_to_message(f, 1.0))
    acc = dec.finish()
    assert (acc.read, acc.decoded, acc.ignored, acc.remote_frames, acc.error_frames) == (5, 1, 1, 1, 1)
    assert acc.rejected == {"length": 1} and acc.balanced()


def test_the_type_is_registered_from_its_definition():
    ts = frame_typestore()
    names = [name for name, _ in ts.fielddefs["can_msgs/msg/Frame"][1]]
    assert names == ["header", "id", "is_rtr", "is_extended", "is_error", "dlc", "data"]
    assert FRAME_MSG.splitlines()[-1] == "uint8[8] data"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_bag_reader_equals_its_rosbags_reference_and_zero_stamps_take_record_time(sim, tmp_path, storage):
    _, _, frames = sim
    setup = resolve(profile="bmw_e9x", overrides={"steering_ratio": 16.0})
    name = "f.bag" if storage == "ros1" else "f"
    bag = write_frame_bag(tmp_path / name, frames, storage)
    zero = write_frame_bag(tmp_path / f"zero_{name}", frames, storage, stamped=False)
    assert reader_for(bag) is FrameBagReader and reader_for(bag, fast=False) is RosbagsFrameReader
    decs = [setup.decoder() for _ in range(3)]
    fast = list(read_samples(bag, decs[0]))
    ref = list(read_samples(bag, decs[1], fast=False))
    unstamped = list(read_samples(zero, decs[2]))
    assert fast == ref == unstamped and len(fast) > 1000
    assert decs[0].acc.as_dict() == decs[1].acc.as_dict()
    assert decs[2].acc.notes == [f"/from_can_bus: {len(frames)} frame(s) with a zero header stamp: "
                                 "stamped with the bag's record time"]


def test_simulated_skid_is_flagged_alike_from_the_log_and_the_frame_bag(sim, capsys):
    """End to end: ``canlog LOG`` and ``canlog BAG`` and ``replay BAG --profile``: same accounting (the
    remote, error and short frame included), same cycles and flags, and the skid is flagged."""
    d, log, frames = sim
    bag = write_frame_bag(d / "drive_bag", frames, "mcap")
    setup = resolve(profile="bmw_e9x")
    from_log, from_bag = process_log(log, setup), process_log(bag, setup)
    _same_run(from_log, from_bag)
    acc = from_bag.accounting
    assert acc.remote_frames == 1 and acc.error_frames == 1 and acc.rejected == {"length": 1} and acc.ignored > 900
    assert from_bag.events and any(r.skid_risk for r in from_bag.results)

    assert main(["canlog", str(log), str(bag), "--profile", "bmw_e9x", "--out", str(d / "c")]) == 0
    assert main(["replay", str(bag), "--profile", "bmw_e9x", "--out", str(d / "r")]) == 0
    out = capsys.readouterr().out
    assert out.count("skid-risk event") >= 3
    csv_log, csv_bag, csv_replay = (read_csv(p) for p in (d / "c" / "drive.csv", d / "c" / "drive_bag.csv",
                                                          d / "r" / "drive_bag.csv"))
    assert csv_bag == csv_replay and len(csv_log) == len(csv_bag)
    flags = [r["skid_risk"] for r in csv_bag]
    assert [r["skid_risk"] for r in csv_log] == flags and "1" in flags
    summary = json.loads((d / "r" / "drive_bag.summary.json").read_text())
    assert summary["accounting"]["error_frames"] == 1 and summary["events"]
    assert (d / "r" / "output_bag" / "metadata.yaml").is_file()  # the replay's output bag as well


def test_frame_topic_choice_and_mistakes_are_one_line(sim, tmp_path, capsys):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer

    _, _, frames = sim
    part = frames[:300]
    one = write_frame_bag(tmp_path / "one", part, "mcap", topic="/vehicle/can0")
    bag = tmp_path / "two"  # the same frames on two Frame topics, and a Float64 topic
    ts = frame_typestore()
    with Writer(bag, version=9) as w, AnyReader([one]) as r:
        conns = [w.add_connection(t, "can_msgs/msg/Frame", typestore=ts) for t in ("/can0", "/can1")]
        f64 = w.add_connection("/speed", "std_msgs/msg/Float64", typestore=ts)
        for _, t_ns, raw in r.messages():
            w.write(conns[0], t_ns, raw)
            w.write(conns[1], t_ns, raw)
        w.write(f64, r.end_time, ts.serialize_cdr(ts.types["std_msgs/msg/Float64"](data=1.0), "std_msgs/msg/Float64"))
    setup = resolve(profile="bmw_e9x")
    # the bag's one Frame topic is taken without naming it
    assert process_log(one, setup).accounting.read == len(part)
    cases = [
        (["canlog", str(bag), "--profile", "bmw_e9x"], "several can_msgs/msg/Frame topics (/can0, /can1); choose one "
                                                       "with --can-topic /can0"),
        (["canlog", str(bag), "--profile", "bmw_e9x", "--can-topic", "/can2"], "no topic /can2 in the bag"),
        (["canlog", str(bag), "--profile", "bmw_e9x", "--can-topic", "speed"],
         "topic /speed has type std_msgs/msg/Float64"),
        (["replay", str(bag), "--profile", "bmw_e9x", "--topic", "imu=/x"], "--topic, --topic-map: not with --profile"),
        (["replay", str(bag), "--can-topic", "/can0"], "--can-topic: only with --profile"),
        (["replay", str(bag), "--profile", "bmw_e9x", "--live"], "--profile: only without --live"),
        (["replay", str(bag)], "/can0, /can1 is raw CAN: decode it with --profile NAME"),
        (["canlog", str(tmp_path / "nothere.mcap"), "--profile", "bmw_e9x"], "log file not found"),
    ]
    for argv, match in cases:
        assert main([*argv, "--out", str(tmp_path / "o")]) == 2, argv
        err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning: ")]
        assert len(err) == 1 and match in err[0] and "Traceback" not in err[0], (argv, err)
    assert main(["canlog", str(bag), "--profile", "bmw_e9x", "--can-topic", "can1", "--out", str(tmp_path / "o")]) == 0
    assert "frames read 300:" in capsys.readouterr().out


@pytest.fixture(scope="module")
def real():
    if not REAL.is_file():
        pytest.skip("the real RAV4 log is not present")
    setup = resolve(profile="toyota")
    with can.LogReader(str(REAL)) as r:
        frames = list(r)
    return setup, frames, process_log(REAL, setup)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_real_rav4_log_as_a_frame_bag_gives_the_log_s_cycles_v_x_and_flags(real, tmp_path, storage):
    setup, frames, from_log = real
    from_bag = process_log(write_frame_bag(tmp_path / "rav4", frames, storage), setup)
    assert from_bag.accounting.read == 39331 and len(from_bag.results) > 11000
    _same_run(from_log, from_bag)
    assert not from_bag.events  # the README: no skid in this drive
