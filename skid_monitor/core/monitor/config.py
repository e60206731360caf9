"""MonitorConfig: the monitor's settings, built once from the validated parameter table."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from skid_monitor.core.estimator import EstimatorConfig
from skid_monitor.core.estimator.tyre import peak_slip_angle
from skid_monitor.core.model import VehicleParams
from skid_monitor.core.params import Value, validate
from skid_monitor.errors import ParameterError

MAX_SPEED = 150.0  # m/s, plausibility limit of the vehicle speed and of a wheel's rim speed


@dataclass(frozen=True, slots=True)
class MonitorConfig:
    """Everything the monitor reads from the parameter table, SI units.

    The vehicle's and the estimator's keys are parsed by their owners (``vehicle``, ``estimator``);
    the fields below them are the monitor's own parameters, then values derived from them once.
    """

    vehicle: VehicleParams  # the car of eq. (23): geometry a, b, h, r_d, g
    estimator: EstimatorConfig  # the filter's settings (tyre shape, time_jump_back, use_acceleration)
    phi: float  # grip coefficient φ of the parameter (the road_friction topic overrides it while fresh)
    drive: str  # driven axle: rear | front | all
    steering_ratio: float  # steering-wheel to road-wheel angle
    vehicle_speed_always: bool  # vehicle_speed.use == "always": beside fresh wheel speeds too
    rate_hz: float  # Hz, cycle rate (run_offline's grid)
    input_timeout: float  # s, a required input silent for longer is stale
    friction_timeout: float  # s, road_friction older than this falls back to phi
    equations: str  # model.equations: corrected | printed
    v_lo: float  # m/s, lower end of the V_Xstab search
    v_hi: float  # m/s, upper end of the V_Xstab search
    v_min: float  # m/s, below this the car is not moving
    omega_min: float  # rad/s, below this |ω_z| the car is not rotating
    gate: str  # monitor.gate: rear_sliding | none
    gate_slip_angle: float  # rad, rear slip angle above which the rear axle slides
    gate_slip_angle_max: float  # rad, the sliding threshold never above this (the skid: 5°)
    gate_slip_ratio: float  # drive slip S_x above which the rear axle slides
    gate_peak_share: float  # share of the tyre's peak slip angle the gate also asks for (0: off)
    gate_lead_time: float  # s, look-ahead of the rear slip angle along its rate
    gate_forecast: bool  # the tyre model's forecast over gate_lead_time also counts (needs it > 0)
    hysteresis: float  # m/s, the flag holds while V ≥ V_Xstab − hysteresis
    min_on_time: float  # s, the flag stays up at least this long
    phi_from_sliding: bool  # use the friction in use while the rear axle slides on a road below φ
    phi_sliding_tau: float  # s, low-pass time constant of the friction in use
    learn_friction: bool  # friction.learn: the road's friction learned from the drive (grip.FrictionEstimator)
    friction_memory: float  # s, the learned friction relaxes toward the prior phi
    friction_bound_tau: float  # s, low-pass of the friction used without sliding (the lower bound)
    friction_bound_share: float  # the most of the road's friction a car uses without sliding
    friction_side_curve: bool  # the rear side force read along the filter's tyre curve
    friction_peak_std: float  # σ of the friction an axle at its peak uses, as a reading of μ
    slip_stiffness: float  # K_x/F_z of the driven tyres (0: no slip-slope reading)
    slip_shape: float  # C of their longitudinal curve
    slip_curvature: float  # E of their longitudinal curve
    learn_peak_slip: bool  # the rear tyre's peak slip angle per μ learned from steady holds
    peak_hold_time: float  # s, a steady hold this long is below the tyre's peak
    # derived once
    rear_drive: bool  # drive == "rear": the case eq. (23) models
    gated: bool  # gate != "none"
    max_wheel_speed: float  # rad/s, fastest plausible wheel (MAX_SPEED / r_d)
    peak_slip_per_mu: float  # rad, gate_peak_share · the tyre's peak slip angle at μ = 1

    @classmethod
    def from_params(cls, p: Mapping[str, Value]) -> MonitorConfig:
        """From a parameter mapping (validated here: defaults filled in, ParameterError on a bad value)."""
        p = validate(p)

        def number(name: str) -> float:
            v = p[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"{name}: expected a number, got {v!r}")
            return float(v)

        vehicle = VehicleParams.from_params(p)
        est = EstimatorConfig.from_params(p)
        gate_peak_share = number("monitor.gate_peak_share")
        return cls(
            vehicle=vehicle, estimator=est, phi=number("phi"), drive=str(p["drive"]),
            steering_ratio=number("steering_ratio"),
            vehicle_speed_always=p["vehicle_speed.use"] == "always", rate_hz=number("rate_hz"),
            input_timeout=number("input_timeout"), friction_timeout=number("friction_timeout"),
            equations=str(p["model.equations"]), v_lo=number("model.v_lo"), v_hi=number("model.v_hi"),
            v_min=number("model.v_min"), omega_min=number("model.omega_min"),
            gate=str(p["monitor.gate"]), gate_slip_angle=number("monitor.gate_slip_angle"),
            gate_slip_angle_max=number("monitor.gate_slip_angle_max"),
            gate_slip_ratio=number("monitor.gate_slip_ratio"), gate_peak_share=gate_peak_share,
            gate_lead_time=number("monitor.gate_lead_time"),
            gate_forecast=bool(p["monitor.gate_forecast"]) and number("monitor.gate_lead_time") > 0.0,
            hysteresis=number("monitor.hysteresis"),
            min_on_time=number("monitor.min_on_time"), phi_from_sliding=bool(p["monitor.phi_from_sliding"]),
            phi_sliding_tau=number("monitor.phi_sliding_tau"),
            learn_friction=bool(p["friction.learn"]), friction_memory=number("friction.memory"),
            friction_bound_tau=number("friction.bound_tau"), friction_peak_std=number("friction.peak_std"),
            friction_bound_share=number("friction.bound_share"),
            friction_side_curve=bool(p["friction.side_curve"]),
            slip_stiffness=number("friction.slip_stiffness"), slip_shape=number("friction.slip_shape"),
            slip_curvature=number("friction.slip_curvature"), learn_peak_slip=bool(p["friction.learn_peak_slip"]),
            peak_hold_time=number("friction.peak_hold_time"),
            rear_drive=p["drive"] == "rear", gated=p["monitor.gate"] != "none",
            max_wheel_speed=MAX_SPEED / vehicle.wheel_radius,
            peak_slip_per_mu=gate_peak_share * peak_slip_angle(1.0, est.shape, est.c_norm),
        )
