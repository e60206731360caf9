"""``replay`` of one simulated drive (the power oversteer) written as different drivers publish it:
Autoware's SteeringReport/VelocityReport, a TwistWithCovarianceStamped speed, and the JointState
steering / TwistStamped speed of the reference. The same flags from each; a covariance equal to the
parameter's variance changes no number, a smaller one pulls the fused v_x towards the speed, a
larger one less; a covariance that cannot be a variance is counted, never used.

The vehicle speed is fused beside the wheels (``vehicle_speed.use: always``), so its variance acts:
the simulated ground speed is the truth + 0.12 m/s (a biased GNSS speed) with 0.05 m/s noise.
"""

from __future__ import annotations

import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from skid_monitor.bag.inputbag import write_input_bag
from skid_monitor.bag.replay import replay_bag
from skid_monitor.core.params import validate
from skid_monitor.core.samples import Steering, VehicleSpeed

T0 = 1_767_225_600.0
BIAS = 0.12  # m/s, the ground speed's offset from the truth
JS, TW = "sensor_msgs/msg/JointState", "geometry_msgs/msg/TwistStamped"
TWC, ODOM = "geometry_msgs/msg/TwistWithCovarianceStamped", "nav_msgs/msg/Odometry"
STEER_REPORT, VEL_REPORT = "autoware_vehicle_msgs/msg/SteeringReport", "autoware_vehicle_msgs/msg/VelocityReport"
RATIO = 16.0  # steering-wheel to road-wheel, for the JointState bag's steering-wheel angle


@pytest.fixture(scope="module")
def drive():
    from skid_monitor.sim import simulator as sim

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    samples = [replace(s, t=s.t + T0) for s in run.samples]
    rng = np.random.default_rng(11)
    tr = run.truth
    speed = [VehicleSpeed(float(t) + T0 + 0.004, float(v + BIAS + rng.normal(0.0, 0.05)))
             for t, v in zip(tr.t[::2], tr.v_x[::2], strict=True)]
    params = validate({"vehicle_speed.use": "always"}, validate(run.params()))
    assert params["steering_ratio"] == 1.0  # the simulator's steering is the road-wheel angle
    return samples, speed, params


def _bag(path: Path, samples, speed, fmt: str = "mcap", **types: str) -> Path:
    return write_input_bag(path, sorted([*samples, *speed], key=lambda s: s.t), fmt, types=types)


def _replay(bag: Path, out: Path, params):
    return replay_bag(bag, out, params, write_bag=False, plot=False, keep_results=True)


def _key(rep) -> list[tuple[float, bool, str]]:
    return [(r.t, r.skid_risk, r.status) for r in rep.results]


def _events(rep) -> list[tuple[float, float]]:
    return [(e.start, e.end) for e in rep.events]


@pytest.fixture(scope="module")
def reference(drive, tmp_path_factory):
    """JointState steering (the steering-wheel angle, steering_ratio 16) and a TwistStamped speed."""
    samples, speed, params = drive
    tmp = tmp_path_factory.mktemp("reference")
    wheel = [replace(s, angle=s.angle * RATIO) if isinstance(s, Steering) else s for s in samples]
    rep = _replay(_bag(tmp / "bag", wheel, speed, steering_angle=JS, vehicle_speed=TW), tmp / "out",
                  validate({"steering_ratio": RATIO, "joints.steering": "steering"}, params))
    assert rep.events, "the drive must contain a skid-risk event"
    assert rep.monitor_counts["vehicle_speed"]["used"] > 0.8 * len(speed)
    return rep


def test_autoware_reports_give_the_reference_flags(drive, reference, tmp_path):
    samples, speed, params = drive
    bag = _bag(tmp_path / "aw", samples, speed, steering_angle=STEER_REPORT, vehicle_speed=VEL_REPORT)
    # steering_tire_angle is a road-wheel angle: steering_ratio (16 here, for a steering-wheel signal
    # elsewhere) does not apply to it
    rep = _replay(bag, tmp_path / "out", validate({"steering_ratio": RATIO}, params))
    assert [r.skid_risk for r in rep.results] == [r.skid_risk for r in reference.results]
    assert [r.status for r in rep.results] == [r.status for r in reference.results]
    # the same events to the cycle; the float32 fields move V by far less than the speed's noise
    assert _events(rep) == _events(reference)
    assert np.allclose([r.v_x for r in rep.results], [r.v_x for r in reference.results], atol=2e-3, equal_nan=True)
    assert rep.monitor_counts["vehicle_speed"]["used"] == reference.monitor_counts["vehicle_speed"]["used"]
    assert not any("rejected" in line or "record_time" in line for line in rep.input_lines), rep.input_lines


def test_autoware_bag_without_definitions_reads_from_the_shipped_msg_files(drive, reference, tmp_path):
    """An sqlite3 bag whose message definitions are gone (as rosbag2 before Iron wrote them)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    samples, speed, params = drive
    bag = _bag(tmp_path / "aw", samples, speed, "sqlite3", steering_angle=STEER_REPORT, vehicle_speed=VEL_REPORT)
    (db,) = bag.glob("*.db3")
    with sqlite3.connect(db) as con:
        con.execute("DELETE FROM message_definitions")
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_KILTED)) as plain:  # rosbags alone
        conn = next(c for c in plain.connections if c.msgtype == STEER_REPORT)
        raw = next(raw for _, _, raw in plain.messages(connections=[conn]))
        with pytest.raises(Exception):  # noqa: B017 - rosbags raises its own kinds for an unknown type
            plain.deserialize(raw, STEER_REPORT)
    rep = _replay(bag, tmp_path / "out", validate({"steering_ratio": RATIO}, params))
    assert _events(rep) == _events(reference)


@pytest.mark.parametrize("msgtype", [TWC, ODOM])
def test_covariance_equal_to_the_parameter_changes_nothing_a_different_one_moves_v_x(drive, tmp_path, msgtype):
    samples, speed, params = drive
    plain = _replay(_bag(tmp_path / "tw", samples, speed, vehicle_speed=TW), tmp_path / "o_tw", params)
    sigma = float(params["estimator.vehicle_speed_noise"])

    def with_var(var: float, name: str, p=params):
        cov = [replace(v, var=var) for v in speed]
        return _replay(_bag(tmp_path / name, samples, cov, vehicle_speed=msgtype), tmp_path / f"o_{name}", p)

    same = with_var(sigma * sigma, "same")
    exact = [(r.t, r.v_x, r.epsilon_z, r.v_xstab, r.skid_risk, r.status) for r in plain.results]
    assert [(r.t, r.v_x, r.epsilon_z, r.v_xstab, r.skid_risk, r.status) for r in same.results] == exact
    zero = with_var(0.0, "zero")  # an all-zero covariance: not given, the parameter's variance
    assert [(r.t, r.v_x, r.epsilon_z, r.v_xstab, r.skid_risk, r.status) for r in zero.results] == exact
    # the parameter itself moved to that variance: the same as a covariance saying it
    moved = validate({"estimator.vehicle_speed_noise": 0.06}, params)
    by_param = _replay(_bag(tmp_path / "p", samples, speed, vehicle_speed=TW), tmp_path / "o_p", moved)
    assert [r.v_x for r in with_var(0.06**2, "small_again").results] == [r.v_x for r in by_param.results]
    # the ground speed reads BIAS high: a smaller variance pulls the fused v_x up towards it, a larger less
    small, large = with_var(0.06**2, "small"), with_var(1.0, "large")
    before = [i for i, r in enumerate(plain.results) if r.t < plain.events[0].start - 0.5 and r.v_x > 5.0]
    assert len(before) > 100

    def mean_vx(rep) -> float:
        return float(np.mean([rep.results[i].v_x for i in before]))

    m_small, m_plain, m_large = mean_vx(small), mean_vx(plain), mean_vx(large)
    # (the wheels are far more precise than σ = 0.3 m/s: the parameter's speed moves v_x by < 0.01 m/s)
    assert m_small - m_plain > 0.01 and m_plain > m_large, (m_small, m_plain, m_large)
    assert m_small - m_large < BIAS  # never past the speed itself
    assert _events(small) and _events(large)


def test_a_covariance_that_is_no_variance_is_counted_not_used(drive, tmp_path):
    samples, speed, params = drive
    bad = [replace(v, var=-1.0) for v in speed]
    rep = _replay(_bag(tmp_path / "neg", samples, bad, vehicle_speed=TWC), tmp_path / "o", params)
    line = next(line for line in rep.input_lines if "/vehicle_speed" in line)
    assert f"rejected_invalid_covariance {len(speed)}" in line, rep.input_lines
    assert rep.monitor_counts.get("vehicle_speed", {}).get("received", 0) == 0
