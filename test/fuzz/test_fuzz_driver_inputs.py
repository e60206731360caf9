"""Fuzz: the drivers' vehicle speed and steering messages (TwistWithCovarianceStamped, Odometry,
Autoware's reports) through ``io.messages`` and the monitor.

Properties: a conversion returns a sample whose variance is nan (not given) or a finite positive
number, or the reason for refusing it (``invalid_covariance``, ``frame_id_mismatch``); it never
raises; the monitor takes any such sample without raising, and a variance it cannot use is counted
as rejected, never applied.
"""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skid_monitor.core.monitor import Monitor
from skid_monitor.core.params import validate
from skid_monitor.core.samples import Steering, VehicleSpeed, WheelSpeeds
from skid_monitor.io import messages as ros_io

settings.register_profile("skid_fuzz_driver", max_examples=150, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("skid_long_driver", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = settings.get_profile("skid_long_driver" if os.environ.get("SKID_LONG") else "skid_fuzz_driver")
ns = SimpleNamespace
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, 1e308]))
PARAMS = validate({"vehicle_speed.use": "always"})
TWC, ODOM = "geometry_msgs/msg/TwistWithCovarianceStamped", "nav_msgs/msg/Odometry"


def _msg(msgtype: str, vx: float, cov: list[float], frame: str):
    header = ns(stamp=ns(sec=1, nanosec=0), frame_id=frame)
    twist = ns(twist=ns(linear=ns(x=vx, y=0.0, z=0.0), angular=ns(x=0.0, y=0.0, z=0.0)), covariance=cov)
    if msgtype == ODOM:
        return ns(header=ns(stamp=header.stamp, frame_id="odom"), child_frame_id=frame, twist=twist)
    return ns(header=header, twist=twist)


@PROFILE
@given(st.sampled_from([TWC, ODOM]), any_float, st.lists(any_float, min_size=0, max_size=36),
       st.sampled_from(["base_link", "", "odom"]))
def test_twist_covariance_conversions_never_raise(msgtype, vx, cov, frame):
    convert = ros_io.input_converter("vehicle_speed", msgtype, validate({"vehicle_speed.frame_id": "base_link"}))
    out = convert(_msg(msgtype, vx, cov, frame), 2.0)
    if isinstance(out, str):
        assert out in (ros_io.INVALID_COVARIANCE, "frame_id_mismatch")
        if out == ros_io.INVALID_COVARIANCE:
            assert not 0.0 <= cov[0] < math.inf
        return
    assert isinstance(out, VehicleSpeed) and frame == "base_link"
    assert math.isnan(out.var) or 0.0 < out.var < math.inf
    assert math.isnan(out.var) == (not cov or cov[0] == 0.0)


@PROFILE
@given(st.lists(st.tuples(any_float, any_float), min_size=1, max_size=20), any_float)
def test_monitor_takes_any_speed_variance_and_report_angle(speeds, angle):
    mon = Monitor(PARAMS)
    t = 10.0
    for v, var in speeds:
        mon.push(WheelSpeeds(t, 30.0, 30.0, 30.0, 30.0))
        mon.push(Steering(t, angle, road_wheel=True))
        mon.push(VehicleSpeed(t + 0.001, v, var))
        t += 0.01
        r = mon.cycle(t)
        assert r.level is not None
    counts = mon.counts()["vehicle_speed"]
    usable = sum(1 for v, var in speeds if math.isfinite(v) and abs(v) <= 150.0
                 and (math.isnan(var) or 0.0 < var < math.inf))
    assert counts.get("received", 0) == len(speeds)
    assert counts.get("used", 0) + counts.get("rejected_outlier", 0) <= usable
