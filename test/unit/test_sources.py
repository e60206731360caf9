"""How a drive is read (``fleet.sources.open_source``): a bag of input topics, a bag of CAN frames, a CAN
log, chosen on the bag reader's typed error (``errors.NoInputTopicsError``), and the fleet's fallback from
a bag to its raw CAN. Real files: bags written with rosbags, the first 8000 frames of the real RAV4 log."""

from __future__ import annotations

from pathlib import Path

import pytest

from skid_monitor.core.samples import Acceleration, Steering, WheelSpeeds, YawRate
from skid_monitor.errors import InputFileError, NoInputTopicsError, UserError
from skid_monitor.fleet.sources import open_source
from skid_monitor.io.drive import ResultsSink, run_drive

REPO = Path(__file__).resolve().parents[2]
RAV4 = REPO.parent / "shared" / "data" / "real" / "toyota_rav4_2020_city_drive.log"
FRAMES = 8000  # about 23 s of the drive


@pytest.fixture(scope="module")
def rav4(tmp_path_factory) -> tuple[Path, Path, list[str]]:
    """(the log's first FRAMES lines as a candump log, the same frames as a bag of can_msgs/msg/Frame, the lines)."""
    if not RAV4.is_file():
        pytest.skip(f"real-data file absent: {RAV4}")
    import can

    from skid_monitor.can.frames import write_frame_bag

    d = tmp_path_factory.mktemp("rav4")
    lines = RAV4.read_text().splitlines()[:FRAMES]
    log = d / "rav4.log"
    log.write_text("\n".join(lines) + "\n")
    bag = write_frame_bag(d / "rav4_frames", list(can.LogReader(str(log))), "mcap")
    return log, bag, lines


@pytest.fixture(scope="module")
def topic_bag(tmp_path_factory) -> Path:
    """A 3 s bag of the four input topics at 100 Hz, straight ahead, wheels at 20 rad/s."""
    from skid_monitor.bag.inputbag import write_input_bag

    samples = []
    for k in range(300):
        t = 100.0 + k / 100
        samples += [WheelSpeeds(t, 20.0, 20.0, 20.0, 20.0), YawRate(t, 0.0), Steering(t, 0.0),
                    Acceleration(t, 0.0, 0.0)]
    return write_input_bag(tmp_path_factory.mktemp("topics") / "drive", samples)


def _toyota():
    from skid_monitor.can.config import resolve

    return resolve("toyota")


def _never():
    raise AssertionError("the CAN setup was resolved for a bag of input topics")


def test_a_bag_of_can_frames_without_a_setup_raises_the_typed_error_with_what_the_bag_holds(rav4):
    _, bag, _ = rav4
    with pytest.raises(NoInputTopicsError) as info:
        open_source(bag)
    assert info.value.topics == {"/from_can_bus": "can_msgs/msg/Frame"}
    assert info.value.frame_topics == ["/from_can_bus"]
    assert isinstance(info.value, InputFileError)  # still the one-line user error of the command line
    assert "/from_can_bus is raw CAN: decode it with --profile NAME" in str(info.value)


def test_a_bag_of_can_frames_with_a_setup_is_read_as_the_same_frames_in_a_log(rav4):
    log, bag, lines = rav4
    with open_source(bag, None, _toyota) as from_bag:
        assert from_bag.kind == "can"
        bag_run = run_drive(from_bag, [bag_cycles := ResultsSink()])
        bag_acc = from_bag.accounting()
    with open_source(log, None, _toyota()) as from_log:
        assert from_log.kind == "can"
        log_run = run_drive(from_log, [log_cycles := ResultsSink()])
        log_acc = from_log.accounting()
    # every frame of the text is read; 0xAA (WHEEL_SPEEDS) frames are the wheel-speed samples
    assert bag_acc["frames_read"] == log_acc["frames_read"] == len(lines)
    assert bag_acc["samples.WheelSpeeds"] == log_acc["samples.WheelSpeeds"] == sum(" 0AA#" in ln for ln in lines)
    assert bag_run.cycles == log_run.cycles > 0.9 * 100 * (float(lines[-1][1:18]) - float(lines[0][1:18]))
    assert [(r.t, r.v_x, r.status) for r in bag_cycles.results] == [(r.t, r.v_x, r.status) for r in log_cycles.results]


def test_a_bag_of_input_topics_is_read_as_topics_and_never_resolves_a_can_setup(topic_bag):
    with open_source(topic_bag, None, _never) as source:
        assert source.kind == "bag"
        rep = run_drive(source, [kept := ResultsSink()])
    assert rep.samples == 1200 and rep.accounting["/wheel_speeds.read"] == 300
    r_d = 0.29  # m, vehicle.wheel_radius's default (INTERFACE.md): V = ω r_d
    assert kept.results and all(abs(r.v_x - 20.0 * r_d) < 0.01 for r in kept.results[50:])


def test_raw_can_reads_the_frame_topic_and_a_log_without_a_setup_is_one_line(rav4, topic_bag):
    log, _, _ = rav4
    with pytest.raises(InputFileError) as no_frames:  # a bag of topics asked for its raw CAN: no Frame topic
        next(open_source(topic_bag, None, _toyota(), raw_can=True).samples())
    assert "can_msgs/msg/Frame" in str(no_frames.value)
    with pytest.raises(UserError) as info:
        open_source(log)
    assert "\n" not in str(info.value)


def test_the_fleet_reads_a_bag_of_can_frames_with_its_profile_and_fails_it_without(rav4, tmp_path):
    """fleet/drive.py's fallback: the same frames give the same cycles from a bag as from the log."""
    from skid_monitor.fleet.drive import Job
    from skid_monitor.fleet.drive import run_drive as fleet_drive
    from skid_monitor.fleet.manifest import Drive

    log, bag, _ = rav4
    rows = {}
    for name, path, profile in (("log", log, "toyota"), ("bag", bag, "toyota"), ("bare", bag, "")):
        job = Job(Drive(str(path), vehicle="rav4", profile=profile), f"d-{name}", str(tmp_path / "ds"), "h", "p", 0)
        rows[name] = fleet_drive(job)
    assert rows["log"]["status"] == "ok" and rows["log"]["kind"] == "can"
    assert rows["bag"]["status"] == "ok" and rows["bag"]["kind"] == "bag", rows["bag"]["reason"]
    assert rows["bag"]["cycles"] == rows["log"]["cycles"] > 0
    assert rows["bag"]["accounting"] == rows["log"]["accounting"]
    assert rows["bare"]["status"] == "failed" and "none of the input topics" in rows["bare"]["reason"]


def test_ctrl_c_in_the_can_path_leaves_a_valid_output_bag_and_is_raised(rav4, tmp_path):
    """``replay BAG --profile``'s sinks through the one loop: Ctrl-C at the 100th cycle closes the output
    bag with those 100 cycles (a valid mcap), then interrupts the command (exit 130)."""
    from rosbags.highlevel import AnyReader

    from skid_monitor.bag.replay import OutputBagSink
    from skid_monitor.can.offline import process_log

    _, bag, _ = rav4

    class Stop:
        def __init__(self):
            self.files, self.notes, self.n, self.closed = {}, [], 0, None

        def write(self, r):
            self.n += 1
            if self.n == 100:
                raise KeyboardInterrupt

        def close(self, interrupted):
            self.closed = interrupted

    setup = _toyota()
    out, stop = OutputBagSink(tmp_path / "output_bag", setup.params, lazy=True), Stop()
    with pytest.raises(KeyboardInterrupt):
        process_log(bag, setup, sinks=[out, stop])
    assert stop.closed is True and out.files == {"output bag": tmp_path / "output_bag"}
    with AnyReader([tmp_path / "output_bag"]) as reader:  # skid_state: one per cycle (bag/writer.py)
        assert reader.topics["/skid_state"].msgcount == 100
