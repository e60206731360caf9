"""A run in which a required input (wheel speeds, yaw rate, steering) never arrives, or arrives and is
never usable, exits 1 after writing its outputs and says in one line which input: ``canlog`` (logs
and Frame bags), ``replay --profile`` and ``replay`` of a bag whose topic map matches no input."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import can
import pytest

from skid_monitor.bag.inputbag import write_input_bag
from skid_monitor.can.frames import write_frame_bag
from skid_monitor.cli import main
from skid_monitor.core.monitor.status import never_arrived
from skid_monitor.core.samples import Steering
from skid_monitor.io.table import read_csv
from skid_monitor.sim.can_drive import simulated_drive

SAMPLE = Path(__file__).resolve().parents[2] / "skid_monitor" / "data" / "sample_drive.mcap"
WHEELS, STEERING, SPEED_YAW = 0xCE, 0xC4, 0x1A0  # the bmw_e9x profile's ids (Speed carries the yaw rate)


@pytest.fixture(scope="module")
def frames():
    _, _, frames = simulated_drive("bmw_e9x", seed=3, traffic_hz=50.0)
    return frames


def _log(path: Path, frames, drop: int | None = None) -> Path:
    with can.Logger(str(path)) as w:
        for m in frames:
            if m.arbitration_id != drop:
                w.on_message_received(m)
    return path


def _errors(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning: ")]


def test_never_arrived_names_each_required_input_and_why():
    ok = {"received": 5, "used": 5}
    assert never_arrived({"wheel_speeds": ok, "yaw_rate": ok, "steering_angle": ok}) == ""
    assert never_arrived({"vehicle_speed": ok, "yaw_rate": ok, "steering_angle": ok}) == ""  # speed stands in
    assert never_arrived({"wheel_speeds": ok, "yaw_rate": {"received": 0, "used": 0}}) == (
        "required input(s) never arrived: yaw_rate, steering_angle")
    assert never_arrived({"yaw_rate": ok, "steering_angle": {"received": 3, "used": 0, "rejected_implausible": 3},
                          "wheel_speeds": {}}) == (
        "required input(s) never arrived: wheel_speeds (nor vehicle_speed); "
        "required input(s) arrived but none was used: steering_angle (3 received: rejected_implausible 3)")


def test_canlog_log_without_steering_frames_writes_its_outputs_and_exits_1(frames, tmp_path, capsys):
    log = _log(tmp_path / "nosteer.log", frames, drop=STEERING)
    rc = main(["canlog", str(log), "--profile", "bmw_e9x", "--out", str(tmp_path / "o")])
    summary = tmp_path / "o" / "nosteer.summary.txt"
    assert rc == 1 and _errors(capsys) == [f"skid-monitor canlog: error: {log}: required input(s) never arrived: "
                                           f"steering_angle (see {summary})"]
    rows = read_csv(tmp_path / "o" / "nosteer.csv")
    assert rows and {r["status"] for r in rows} == {"stale"} and summary.is_file()


def test_canlog_names_only_the_log_that_lacks_an_input_among_several(frames, tmp_path, capsys):
    good = _log(tmp_path / "good.log", frames)
    bag = write_frame_bag(tmp_path / "noyaw", [m for m in frames if m.arbitration_id != SPEED_YAW])
    rc = main(["canlog", str(good), str(bag), "--profile", "bmw_e9x", "--out", str(tmp_path / "o")])
    err = _errors(capsys)
    assert rc == 1 and len(err) == 1, err
    assert err[0].startswith(f"skid-monitor canlog: error: {bag}: required input(s) never arrived: yaw_rate (see ")
    assert any(r["skid_risk"] == "1" for r in read_csv(tmp_path / "o" / "good.csv"))


def test_replay_profile_on_a_frame_bag_without_wheel_frames_or_speed_exits_1(frames, tmp_path, capsys):
    """Without 0xCE (wheels) and 0x1A0 (the speed that could stand in, and the yaw rate)."""
    bag = write_frame_bag(tmp_path / "nowheels", [m for m in frames if m.arbitration_id not in (WHEELS, SPEED_YAW)])
    rc = main(["replay", str(bag), "--profile", "bmw_e9x", "--out", str(tmp_path / "o"), "--no-bag"])
    err = _errors(capsys)
    assert rc == 1 and len(err) == 1 and err[0].startswith(
        "skid-monitor replay: error: required input(s) never arrived: wheel_speeds (nor vehicle_speed), yaw_rate"), err
    assert (tmp_path / "o" / "nowheels.csv").is_file()


def test_replay_whose_topic_map_matches_no_input_exits_1_and_names_it(tmp_path, capsys):
    """Before: exit 0 and 'no skid-risk events' while the wheel speeds were never read."""
    rc = main(["replay", str(SAMPLE), "--out", str(tmp_path / "o"), "--no-bag", "--topic", "wheel_speeds=/car/wheels"])
    out = capsys.readouterr()
    assert rc == 1 and "problem: wheel_speeds: mapped topic /car/wheels is not in the bag" in out.out
    assert out.err.strip().splitlines() == ["skid-monitor replay: error: required input(s) never arrived: "
                                            "wheel_speeds (nor vehicle_speed) (see inputs above)"]
    assert (tmp_path / "o" / "result.csv").is_file()


def test_replay_of_an_input_that_arrives_but_is_never_usable_exits_1(tmp_path, capsys):
    """Every steering angle implausible (2 rad at the road wheel): it arrived, none was used."""
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=1)
    samples = [replace(s, angle=2.0) if isinstance(s, Steering) else s for s in run.samples]
    bag = write_input_bag(tmp_path / "bad_steer", samples[: len(samples) // 4])
    rc = main(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-bag"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and err[0].startswith(
        "skid-monitor replay: error: required input(s) arrived but none was used: steering_angle ("), err
    assert "rejected_implausible" in err[0]
