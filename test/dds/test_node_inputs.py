"""The node's inputs over real DDS: a rotated IMU declared by parameters, a steering JointState with
its own joint name and an Odometry vehicle speed give the same flags and values, cycle for cycle, as
an aligned IMU, the default steering joint and a TwistStamped speed; two namespaced instances have
their own /diagnostics names and hardware ids.

Two nodes, ``/aligned`` and ``/rotated``, on one /clock (``use_sim_time``, ``lockstep.SimClock``),
fed the simulated power oversteer in lock-step: the stamped inputs of tick k + LEAD, then /clock =
t_k, then both nodes' ``skid_state`` stamped t_k. (A Float64 steering has no stamp: it would get the
time of whichever cycle reads it, which is why both steer by a stamped JointState here.)
The rotated node's IMU is mounted turned by yaw 90° and upside down
(roll 180°): its messages carry Rᵀ·(body vector) with R = Rz(yaw)·Ry(pitch)·Rx(roll), in frame
``imu_link``, and the node is told so (``imu.mounting_*``, ``imu.frame_id``).
"""

from __future__ import annotations

import math
from pathlib import Path

import node_peer
import numpy as np
import pytest
import yaml
from lockstep import LEAD, SimClock, stamp_ns, wait_acked

from skid_monitor.core.samples import Steering, WheelSpeeds
from skid_monitor.sim import simulator as sim

pytestmark = pytest.mark.dds

NS = 1_000_000_000
RATE = 100
YAW, ROLL = math.pi / 2, math.pi
SPEED_TICKS = range(5, 100, 10)  # ticks with a vehicle speed message (the straight start)
T_END = 4.2  # s: the drive until after its skid has begun (the flag rises at 3.09 s)


def _reliable(depth: int = 1000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _params(path: Path, run, **extra) -> Path:
    values = {**run.params(), "use_sim_time": True, "qos.inputs": "reliable", **extra}
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return path


def _kv(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_rotated_imu_joint_state_steering_and_odometry_give_the_aligned_flags(start_node, dds_peer, ros_domain,
                                                                              tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState

    run = sim.simulate(sim.standard_power_oversteer(), seed=3)
    aligned = start_node(ros_domain, ["-r", "__ns:=/aligned", "--params-file", str(_params(
        tmp_path / "a.yaml", run, **{"diagnostics.hardware_id": "car_a",
                                     "steering.msg_type": "sensor_msgs/msg/JointState"}))])
    rotated = start_node(ros_domain, ["-r", "__ns:=/rotated", "--params-file", str(_params(
        tmp_path / "r.yaml", run, **{"diagnostics.hardware_id": "car_b", "imu.mounting_yaw": YAW,
                                     "imu.mounting_roll": ROLL, "imu.frame_id": "imu_link",
                                     "steering.msg_type": "sensor_msgs/msg/JointState",
                                     "joints.steering": "steer_joint",
                                     "vehicle_speed.msg_type": "nav_msgs/msg/Odometry"}))])
    peer = dds_peer(ros_domain)
    q = _reliable(200)
    pubs = {ns: {"wheel_speeds": peer.publisher(JointState, f"/{ns}/wheel_speeds", q),
                 "imu": peer.publisher(Imu, f"/{ns}/imu", q)} for ns in ("aligned", "rotated")}
    steer_default = peer.publisher(JointState, "/aligned/steering_angle", q)
    steer_js = peer.publisher(JointState, "/rotated/steering_angle", q)
    speed_twist = peer.publisher(TwistStamped, "/aligned/vehicle_speed", q)
    speed_odom = peer.publisher(Odometry, "/rotated/vehicle_speed", q)
    state = {ns: peer.subscribe(DiagnosticArray, f"/{ns}/skid_state", _reliable()) for ns in ("aligned", "rotated")}
    clock = SimClock(peer, list(state.values()))
    diag = peer.subscribe(DiagnosticArray, "/diagnostics", _reliable())
    inputs = [*pubs["aligned"].values(), *pubs["rotated"].values(), steer_default, steer_js, speed_twist, speed_odom]
    assert peer.wait_matched([*inputs, clock.pub, *state.values(), diag], timeout=20), (
        aligned.stderr() + rotated.stderr())

    R = _rotation(YAW, 0.0, ROLL)
    batches: dict[int, list] = {}
    for topic, msg, t in node_peer.messages([s for s in run.samples if not isinstance(s, Steering)]):
        batches.setdefault(math.ceil(round(t * NS) * RATE / NS - 1e-9), []).append((topic, msg))
    steer = sorted((s for s in run.samples if isinstance(s, Steering)), key=lambda s: s.t)
    wheels = sorted((s for s in run.samples if isinstance(s, WheelSpeeds)), key=lambda s: s.t)
    radius = float(run.params()["vehicle.wheel_radius"])

    def rotated_imu(msg: Imu) -> Imu:
        out = Imu()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "imu_link"
        out.orientation_covariance[0] = -1.0
        out.angular_velocity_covariance[0] = msg.angular_velocity_covariance[0]
        out.linear_acceleration_covariance[0] = msg.linear_acceleration_covariance[0]
        w = R.T @ [msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]
        a = R.T @ [msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z]
        out.angular_velocity.x, out.angular_velocity.y, out.angular_velocity.z = (float(x) for x in w)
        out.linear_acceleration.x, out.linear_acceleration.y, out.linear_acceleration.z = (float(x) for x in a)
        return out

    k_last = min(max(batches), round(T_END * RATE))

    def send(k: int) -> None:
        """The inputs stamped in ((k - 1) / RATE, k / RATE]."""
        nonlocal i_steer, i_wheel
        t = k * (NS // RATE) / NS
        for topic, msg in batches.get(k, ()):
            pubs["aligned"][topic].publish(msg)
            pubs["rotated"][topic].publish(rotated_imu(msg) if topic == "imu" else msg)
        while i_steer + 1 < len(steer) and steer[i_steer + 1].t <= t:
            i_steer += 1
        while i_wheel + 1 < len(wheels) and wheels[i_wheel + 1].t <= t:
            i_wheel += 1
        angle = steer[i_steer].angle if steer[0].t <= t else 0.0
        for pub, joint in ((steer_default, "steering"), (steer_js, "steer_joint")):
            js = JointState(name=[joint], position=[angle])
            node_peer.set_stamp(js.header, t)
            pub.publish(js)
        if k in SPEED_TICKS and wheels[0].t <= t:
            v = radius * (wheels[i_wheel].fl + wheels[i_wheel].fr) / 2
            tw = TwistStamped()
            node_peer.set_stamp(tw.header, t)
            tw.header.frame_id = "base_link"
            tw.twist.linear.x = v
            od = Odometry()
            node_peer.set_stamp(od.header, t)
            od.header.frame_id, od.child_frame_id = "odom", "base_link"
            od.twist.twist.linear.x = v
            speed_twist.publish(tw)
            speed_odom.publish(od)

    i_steer = i_wheel = 0
    for k in range(1, 1 + LEAD):
        send(k)
    wait_acked(inputs)  # both nodes' readers have them: their side has matched ours
    for k in range(1, k_last + 1):
        if k + LEAD <= k_last:
            send(k + LEAD)
        clock.tick(k * (NS // RATE))

    flags = {ns: [_kv(m.status[0])["skid_risk"] == "1" for m in s.msgs] for ns, s in state.items()}
    assert any(flags["aligned"]), "the aligned node never raised skid_risk"
    differ = [i for i, (a, b) in enumerate(zip(flags["aligned"], flags["rotated"], strict=True)) if a != b]
    assert not differ, f"rotated IMU: flags differ at {len(differ)} cycles: {differ[:10]}"
    for s in state.values():
        assert [stamp_ns(m) for m in s.msgs] == clock.ticks  # one skid_state per tick, stamped with it
    # the same state, cycle for cycle: the rotation is undone to rounding (1e-16 rad/s)
    for name in ("v_x", "omega_z", "rear_slip_angle", "v_xstab"):
        a_, r_ = ([float(_kv(m.status[0])[name]) for m in state[ns].msgs] for ns in ("aligned", "rotated"))
        np.testing.assert_allclose(r_, a_, rtol=1e-6, atol=1e-9, err_msg=name)

    # /diagnostics: one name and hardware id per instance; a rate status per input; every input used
    assert diag.wait_for(lambda ms: {m.status[0].name for m in ms} >= {
        "/aligned/skid_monitor: skid risk", "/rotated/skid_monitor: skid risk"}, timeout=5)
    last = {}
    for m in diag.msgs:
        for st in m.status:
            last[st.name] = st
    main_a, main_r = last["/aligned/skid_monitor: skid risk"], last["/rotated/skid_monitor: skid risk"]
    assert (main_a.hardware_id, main_r.hardware_id) == ("car_a", "car_b")
    for ns in ("aligned", "rotated"):
        for topic in ("wheel_speeds", "imu", "steering_angle", "road_friction", "vehicle_speed"):
            assert f"/{ns}/skid_monitor: {topic} input rate" in last, sorted(last)
    kv_a, kv_r = _kv(main_a), _kv(main_r)
    for kv in (kv_a, kv_r):
        # beside fresh front wheels the vehicle speed stands by (vehicle_speed.use: fallback), every one counted
        assert int(kv["samples vehicle_speed standby"]) == len(SPEED_TICKS), kv
        assert int(kv["samples steering_angle used"]) > 0 and int(kv["samples acceleration used"]) > 0, kv
    assert not any("mismatch" in k or "no_steering_joint" in k for k in kv_r), kv_r
    for node in (aligned, rotated):
        assert node.stop() == 0
        assert "Traceback" not in node.stderr()
