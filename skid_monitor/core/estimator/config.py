"""What the filter takes from the parameter table, in SI units."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from skid_monitor.core.params import Value, defaults
from skid_monitor.errors import ParameterError

__all__ = ["BACKENDS", "EstimatorConfig"]

# estimator.backend: hand-written numpy, filterpy's ExtendedKalmanFilter (the reference), numba kernels
BACKENDS = ("fast", "filterpy", "compiled")


@dataclass(slots=True)
class EstimatorConfig:
    """Everything the filter needs from the parameter table, SI units."""

    mass: float  # kg
    a: float  # m, centre of mass to front axle
    wheelbase: float  # m
    wheel_radius: float  # m
    track: float  # m
    i_z: float  # m, yaw radius of gyration
    drive: str  # "rear" | "front" | "all"
    wheel_noise: float  # m/s at the rim (1σ)
    yaw_noise: float  # rad/s (1σ)
    accel_noise: float  # m/s² (1σ)
    q_accel: float  # m/s² (1σ), unmodelled acceleration
    q_yaw: float  # rad/s² (1σ), unmodelled yaw acceleration
    q_bias: float  # rad/s/√s, gyro bias random walk
    q_scale: float  # 1/√s, accelerometer scale random walk
    k0: float  # prior of the accelerometer scale error k (roll leakage)
    estimate_mu: bool  # μ is a filter state (else frozen at φ)
    q_mu: float  # 1/√s, μ random walk
    mu0_std: float  # σ of μ's prior, share of φ
    gate2: float  # innovation gate squared (χ², one degree of freedom)
    max_sample_age: float  # s
    time_jump_back: float  # s
    c_norm: float  # cornering stiffness per unit axle load, 1/rad
    shape: float  # magic-formula shape factor C of the lateral tyre curve
    slip_peak: float  # drive slip without lateral grip left, 1
    model_noise: float  # m/s² (1σ per NOISE_DT of anchoring), tyre-model error of a_y
    model_speed: float  # m/s, tyre model above, kinematic single track below
    gravity: float  # m/s²
    use_acceleration: bool = True  # the accelerometer drives the process model
    acc_timeout: float = 0.25  # s, an older accelerometer sample is not fresh
    backend: str = "fast"  # one of BACKENDS
    speed_noise: float = 0.3  # m/s (1σ), a vehicle speed that comes without its own variance

    @classmethod
    def from_params(cls, p: Mapping[str, Value]) -> EstimatorConfig:
        """From a (partial) parameter mapping; missing names take their defaults."""
        d = defaults()
        d.update(p)

        def f(name: str) -> float:
            v = d[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"{name}: expected a number, got {v!r}")
            return float(v)

        r_d = f("vehicle.wheel_radius")

        return cls(
            mass=f("vehicle.mass"), a=f("vehicle.a"), wheelbase=f("vehicle.wheelbase"),
            wheel_radius=r_d, track=f("vehicle.track_width"), i_z=f("vehicle.yaw_radius_of_gyration"),
            drive=str(d["drive"]), wheel_noise=f("estimator.wheel_speed_noise") * r_d,
            yaw_noise=f("estimator.yaw_rate_noise"), accel_noise=f("estimator.accel_noise"),
            q_accel=f("estimator.process_accel"), q_yaw=f("estimator.process_yaw_accel"),
            q_bias=f("estimator.gyro_bias_walk"), q_scale=f("estimator.accel_scale_walk"),
            k0=f("estimator.accel_scale_prior"),
            estimate_mu=bool(d["estimator.estimate_friction"]), q_mu=f("estimator.friction_walk"),
            mu0_std=f("estimator.friction_prior_std"), gate2=f("estimator.innovation_gate") ** 2,
            max_sample_age=f("estimator.max_sample_age"), time_jump_back=f("estimator.time_jump_back"),
            c_norm=f("estimator.cornering_stiffness"), shape=f("estimator.tyre_shape"),
            slip_peak=f("estimator.slip_peak"), model_noise=f("estimator.tyre_model_noise"),
            model_speed=f("estimator.model_speed"), gravity=f("gravity"),
            use_acceleration=bool(d["imu.use_acceleration"]), acc_timeout=f("input_timeout"),
            backend=str(d["estimator.backend"]), speed_noise=f("estimator.vehicle_speed_noise"),
        )
