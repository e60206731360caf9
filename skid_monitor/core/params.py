"""Every parameter of the monitor: name, default, unit, range and description, in one table.

The node declares each of them with a ``ParameterDescriptor`` built from this table; the offline
commands load the same ROS 2 parameter file (``--params``) and validate it with the same code, so a
value the node refuses is refused offline too, with the same reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from skid_monitor.errors import ParameterError

NODE_NAME = "skid_monitor"

Value = bool | int | float | str | list[Any]


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: its type is the type of ``default``."""

    name: str
    default: Value
    description: str
    unit: str = ""
    lo: float | None = None  # inclusive lower bound (numbers)
    hi: float | None = None  # inclusive upper bound (numbers)
    lo_open: bool = False  # True: the lower bound itself is refused (value must be > lo)
    choices: tuple[str, ...] = ()
    read_only: bool = False  # only settable at start-up

    @property
    def kind(self) -> type:
        return type(self.default)

    def check(self, value: Any) -> Value:
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        kind = self.kind
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{self.name}: expected a number, got {value!r}")
            value = float(value)
            if math.isnan(value):
                raise ParameterError(f"{self.name}: must be a number, got nan")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{self.name}: expected an integer, got {value!r}")
        elif kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f"{self.name}: expected true or false, got {value!r}")
            return value
        elif kind is str:
            if not isinstance(value, str):
                raise ParameterError(f"{self.name}: expected a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ParameterError(f"{self.name}: must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if not isinstance(value, (int, float)):  # no parameter of another kind exists
            raise ParameterError(f"{self.name}: unsupported value {value!r}")
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            op = ">" if self.lo_open else "≥"
            raise ParameterError(f"{self.name}: must be {op} {self.lo:g} {self.unit}".rstrip() + f", got {value:g}")
        if self.hi is not None and value > self.hi:
            raise ParameterError(f"{self.name}: must be ≤ {self.hi:g} {self.unit}".rstrip() + f", got {value:g}")
        return value


def _p(name: str, default: Value, description: str, unit: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(name, default, description, unit, **kw)


INF = math.inf

PARAMS: tuple[ParamSpec, ...] = (
    # Vehicle (defaults: the paper's vehicle, MODEL.md)
    _p("vehicle.mass", 1500.0, "vehicle mass m_a", "kg", lo=0.0, lo_open=True, hi=1e5),
    _p("vehicle.a", 1.2, "front axle to centre of mass, horizontal", "m", lo=0.0, lo_open=True, hi=20.0),
    _p("vehicle.wheelbase", 2.5, "wheelbase L", "m", lo=0.0, lo_open=True, hi=20.0),
    _p("vehicle.cg_height", 0.5, "centre-of-mass height h", "m", lo=0.0, hi=10.0),
    _p("vehicle.wheel_radius", 0.29, "dynamic rolling radius r_d", "m", lo=0.0, lo_open=True, hi=3.0),
    _p("vehicle.yaw_radius_of_gyration", 1.3, "yaw radius of gyration i_z = sqrt(I_zc/m_a)", "m",
       lo=0.0, lo_open=True, hi=20.0),
    _p("vehicle.track_width", 1.5, "track width (wheel-speed yaw correction)", "m", lo=0.0, lo_open=True, hi=5.0),
    _p("vehicle.kF", 0.58, "aerodynamic drag factor k·F", "N·s²/m²", lo=0.0, hi=100.0),
    _p("vehicle.c_y", 0.0, "lateral aerodynamic coefficient c_Y (side wind)", "1", lo=-10.0, hi=10.0),
    _p("vehicle.frontal_area", 2.2, "projected area F for the lateral air force", "m²", lo=0.0, hi=100.0),
    _p("air_density", 1.22, "air density ρ", "kg/m³", lo=0.0, hi=10.0),
    _p("gravity", 9.81, "gravitational acceleration g", "m/s²", lo=0.0, lo_open=True, hi=30.0),
    _p("drive", "rear", "driven axle; eq. (23) assumes rear drive", choices=("rear", "front", "all")),
    # Road and model
    _p("phi", 0.8, "grip coefficient φ of the road (road_friction topic overrides it while fresh)", "1",
       lo=0.0, lo_open=True, hi=2.0),
    _p("model.equations", "corrected", "eq. (4)/(23) as corrected in MODEL.md, or as printed",
       choices=("corrected", "printed")),
    _p("model.v_lo", 0.1, "lower end of the V_Xstab search", "m/s", lo=0.0, lo_open=True, hi=100.0),
    _p("model.v_hi", 100.0, "upper end of the V_Xstab search", "m/s", lo=0.0, lo_open=True, hi=1000.0),
    _p("model.omega_min", 0.02, "below this |yaw rate| the car is not rotating: no risk", "rad/s", lo=0.0, hi=10.0),
    _p("model.v_min", 1.0, "below this speed the car is not moving: no risk", "m/s", lo=0.0, hi=100.0),
    # Monitor
    _p("rate_hz", 100.0, "monitor cycle rate", "Hz", lo=1.0, hi=1000.0),
    _p("input_timeout", 0.25, "an input silent for longer is STALE and the flag is forced false", "s",
       lo=0.0, lo_open=True, hi=60.0),
    _p("friction_timeout", 1.0, "road_friction older than this falls back to the parameter phi", "s",
       lo=0.0, lo_open=True, hi=3600.0),
    _p("monitor.hysteresis", 0.5, "flag falls only when V < V_Xstab - hysteresis", "m/s", lo=0.0, hi=50.0),
    _p("monitor.gate", "rear_sliding", "when the paper's flag may be raised: always (none) or only while "
       "the rear axle slides", choices=("none", "rear_sliding")),
    _p("monitor.gate_slip_angle", 0.035, "rear slip angle above which the rear axle counts as sliding",
       "rad", lo=0.0, hi=1.0),
    _p("monitor.gate_slip_angle_max", 0.0873, "the rear slip angle that counts as sliding on any road, "
       "however high phi (the skid's definition: |alpha_r| > 5 deg); caps gate_peak_share's threshold",
       "rad", lo=0.0, lo_open=True, hi=1.0),
    _p("monitor.gate_peak_share", 1.0, "if > 0, the rear slip angle counts as sliding only above this "
       "share of the tyre model's peak slip angle at the current φ (and above gate_slip_angle, at most "
       "gate_slip_angle_max); 1: beyond the peak of a tyre model fitted to the car", "1", lo=0.0, hi=2.0),
    _p("monitor.gate_lead_time", 0.3, "the gate looks at the rear slip angle this far ahead (its rate "
       "times this time added); 0: the present value", "s", lo=0.0, hi=2.0),
    _p("monitor.gate_forecast", True, "the gate also runs the estimator's own tyre model gate_lead_time "
       "ahead from the present state (steering and speed held, the axle loads moved by the drive or brake "
       "force, the lateral acceleration the car has beyond the model carried along; needs the "
       "accelerometer): a rear slip angle it takes past the sliding threshold within that time counts as "
       "sliding"),
    _p("monitor.gate_slip_ratio", 0.1, "drive or brake slip above which the rear axle counts as sliding "
       "on a straight (in a bend the side force the axle carries weighs its slip: the friction circle)", "1",
       lo=0.0, hi=1.0),
    _p("monitor.min_on_time", 0.0, "the flag stays up at least this long once raised", "s", lo=0.0, hi=10.0),
    _p("monitor.phi_from_sliding", True, "while the rear slip angle says the rear axle is at the top of its "
       "tyre curve on the friction it actually uses (its side force from the yaw balance and its drive "
       "force, or its brake force while braked beyond gate_slip_ratio, over its load, from the "
       "accelerometer and the yaw rate; never below what the front axle "
       "uses), eq. (23), the gate and the filter's tyre model use min(phi, that friction): a road more "
       "slippery than phi says (eq. 21, R_B = phi·R_z2)"),
    _p("monitor.phi_sliding_tau", 0.1, "low-pass time constant of the used friction "
       "(monitor.phi_from_sliding)", "s", lo=0.0, hi=5.0),
    _p("friction.learn", True, "learn the road's friction from the drive (the friction used without "
       "sliding as a lower bound, the driven axle's slip slope, an axle at its peak, a fresh road_friction; "
       "prior: phi, ± estimator.friction_prior_std) and use it wherever phi enters while no road_friction "
       "is fresh; false: phi"),
    _p("friction.memory", 30.0, "without information from the drive the learned friction relaxes toward "
       "the prior phi (and its σ toward the prior's) with this time constant", "s", lo=0.1, hi=3600.0),
    _p("friction.bound_tau", 0.2, "low-pass time constant of the friction used without sliding (the lower "
       "bound)", "s", lo=0.0, hi=5.0),
    _p("friction.bound_share", 0.9, "the most of the road's friction a car uses without sliding: the "
       "learned friction is at least the friction used without sliding over this", "1", lo=0.5, hi=1.0),
    _p("friction.side_curve", True, "also read the rear axle's side force along the filter's tyre curve "
       "at its estimated slip angle (experimental: that angle comes from the same tyre model, whose μ is "
       "the one learned, a loop that can run away either way)"),
    _p("friction.peak_std", 0.05, "σ of the friction an axle at its peak uses as a reading of the road's "
       "(per 0.2 s of sliding)", "1", lo=0.0, lo_open=True, hi=1.0),
    _p("friction.slip_stiffness", 20.0, "longitudinal slip stiffness of the driven tyres per unit load, "
       "K_x/F_z (the slip slope; passenger-car tyres 15-30); 0: the slip slope is not read", "1",
       lo=0.0, hi=200.0),
    _p("friction.slip_shape", 1.65, "shape factor C of the driven tyres' longitudinal curve "
       "D·sin(C·atan(B·κ − E·(B·κ − atan(B·κ))))", "1", lo=1.0, hi=1.9),
    _p("friction.slip_curvature", 0.0, "curvature factor E of that curve", "1", lo=-5.0, hi=0.99),
    _p("friction.learn_peak_slip", True, "learn the rear tyre's peak slip angle per unit friction from "
       "steady holds (the gate's sliding threshold and monitor.phi_from_sliding use it)"),
    _p("friction.peak_hold_time", 0.5, "a rear slip angle held this long, steadily and without the "
       "body's sideslip growing, is below the tyre's peak", "s", lo=0.05, hi=60.0),
    # Inputs
    _p("steering_ratio", 1.0, "steering-wheel to road-wheel ratio (1: the input is the road-wheel angle)", "1",
       lo=0.0, lo_open=True, hi=50.0),
    _p("joints.fl", "wheel_fl", "JointState name of the front-left wheel"),
    _p("joints.fr", "wheel_fr", "JointState name of the front-right wheel"),
    _p("joints.rl", "wheel_rl", "JointState name of the rear-left wheel"),
    _p("joints.rr", "wheel_rr", "JointState name of the rear-right wheel"),
    _p("imu.use_acceleration", True, "use Imu.linear_acceleration (a_x, a_y) in the estimator"),
    _p("steering.msg_type", "std_msgs/msg/Float64", "type of the steering_angle topic: Float64 (data = the "
       "angle), JointState (the position of joint joints.steering) or Autoware's SteeringReport "
       "(steering_tire_angle, a road-wheel angle: steering_ratio does not apply)",
       choices=("std_msgs/msg/Float64", "sensor_msgs/msg/JointState", "autoware_vehicle_msgs/msg/SteeringReport"),
       read_only=True),
    _p("joints.steering", "steering", "JointState name of the steering joint (steering.msg_type JointState): "
       "its position is the angle, positive left, as the Float64 input (steering_ratio applies)"),
    _p("vehicle_speed.msg_type", "geometry_msgs/msg/TwistStamped", "type of the optional vehicle_speed "
       "topic: TwistStamped (twist.linear.x), Odometry or TwistWithCovarianceStamped (twist.twist.linear.x, "
       "twist.covariance[0] its variance where given) or Autoware's VelocityReport (longitudinal_velocity)",
       choices=("geometry_msgs/msg/TwistStamped", "nav_msgs/msg/Odometry",
                "geometry_msgs/msg/TwistWithCovarianceStamped", "autoware_vehicle_msgs/msg/VelocityReport"),
       read_only=True),
    _p("vehicle_speed.use", "fallback", "when the vehicle_speed input is used: fallback, only while the "
       "undriven axle's wheel speeds are silent for input_timeout (a car's own speed signal is mostly computed "
       "from its wheels, and a spinning driven axle takes it along; beside fresh wheels it is counted as "
       "standby); always, beside the wheels too (an independent ground speed: GNSS/INS, radar)",
       choices=("fallback", "always")),
    _p("vehicle_speed.frame_id", "", "frame the vehicle speed must be in (TwistStamped header.frame_id, "
       "Odometry child_frame_id), e.g. base_link; other messages are refused, counted; empty: not checked"),
    _p("imu.frame_id", "", "header.frame_id the Imu messages must carry (the frame the mounting describes); "
       "other messages are refused, counted; empty: not checked"),
    _p("imu.mounting_roll", 0.0, "IMU orientation in the body frame, roll (as a static transform "
       "body -> imu: R = Rz(yaw)·Ry(pitch)·Rx(roll))", "rad", lo=-math.pi, hi=math.pi),
    _p("imu.mounting_pitch", 0.0, "IMU orientation in the body frame, pitch", "rad", lo=-math.pi, hi=math.pi),
    _p("imu.mounting_yaw", 0.0, "IMU orientation in the body frame, yaw", "rad", lo=-math.pi, hi=math.pi),
    _p("imu.lever_arm_x", 0.0, "IMU position from the centre of mass, forward (the acceleration is moved "
       "to the centre of mass: r²·x and dr/dt·x terms)", "m", lo=-10.0, hi=10.0),
    _p("imu.lever_arm_y", 0.0, "IMU position from the centre of mass, left", "m", lo=-10.0, hi=10.0),
    _p("imu.lever_arm_z", 0.0, "IMU position from the centre of mass, up (no in-plane effect: recorded "
       "for completeness)", "m", lo=-10.0, hi=10.0),
    _p("qos.inputs", "sensor_data", "QoS of the input topics", choices=("sensor_data", "reliable"),
       read_only=True),
    # Estimator (Kalman filter) noise settings
    _p("estimator.wheel_speed_noise", 0.05, "wheel angular speed noise (1σ)", "rad/s", lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.yaw_rate_noise", 0.005, "gyro yaw rate noise (1σ)", "rad/s", lo=0.0, lo_open=True, hi=10.0),
    _p("estimator.steering_noise", 0.002, "road-wheel steering angle noise (1σ)", "rad", lo=0.0, lo_open=True, hi=1.0),
    _p("estimator.accel_noise", 0.3, "accelerometer noise (1σ)", "m/s²", lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.vehicle_speed_noise", 0.3, "vehicle_speed input noise (1σ) where the message gives no "
       "variance of its own (TwistWithCovarianceStamped and Odometry give one in twist.covariance[0])", "m/s",
       lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.process_accel", 3.0, "process noise: unmodelled longitudinal/lateral acceleration (1σ)",
       "m/s²", lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.process_yaw_accel", 2.0, "process noise: unmodelled yaw acceleration (1σ)", "rad/s²",
       lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.innovation_gate", 5.0, "innovations beyond this many σ are rejected", "σ", lo=1.0, hi=100.0),
    _p("estimator.max_sample_age", 0.1, "samples older than the filter time by more than this are rejected",
       "s", lo=0.0, hi=10.0),
    _p("estimator.time_jump_back", 1.0, "a sample or cycle this much older than the filter time "
       "(bag loop, clock reset) resets the filter", "s", lo=0.0, lo_open=True, hi=3600.0),
    _p("estimator.gyro_bias_walk", 1e-5, "process noise: gyro bias random walk", "rad/s/√s",
       lo=0.0, lo_open=True, hi=1.0),
    _p("estimator.accel_scale_walk", 0.001, "process noise: random walk of the lateral accelerometer's "
       "scale error (roll leakage)", "1/√s", lo=0.0, lo_open=True, hi=1.0),
    _p("estimator.accel_scale_prior", 0.0, "prior of the lateral accelerometer's scale error k at a filter "
       "start: g times the body's roll gradient (rad per m/s²) for a body-fixed IMU, about 0.07 at 4°/g",
       "1", lo=-0.3, hi=0.3),
    _p("estimator.estimate_friction", False, "estimate the grip coefficient in the filter (prior: phi) "
       "while no road_friction topic is fresh; the model then uses the estimate"),
    _p("estimator.friction_walk", 0.05, "process noise: random walk of the estimated grip coefficient",
       "1/√s", lo=0.0, lo_open=True, hi=10.0),
    _p("estimator.friction_prior_std", 0.5, "σ of the grip estimate's prior, as a share of phi", "1",
       lo=0.0, lo_open=True, hi=10.0),
    _p("estimator.cornering_stiffness", 20.0, "axle cornering stiffness per unit axle load (tyre model; "
       "passenger-car tyres 15-25)",
       "1/rad", lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.tyre_shape", 1.3, "shape factor C of the tyre model's lateral curve "
       "F = D·sin(C·atan(B·α)) (peak at a finite slip angle)", "1", lo=1.0, hi=1.9),
    _p("estimator.slip_peak", 0.15, "drive slip at which the driven axle has no lateral grip left "
       "(friction circle of the tyre model)", "1", lo=0.0, lo_open=True, hi=1.0),
    _p("estimator.tyre_model_noise", 5.0, "tyre-model error of the lateral acceleration (1σ per 10 ms of "
       "anchoring); weighs the tyre model's a_y pseudo-measurement against the integrated IMU", "m/s²",
       lo=0.0, lo_open=True, hi=100.0),
    _p("estimator.backend", "fast", "Kalman filter implementation: fast (preallocated numpy, the default), "
       "filterpy (filterpy's ExtendedKalmanFilter predict/update, the reference) or compiled (numba "
       "kernels, compiled on the first start after an install and cached)",
       choices=("fast", "filterpy", "compiled")),
    _p("estimator.model_speed", 3.0, "below this speed the lateral states follow the kinematic "
       "single track instead of the tyre model", "m/s", lo=0.0, lo_open=True, hi=50.0),
    # CAN (instead of the input topics, when can.interface is set)
    _p("can.interface", "", "python-can interface (socketcan, virtual, pcan, ...); empty: use the topics",
       read_only=True),
    _p("can.channel", "", "python-can channel (can0, vcan0, ...)", read_only=True),
    _p("can.bitrate", 500000, "CAN bitrate (where the interface sets it)", "bit/s", lo=10000, hi=8000000,
       read_only=True),
    _p("can.profile", "", "shipped signal map and its opendbc DBC (bmw_e9x, toyota)", read_only=True),
    _p("can.dbc", "", "DBC file (with can.signals, instead of can.profile)", read_only=True),
    _p("can.signals", "", "YAML signal map (with can.dbc)", read_only=True),
    _p("can.from_topic", False, "decode can_msgs/msg/Frame messages of the topic from_can_bus (ros2_socketcan) "
       "with can.profile or can.dbc + can.signals, instead of the input topics and of a python-can bus",
       read_only=True),
    # Node outputs and /diagnostics
    _p("outputs.frame_id", "base_link", "header.frame_id of velocity_estimate (the body frame of the estimate)"),
    _p("diagnostics.hardware_id", "skid_monitor", "hardware_id of the node's /diagnostics statuses"),
    _p("diagnostics.period", 1.0, "time between /diagnostics reports on the node clock (diagnostic_updater's "
       "period); a change of level is reported at once, but never sooner than 0.1 s after the last report",
       "s", lo=0.1, hi=3600.0),
    _p("diagnostics.use_fqn", True, "status names start with the node's fully qualified name "
       "(/car1/skid_monitor: skid risk), else with its name (skid_monitor: skid risk), as diagnostic_updater's "
       "use_fqn", read_only=True),
    _p("diagnostics.rate.wheel_speeds", 0.0, "expected rate of the wheel_speeds input (/diagnostics frequency "
       "status); 0: measured, not checked", "Hz", lo=0.0, hi=10000.0),
    _p("diagnostics.rate.imu", 0.0, "expected rate of the imu input; 0: not checked", "Hz", lo=0.0, hi=10000.0),
    _p("diagnostics.rate.steering_angle", 0.0, "expected rate of the steering_angle input; 0: not checked", "Hz",
       lo=0.0, hi=10000.0),
    _p("diagnostics.rate.road_friction", 0.0, "expected rate of the road_friction input; 0: not checked", "Hz",
       lo=0.0, hi=10000.0),
    _p("diagnostics.rate.vehicle_speed", 0.0, "expected rate of the vehicle_speed input; 0: not checked", "Hz",
       lo=0.0, hi=10000.0),
    _p("diagnostics.rate.can", 0.0, "expected rate of CAN frames (python-can bus or from_can_bus); 0: not checked",
       "Hz", lo=0.0, hi=100000.0),
    _p("diagnostics.rate_tolerance", 0.1, "a measured rate below expected·(1 − this) or above expected·(1 + this) "
       "is WARN (diagnostic_updater FrequencyStatus)", "1", lo=0.0, hi=1.0),
    _p("diagnostics.rate_window", 5.0, "window of the measured input rates", "s", lo=1.0, hi=60.0),
)

SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMS}


def defaults() -> dict[str, Value]:
    """All parameters at their default values."""
    return {p.name: p.default for p in PARAMS}


def _number(values: Mapping[str, Value], name: str) -> float:
    value = values[name]
    if not isinstance(value, (int, float)):
        raise ParameterError(f"{name}: expected a number, got {value!r}")
    return float(value)


def check_axles(a: float, wheelbase: float) -> None:
    """The centre of mass must lie between the axles: ParameterError unless vehicle.a < vehicle.wheelbase."""
    if a >= wheelbase:
        raise ParameterError(f"vehicle.a must be < vehicle.wheelbase ({wheelbase:g} m), got {a:g} m")


def check_consistency(values: Mapping[str, Value]) -> None:
    """Checks that involve several parameters; raise ParameterError with the reason."""
    check_axles(_number(values, "vehicle.a"), _number(values, "vehicle.wheelbase"))
    if _number(values, "model.v_lo") >= _number(values, "model.v_hi"):
        raise ParameterError("model.v_lo must be < model.v_hi")
    joints = [str(values[f"joints.{w}"]) for w in ("fl", "fr", "rl", "rr")]
    for w, name in zip(("fl", "fr", "rl", "rr"), joints, strict=True):
        if not name.strip():
            raise ParameterError(f"joints.{w}: must be a JointState joint name, got {name!r}")
    if len(set(joints)) < len(joints):
        raise ParameterError(f"joints.fl/fr/rl/rr must be four different joint names, got {joints}")
    steer = str(values["joints.steering"])
    if values["steering.msg_type"] == "sensor_msgs/msg/JointState" and (not steer.strip() or steer in joints):
        raise ParameterError(f"joints.steering: must be a JointState joint name other than the wheels', got {steer!r}")


def validate(overrides: Mapping[str, Any], base: Mapping[str, Value] | None = None) -> dict[str, Value]:
    """Return ``base`` (default: the defaults) updated with ``overrides``, every value checked.

    Unknown names raise ParameterError (a typo must not silently keep a default).
    """
    values = dict(defaults() if base is None else base)
    for name, value in overrides.items():
        spec = SPECS.get(name)
        if spec is None:
            raise ParameterError(f"unknown parameter {name!r}")
        values[name] = spec.check(value)
    check_consistency(values)
    return values
