"""Truth simulator: the CommonRoad single-track drift model with sensors, for the scenario benchmark.

Vehicle: CommonRoad vehicle 2 (BMW 320i, rear-wheel drive: ``T_se = 0``), model
``vehicle_dynamics_std`` (Pacejka tyres with combined slip, front and rear wheel-spin states),
integrated with a fixed-step RK4 at ``STEP`` (1 kHz). Low-μ roads scale the tyres' peak friction
``p_dx1`` and ``p_dy1`` by μ / ``MU_NOMINAL`` (``MU_NOMINAL`` = p_dy1 of the dry tyre, 1.0489, so μ is the
lateral peak friction coefficient; the longitudinal peak is 1.119·μ, as in the dry tyre); μ above it (up to
``MU_MAX``) stands for racing tyres on a high-grip road (the same cornering stiffness: only the peak grows).

Signs: the CommonRoad model uses a right-handed ground frame with yaw counter-clockwise positive and
a positive steering angle turning left, the same as REP-103 / ISO 8855 (a positive road-wheel angle
gives a positive yaw rate and a positive lateral acceleration; ``test_sim`` checks this). The body
sideslip state β = atan(v_y / v_x) is positive when the velocity points to the left of the x axis.

Deviations from the stock vehicle-2 parameters (documented, needed by the manoeuvres): the steering
rate limit is raised from 0.4 to ``STEER_RATE_MAX`` rad/s road-wheel (an FMVSS 126 steering robot turns
the wheel much faster than 0.4 rad/s); the drive torque is limited to ``P_MAX`` at the rear wheels'
speed (engine power), so a spinning wheel stops gaining torque; the tyre's asymmetric terms
``SYMMETRIC_ZERO`` are zeroed (one axle stands for two mirrored tyres; mirrored manoeuvres give exactly
mirrored truth). The model has no air drag (``vehicle.kF`` = 0) and no roll: the accelerometer's
roll/pitch gravity leakage is added by the sensor model (``SensorSpec.roll_gradient``).

Limits: the tyre's cornering stiffness is proportional to load, so the car is neutral-steer
(``understeer_gradient()`` ≈ 0) and more eager to spin than a production car tuned to understeer;
both axles see the same μ (a μ change is in time, no per-axle μ-split); sensors have no latency.

Driver: the road-wheel angle follows the scenario's reference with a feed-forward + proportional
steering-rate controller; the longitudinal input is a PI speed controller until ``hold_until``, then
the scenario's acceleration command (the model turns positive acceleration into rear drive torque
m·R_w·a, so a large command on low μ spins the rear wheels). Optionally (``Scenario.recovery``, a
``Recovery``; off by default, so the scenario benchmark's manoeuvres are unchanged) the driver
catches a slide: once |β| > 4° it lifts and counter-steers on β and yaw rate after a 0.1 s reaction,
then blends back to the reference and holds the speed it has.

Truth label (``SimRun.skid``): the rear axle slides, |α_r| = |atan((v_y − b·r)/v_x)| > 5° (``ALPHA_SKID``; b: CG
to rear axle; v_y, r at the CG), counted only where |v_x| > ``V_TRUTH_MIN`` (1 m/s: standing and creeping
have no slip angle). ``SimRun.t_skid`` is its first moment (1 ms resolution). A large body sideslip in a
slow tight turn is geometry (β ≈ atan(b·tan δ / L) with no tyre sliding) and a sliding front axle is
understeer: neither is a skid. ``t_beta5`` (first |β| > 5°) stays a reported value.

Kinematic runs (``Scenario.motion``): the dynamic models do not reverse, and below ~0.2 m/s they blend into
a kinematic model that ties the wheels to the road, so reversing (``"kinematic"``: tyres rolling without
slip along a prescribed signed speed ``Scenario.speed``) and a standing car with spinning drive wheels
(``"standing"``: the body at rest, the rear wheels' circumferential speed ``Scenario.rear_spin``) are
generated kinematically, with the same sensor models. Wheel-speed sensors report the speed's magnitude
(no direction), as most ABS sensors (the dynamic models never turn a wheel backwards: a hub sliding
backwards in a spin reads 0). ``Scenario.wheel_spikes`` adds bumps and potholes to the wheel-speed
signals (a wheel's speed briefly off by a share), not to the body.

API: ``simulate(scenario, seed=0, sensors=SensorSpec()) -> SimRun``; ``SimRun.reseeded(seed)`` (the same
trajectory, the sensors of another noise seed); ``Recovery``; ``standard_power_oversteer()``,
``standard_steady_bend()``; ``SimRun.samples`` (time-ordered monitor samples), ``SimRun.truth``
(``Truth``, 100 Hz arrays), ``SimRun.t_skid``, ``SimRun.t_beta5``, ``SimRun.params()``; ``rear_slip_angle()``,
``skid_onset()`` (the truth criterion on any trajectory, also used by ``sim.multibody``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from skid_monitor.core import kinematics
from skid_monitor.core.samples import Acceleration, RoadFriction, Sample, Steering, WheelSpeeds, YawRate
from skid_monitor.errors import UserError

G = 9.81  # m/s², the model's gravity
STEP = 1e-3  # s, integration step
TRUTH_DT = 0.01  # s, truth arrays at 100 Hz
MU_NOMINAL = 1.0489  # lateral peak friction of the dry CommonRoad tyre (p_dy1)
MU_MIN, MU_MAX = 0.05, 2.0  # the road's μ a scenario may have (above 1.05: racing tyres, a high-grip road)
STEER_RATE_MAX = 1.5  # rad/s road-wheel, raised from the stock 0.4 rad/s
P_MAX = 110e3  # W, drive power limit at the rear wheels (BMW 320i)
ALPHA_SKID = math.radians(5.0)  # truth label: |α_r| above this is a skid (the rear axle slides)
V_TRUTH_MIN = 1.0  # m/s: α_r is judged only where |v_x| exceeds this (no slip angle when standing)
BETA_SKID = math.radians(5.0)  # reported only: t_beta5 is the first |β| above this (no longer the label)
# Asymmetric terms of the ADAMS tyre (side force from drive slip, slip-angle offsets of the combined-slip
# reductions) are zeroed: a mirrored manoeuvre then gives exactly mirrored truth, and a straight run with
# the wheel held straight stays straight even with the rear wheels spinning.
SYMMETRIC_ZERO = ("r_vy1", "r_vy3", "r_hx1", "r_hy1", "r_by3")
Knots = tuple[tuple[float, float], ...]


@lru_cache(maxsize=1)
def _base_params():
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

    return parameters_vehicle2()


def model_params(mu: float = MU_NOMINAL):
    """CommonRoad vehicle-2 parameters (a fresh copy) with the tyres scaled to peak friction ``mu``."""
    import copy

    p = copy.deepcopy(_base_params())
    p.steering.v_max = STEER_RATE_MAX
    p.steering.v_min = -STEER_RATE_MAX
    for name in SYMMETRIC_ZERO:  # one axle stands for a left and a mirrored right tyre
        setattr(p.tire, name, 0.0)
    _set_mu(p, mu)
    return p


def _set_mu(p, mu: float) -> None:
    base = _base_params().tire
    p.tire.p_dx1 = base.p_dx1 * mu / MU_NOMINAL
    p.tire.p_dy1 = base.p_dy1 * mu / MU_NOMINAL


def vehicle_params(p=None) -> dict[str, float | str]:
    """The simulated car as skid_monitor parameters (SI). h is the sprung-mass CG height h_s, which the
    model's load transfer uses; there is no air drag in the model (kF = 0)."""
    p = _base_params() if p is None else p
    return {
        "vehicle.mass": float(p.m),
        "vehicle.a": float(p.a),
        "vehicle.wheelbase": float(p.a + p.b),
        "vehicle.cg_height": float(p.h_s),
        "vehicle.wheel_radius": float(p.R_w),
        "vehicle.yaw_radius_of_gyration": math.sqrt(p.I_z / p.m),
        "vehicle.track_width": 0.5 * float(p.T_f + p.T_r),
        "vehicle.kF": 0.0,
        "vehicle.c_y": 0.0,
        "drive": "rear",
    }


def tyre_profile(p=None) -> dict[str, float]:
    """The monitor's tyre model fitted to the simulated car's (estimator.* parameters): the CommonRoad
    lateral tyre is F_y = D·sin(C·atan(B·α − E·(…))) with E = p_ey1 ≈ 0 and B·C·D = |p_ky1|·F_z, the
    filter's F_y = D·sin(C·atan(B·α)) with C_α = c·F_z: c = |p_ky1|, C = p_cy1 (the same curve, as an
    installer fits the tyre of a real car)."""
    t = (_base_params() if p is None else p).tire
    return {"estimator.cornering_stiffness": abs(float(t.p_ky1)), "estimator.tyre_shape": float(t.p_cy1)}


def cornering_stiffness_per_load() -> float:
    """Linear cornering stiffness of the tyre per unit vertical load, 1/rad (|p_ky1|)."""
    return abs(float(_base_params().tire.p_ky1))


def understeer_gradient() -> float:
    """K of r_ss = v·δ / (L·(1 + K·v²)), s²/m², from the tyres' linear cornering stiffness and the
    static axle loads (the CommonRoad tyre's stiffness is proportional to load, so K is ~0: neutral)."""
    p = _base_params()
    L = p.a + p.b
    c = cornering_stiffness_per_load()
    c_f = c * p.m * G * p.b / L
    c_r = c * p.m * G * p.a / L
    k_us = p.m / L * (p.b / c_f - p.a / c_r)  # rad / (m/s²)
    return k_us / L


# ----------------------------------------------------------------------------------------------------
# Scenarios


def _interp(knots: Knots, t: np.ndarray) -> np.ndarray:
    ts = np.array([k[0] for k in knots], dtype=float)
    vs = np.array([k[1] for k in knots], dtype=float)
    return np.interp(t, ts, vs)


@dataclass(frozen=True)
class Recovery:
    """An optional driver that catches a slide (``Scenario.recovery``; off by default).

    Once the true |β| exceeds ``beta_on`` the driver reacts after ``reaction`` s: it lifts (the
    acceleration command is at most ``accel``, 0 = no drive torque) and adds a counter-steer to the
    reference, δ_cmd = δ_ref + k_beta·β − k_r·(r − r_ref) with r_ref = v_x·tan(δ_ref) / L (the path's
    yaw rate), saturated at the steering limit (REP-103 signs: a tail out to the right in a left bend
    has β < 0 and an excess r > 0, both steer right, δ < 0, toward the velocity vector). When
    |β| < ``beta_off`` and |r − r_ref| < ``r_off`` the counter-steer blends out linearly over ``blend``
    s, and the PI speed controller takes over and holds the speed the car had at that moment (the
    driver drives on; the scenario's ``accel`` profile is no longer used). One catch per slide: a new
    |β| > ``beta_on`` engages it again.
    """

    beta_on: float = math.radians(4.0)  # rad, |β| that the driver notices
    reaction: float = 0.1  # s, from noticing to acting (an attentive driver)
    k_beta: float = 1.0  # rad/rad, counter-steer per sideslip
    k_r: float = 0.3  # rad per rad/s, counter-steer per excess yaw rate
    accel: float = 0.0  # m/s², the lifted throttle (at most this while catching)
    beta_off: float = math.radians(1.0)  # rad, caught below this ...
    r_off: float = 0.1  # rad/s, ... and this excess yaw rate
    blend: float = 1.0  # s, counter-steer blended out over this, back to the reference


@dataclass(frozen=True)
class Scenario:
    """One manoeuvre. Profiles are piecewise-linear knots (t s, value); outside them the end values hold.

    ``steer``: road-wheel angle reference (rad, positive left). ``accel``: longitudinal command (m/s²)
    used from ``hold_until`` on; before that a PI controller holds ``v_target`` (default ``v0``).
    ``mu``: road friction over time (a single knot for a uniform road). ``t_event``: when the
    manoeuvre itself starts (throttle, steer step, μ drop), s. ``friction_topic``: also emit the
    true μ as RoadFriction samples at 10 Hz (a friction estimator); else the monitor's ``phi``
    parameter is μ at t = 0. ``a_drive_max``: the engaged gear's drive force limit / mass (the model's
    own limit is its power-shaped a_max·v_switch / v). ``recovery``: a driver that counter-steers and
    lifts when the car slides (``Recovery``); None (default) keeps to the reference and the command.
    ``brake_front``: front share of the torque of a negative command (None: the car's brake balance
    ``T_sb``; 0: engine braking on the rear wheels only, a lift-off). ``motion``: ``"dynamic"`` (the
    vehicle model), ``"kinematic"`` (rolling without slip at the signed ``speed`` profile, m/s: reversing)
    or ``"standing"`` (the body at rest, the rear wheels at circumferential speed ``rear_spin``, m/s, left
    = mean·(1 + ``spin_split``), right = mean·(1 − ``spin_split``): an open differential). ``wheel_spikes``:
    bumps and potholes in the wheel-speed signals, (t s, wheel 0..3 = FL FR RL RR, share, duration s):
    that wheel's signal is off by ``share`` of its speed over the duration (half a sine).
    """

    name: str
    kind: str
    duration: float
    v0: float
    steer: Knots
    mu: Knots = ((0.0, 0.9),)
    accel: Knots = ((0.0, 0.0),)
    hold_until: float = math.inf
    v_target: float | None = None
    t_event: float = 0.0
    friction_topic: bool = False
    a_drive_max: float = math.inf  # m/s², drive force limit of the engaged gear (/ mass)
    description: str = ""
    recovery: Recovery | None = None  # a driver that catches a slide (None: keeps to the reference)
    brake_front: float | None = None  # front share of braking (None: the car's T_sb; 0: engine braking)
    motion: str = "dynamic"  # "dynamic", "kinematic" (reversing, rolling without slip) or "standing"
    speed: Knots = ()  # m/s, signed speed of a kinematic run (negative: reversing)
    rear_spin: Knots = ()  # m/s, rear wheels' mean circumferential speed of a standing run
    spin_split: float = 0.0  # standing: left/right rear = mean·(1 ± spin_split)
    wheel_spikes: tuple[tuple[float, int, float, float], ...] = ()  # (t, wheel, share, duration)

    def mirrored(self, suffix: str = "_right") -> Scenario:
        """The same manoeuvre to the other side (steering negated)."""
        return replace(self, name=self.name + suffix, steer=tuple((t, -d) for t, d in self.steer))

    @property
    def mu0(self) -> float:
        return float(_interp(self.mu, np.array([0.0]))[0])


def standard_steady_bend(mu: float = 0.5, v: float = 15.0, radius: float = 60.0, left: bool = True) -> Scenario:
    """Constant-speed bend that stays stable: steer ramp in over 1 s, then hold, 8 s."""
    L = _base_params().a + _base_params().b
    d = math.atan(L / radius) * (1 if left else -1)
    return Scenario(
        name=f"steady_bend_mu{mu:g}", kind="steady_bend", duration=8.0, v0=v,
        steer=((0.0, 0.0), (0.5, 0.0), (1.5, d)), mu=((0.0, mu),), t_event=0.5,
        description=f"{v * 3.6:.0f} km/h, R≈{radius:g} m, μ={mu:g}, a_y≈{v * v / radius / (mu * G):.2f}·μg",
    )


def standard_power_oversteer(mu: float = 0.3, v: float = 12.0, ay_share: float = 0.5, throttle: float | None = None,
                             left: bool = True) -> Scenario:
    """Bend on low μ at ``ay_share`` of the grip (R = v² / (ay_share·μ·g)), speed held; at t = 3 s a
    throttle ramp (0.2 s) to ``throttle`` m/s² (default: full, the model's power-shaped limit
    11.5·7.319/v, about first gear of a 320i), lifted after 2 s. The driver keeps the steering (no
    correction): the rear wheels spin up and the rear axle slides out (|β| > 5°)."""
    p = _base_params()
    radius = v * v / (ay_share * mu * G)
    d = math.atan((p.a + p.b) / radius) * (1 if left else -1)
    t_on = 3.0
    a = p.longitudinal.a_max * p.longitudinal.v_switch / v if throttle is None else throttle
    return Scenario(
        name=f"power_oversteer_mu{mu:g}", kind="power_oversteer", duration=5.5, v0=v,
        steer=((0.0, 0.0), (0.5, 0.0), (1.5, d)), mu=((0.0, mu),),
        accel=((t_on, 0.0), (t_on + 0.2, a), (t_on + 2.0, a), (t_on + 2.2, 0.0)), hold_until=t_on, t_event=t_on,
        description=f"{v * 3.6:.0f} km/h, R={radius:.0f} m, μ={mu:g}, throttle {a:.1f} m/s² at {t_on:g} s",
    )


# ----------------------------------------------------------------------------------------------------
# Sensors


@dataclass(frozen=True)
class SensorSpec:
    """Rates (Hz), noise (1σ), biases and quantisation of the simulated sensors, SI units.

    Wheel speeds: CAN-style signal of the wheel's circumferential speed in ``wheel_quant`` m/s steps
    (0.0625 km/h), white noise ``wheel_noise`` m/s, each wheel's true radius off by N(0, ``wheel_radius_tol``)
    relative (tyre wear, pressure). Yaw rate: constant bias ``yaw_bias`` rad/s with a seeded sign, noise.
    IMU: the body acceleration plus the gravity leakage of body roll and pitch (roll/pitch angle =
    gradient · acceleration), a constant bias and noise. Phases (s) offset the channels' clocks.
    """

    wheel_rate: float = 50.0
    wheel_quant: float = 0.0625 / 3.6
    wheel_noise: float = 0.01
    wheel_radius_tol: float = 0.001
    wheel_phase: float = 0.003
    yaw_rate: float = 100.0
    yaw_bias: float = math.radians(0.3)
    yaw_noise: float = math.radians(0.1)
    yaw_quant: float = math.radians(0.01)
    yaw_phase: float = 0.001
    steer_rate: float = 100.0
    steer_noise: float = 0.0003
    steer_quant: float = math.radians(0.1) / 16.0  # 0.1° steering-wheel resolution, ratio 16
    steer_phase: float = 0.002
    imu_rate: float = 100.0
    accel_noise: float = 0.05
    accel_bias: float = 0.03
    roll_gradient: float = math.radians(4.0) / G  # rad per m/s² of lateral acceleration
    pitch_gradient: float = math.radians(1.5) / G  # rad per m/s² of longitudinal acceleration
    imu_phase: float = 0.001
    friction_rate: float = 10.0

    @classmethod
    def ideal(cls) -> SensorSpec:
        """No noise, bias, quantisation or radius error (for checks of the pipeline)."""
        return cls(wheel_quant=0.0, wheel_noise=0.0, wheel_radius_tol=0.0, yaw_bias=0.0, yaw_noise=0.0,
                   yaw_quant=0.0, steer_noise=0.0, steer_quant=0.0, accel_noise=0.0, accel_bias=0.0,
                   roll_gradient=0.0, pitch_gradient=0.0)


def _quant(x: np.ndarray, q: float) -> np.ndarray:
    return np.round(x / q) * q if q > 0 else x


# ----------------------------------------------------------------------------------------------------
# Results


@dataclass
class Truth:
    """True state at 100 Hz (arrays of equal length), SI, REP-103 signs.

    ``s_x``: rear-axle drive slip, MODEL.md eq. (3), 1 − v_x / (R_w·ω_rear). ``delta1``: front-axle drift
    angle, −s·atan((v_y + a·r)/v_x) with s = sign(r); ``alpha_r``: the rear axle's, −s·atan((v_y − b·r)/v_x)
    (both NaN where |v_x| ≤ ``V_TRUTH_MIN``; the skid label is |alpha_r| > 5°). ``delta``: road-wheel angle;
    ``a_x``, ``a_y``: body accelerations; ``mu``: the road's μ under the car at each sample (both axles and
    all four tyres: the models have one μ; a patch edge passes in the scenario's ramp), the truth the
    monitor's friction estimate is scored against.
    """

    t: np.ndarray
    v_x: np.ndarray
    v_y: np.ndarray
    r: np.ndarray
    beta: np.ndarray
    s_x: np.ndarray
    delta1: np.ndarray
    alpha_r: np.ndarray
    delta: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    omega_r: np.ndarray
    mu: np.ndarray

    def at(self, name: str, t: np.ndarray | float) -> np.ndarray:
        """Truth ``name`` linearly interpolated at times ``t``."""
        return np.interp(t, self.t, getattr(self, name))


@dataclass
class Trace:
    """The 1 kHz trajectory the sensors are sampled from (SI, REP-103). ``wheels``: the four wheels'
    circumferential speeds (FL, FR, RL, RR, m/s) when the model has them (multi-body), else None (the
    front wheels then roll at the kinematic speed of their hubs, the rear ones at R_w·ω_r ∓ r·T_r/2).
    ``leak``: the accelerometer's gravity leakage from the model's own pitch and roll (multi-body), else
    None (then ``SensorSpec.roll_gradient``/``pitch_gradient`` make it)."""

    t: np.ndarray
    delta: np.ndarray
    v_x: np.ndarray
    v_y: np.ndarray
    r: np.ndarray
    omega_r: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    mu: np.ndarray
    wheels: np.ndarray | None = None
    spin_split: float = 0.0  # standing runs: left/right rear = mean·(1 ± spin_split)
    leak: np.ndarray | None = None  # (n, 2) gravity through the body's own pitch and roll into the IMU's x, y, m/s²
    reverses: bool = False  # the wheels may turn backwards (kinematic runs); else, as in the models, never
    beta: np.ndarray | None = None  # the model's own sideslip state (std), else atan2(v_y, |v_x|)


@dataclass
class SimRun:
    """One simulated drive: the monitor's input samples and the truth they came from."""

    scenario: Scenario
    samples: list[Sample]
    truth: Truth
    t_beta5: float | None  # first time |β| > 5° (1 ms resolution), None if never; reported, not the label
    mu: float  # μ at t = 0 (the monitor's phi)
    vehicle: dict[str, float | str]
    seed: int = 0
    max_beta: float = 0.0  # rad, max |β| over the run
    cpu_seconds: float = 0.0
    notes: dict[str, float] = field(default_factory=dict)
    t_skid: float | None = None  # first time |α_r| > 5° with |v_x| > V_TRUTH_MIN (1 ms), None if never
    max_alpha_r: float = 0.0  # rad, max |α_r| where |v_x| > V_TRUTH_MIN
    sim: str = "std"  # which simulator: "std" (single-track drift) or "mb" (multi-body)
    trace: Trace | None = field(default=None, repr=False, compare=False)  # 1 kHz, for reseeded()
    sensors: SensorSpec | None = field(default=None, repr=False)

    @property
    def skid(self) -> bool:
        """Truth label: the rear axle slid, |α_r| > 5° at some time with |v_x| > 1 m/s."""
        return self.t_skid is not None

    def params(self) -> dict[str, float | str]:
        """skid_monitor parameter overrides for the simulated car (vehicle.*, drive, phi = μ at t = 0)."""
        return {**self.vehicle, "phi": float(self.mu)}

    def reseeded(self, seed: int, sensors: SensorSpec | None = None) -> SimRun:
        """The same trajectory with the sensor samples of noise seed ``seed`` (bit-identical to
        simulating again with that seed)."""
        if self.trace is None:
            raise ValueError("this SimRun has no trace to resample")
        sp = (self.sensors or SensorSpec()) if sensors is None else sensors
        samples = sensor_samples(sp, np.random.default_rng(seed), self.trace, _geometry(self.vehicle),
                                 self.scenario.friction_topic, self.scenario.wheel_spikes)
        return replace(self, samples=samples, seed=seed, sensors=sp)


# ----------------------------------------------------------------------------------------------------
# The truth criterion


def rear_slip_angle(v_x: np.ndarray, v_y: np.ndarray, r: np.ndarray, b: float) -> np.ndarray:
    """The rear axle's slip angle atan((v_y − b·r)/v_x), rad (REP-103 sign, not oriented), from the CG's
    velocity and yaw rate; NaN where |v_x| ≤ ``V_TRUTH_MIN`` (standing or creeping: no slip angle). For a
    car reversing (v_x < 0) it is the angle between the rear axle's velocity and the car's axis, the same
    magnitude as driving forward along that velocity."""
    v_x, v_y, r = np.asarray(v_x, float), np.asarray(v_y, float), np.asarray(r, float)
    ok = np.abs(v_x) > V_TRUTH_MIN
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, kinematics.axle_angle(np.where(ok, v_x, 1.0), v_y, r, -b, np.arctan), np.nan)


def skid_onset(t: np.ndarray, v_x: np.ndarray, v_y: np.ndarray, r: np.ndarray, b: float) -> float | None:
    """First time the rear axle slides, |α_r| > ``ALPHA_SKID`` (where |v_x| > ``V_TRUTH_MIN``); None if never."""
    a = np.abs(rear_slip_angle(v_x, v_y, r, b))
    over = np.flatnonzero(np.nan_to_num(a, nan=0.0) > ALPHA_SKID)
    return float(t[over[0]]) if over.size else None


def make_truth(tt: np.ndarray, delta: np.ndarray, v_x: np.ndarray, v_y: np.ndarray, r: np.ndarray,
               omega_r: np.ndarray, a_x: np.ndarray, a_y: np.ndarray, mu: np.ndarray, R: float, a: float,
               b: float, beta: np.ndarray | None = None) -> tuple[Truth, dict[str, float | None]]:
    """Truth at 100 Hz from a 1 kHz trajectory, and the run's labels: t_skid, t_beta5, max_alpha_r, max_beta.
    ``beta``: the model's sideslip state if it has one, else atan2(v_y, |v_x|) (a reversing car's
    relative to its direction of travel)."""
    if beta is None:
        beta = kinematics.sideslip(np.abs(v_x), v_y, np.arctan2)
    s = np.where(r >= 0.0, 1.0, -1.0)
    ok = np.abs(v_x) > V_TRUTH_MIN
    with np.errstate(divide="ignore", invalid="ignore"):
        vx_ok = np.where(ok, v_x, 1.0)
        delta1 = np.where(ok, kinematics.front_slip_angle(vx_ok, v_y, r, a, s, np.arctan), np.nan)
        alpha_r = np.where(ok, kinematics.rear_slip_angle(vx_ok, v_y, r, b, s, np.arctan), np.nan)
        v_circ = R * omega_r
        s_x = np.where(v_circ > 0.1, kinematics.drive_slip(v_x, v_circ), np.nan)
    over = np.flatnonzero(np.abs(beta) > BETA_SKID)
    a_abs = np.abs(np.nan_to_num(alpha_r, nan=0.0))
    labels: dict[str, float | None] = {
        "t_skid": skid_onset(tt, v_x, v_y, r, b),
        "t_beta5": float(tt[over[0]]) if over.size else None,
        "max_alpha_r": float(np.max(a_abs)) if a_abs.size else 0.0,
        "max_beta": float(np.max(np.abs(beta))),
        "max_s_x": float(np.nanmax(s_x)) if np.isfinite(s_x).any() else math.nan,
    }
    k = round(TRUTH_DT / STEP)
    sl = slice(0, len(tt), k)
    truth = Truth(t=tt[sl], v_x=v_x[sl], v_y=v_y[sl], r=r[sl], beta=beta[sl], s_x=s_x[sl], delta1=delta1[sl],
                  alpha_r=alpha_r[sl], delta=delta[sl], a_x=a_x[sl], a_y=a_y[sl], omega_r=omega_r[sl],
                  mu=mu[sl])
    return truth, labels


def finish_run(sc: Scenario, seed: int, sensors: SensorSpec, trace: Trace, p, sim: str, cpu0: float,
               notes: dict[str, float] | None = None, accel_scale: float | None = None) -> SimRun:
    """Truth, labels and the sensor samples of a simulated trajectory (shared by both simulators).

    ``SimRun.vehicle`` is the car's profile as an installer would set it: ``vehicle_params``, the
    fitted tyre (``tyre_profile``) and the accelerometer's roll leakage ``accel_scale`` as
    ``estimator.accel_scale_prior`` (None: G·``sensors.roll_gradient``, the sensor model's)."""
    import time

    tr = trace
    truth, lab = make_truth(tr.t, tr.delta, tr.v_x, tr.v_y, tr.r, tr.omega_r, tr.a_x, tr.a_y, tr.mu,
                            float(p.R_w), float(p.a), float(p.b), tr.beta)
    k = G * sensors.roll_gradient if accel_scale is None else accel_scale
    veh = {**vehicle_params(p), **tyre_profile(p), "estimator.accel_scale_prior": float(k)}
    samples = sensor_samples(sensors, np.random.default_rng(seed), tr, _geometry(veh, p), sc.friction_topic,
                             sc.wheel_spikes)
    max_s_x = lab["max_s_x"]
    all_notes = {"max_s_x": math.nan if max_s_x is None else float(max_s_x), **(notes or {})}
    return SimRun(scenario=sc, samples=samples, truth=truth, t_beta5=lab["t_beta5"], mu=float(tr.mu[0]),
                  vehicle=veh, seed=seed, max_beta=float(lab["max_beta"] or 0.0),
                  cpu_seconds=time.process_time() - cpu0, notes=all_notes, t_skid=lab["t_skid"],
                  max_alpha_r=float(lab["max_alpha_r"] or 0.0), sim=sim, trace=trace, sensors=sensors)


# ----------------------------------------------------------------------------------------------------
# Simulation


def _rk4_step(f, x: list[float], u: list[float], p, h: float) -> tuple[list[float], list[float]]:
    k1 = f(x, u, p)  # f only clamps x[7], x[8] at 0, which they already are
    k2 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=False)], u, p)
    k3 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=False)], u, p)
    k4 = f([xi + h * ki for xi, ki in zip(x, k3, strict=False)], u, p)
    xn = [xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=False)]
    xn[7] = max(0.0, xn[7])
    xn[8] = max(0.0, xn[8])
    return xn, k1


def _recovery_steer(rec: Recovery, t: float, x: list[float], d_ref: float, dd_ref: float, w: float,
                    t_notice: float | None, L: float, k_steer: float, d_lim: float):
    """One step of the recovery driver: (steering-rate input, counter-steer share w, t_notice, released)."""
    beta, r, v_x = x[6], x[5], x[3] * math.cos(x[6])
    r_ref = v_x * math.tan(d_ref) / L
    released = False
    if t_notice is None:
        if abs(beta) > rec.beta_on:
            t_notice = t
    elif t >= t_notice + rec.reaction and abs(beta) < rec.beta_off and abs(r - r_ref) < rec.r_off:
        t_notice, released = None, True
    if t_notice is not None:
        if t >= t_notice + rec.reaction:
            w = 1.0
    else:
        w = max(0.0, w - STEP / rec.blend) if rec.blend > 0 else 0.0
    d_cmd = d_ref + w * (rec.k_beta * beta - rec.k_r * (r - r_ref))
    d_cmd = min(max(d_cmd, -d_lim), d_lim)
    return dd_ref * (1.0 - w) + k_steer * (d_cmd - x[2]), w, t_notice, released


MOTIONS = ("dynamic", "kinematic", "standing")


def check_scenario(sc: Scenario) -> None:
    """Raise UserError when the scenario cannot be simulated (one line, with the reason)."""
    if not (0.0 < sc.duration <= 600.0):
        raise UserError(f"scenario {sc.name!r}: duration must be in (0, 600] s, got {sc.duration:g}")
    if sc.motion not in MOTIONS:
        raise UserError(f"scenario {sc.name!r}: motion must be one of {', '.join(MOTIONS)}, got {sc.motion!r}")
    if sc.motion == "dynamic" and not (3.0 <= sc.v0 <= 50.0):  # below ~3 m/s the stiff wheels need a smaller step
        raise UserError(f"scenario {sc.name!r}: v0 must be in [3, 50] m/s, got {sc.v0:g}")
    profiles = [("steer", sc.steer), ("mu", sc.mu), ("accel", sc.accel)]
    if sc.motion == "kinematic":
        profiles.append(("speed", sc.speed))
    if sc.motion == "standing":
        profiles.append(("rear_spin", sc.rear_spin))
    for label, knots in profiles:
        if not knots:
            raise UserError(f"scenario {sc.name!r}: {label} profile is empty")
        ts = [k[0] for k in knots]
        if any(b < a for a, b in itertools.pairwise(ts)):
            raise UserError(f"scenario {sc.name!r}: {label} knots must be in time order")
        if not all(math.isfinite(k[0]) and math.isfinite(k[1]) for k in knots):
            raise UserError(f"scenario {sc.name!r}: {label} profile has a non-finite value")
    if any(not (MU_MIN <= m <= MU_MAX) for _, m in sc.mu):
        raise UserError(f"scenario {sc.name!r}: μ must be in [{MU_MIN:g}, {MU_MAX:g}]")
    if sc.motion == "kinematic" and any(abs(v) > 8.0 for _, v in sc.speed):
        raise UserError(f"scenario {sc.name!r}: a kinematic run's |speed| must be ≤ 8 m/s (no tyre slip modelled)")
    if sc.motion == "standing" and (any(v < 0.0 for _, v in sc.rear_spin) or not (0.0 <= sc.spin_split <= 1.0)):
        raise UserError(f"scenario {sc.name!r}: rear_spin must be ≥ 0 and spin_split in [0, 1]")
    for t, wheel, share, dur in sc.wheel_spikes:
        if wheel not in (0, 1, 2, 3) or not (dur > 0.0) or not (-1.0 <= share <= 1.0) or not math.isfinite(t):
            raise UserError(f"scenario {sc.name!r}: a wheel spike is (t, wheel 0..3, share in [-1, 1], duration > 0)")
    if sc.brake_front is not None and not (0.0 <= sc.brake_front <= 1.0):
        raise UserError(f"scenario {sc.name!r}: brake_front must be in [0, 1]")


def simulate(scenario: Scenario, seed: int = 0, sensors: SensorSpec | None = None) -> SimRun:
    """Integrate ``scenario`` at 1 kHz and produce sensor samples and truth (seeded noise)."""
    import time

    check_scenario(scenario)
    sensors = SensorSpec() if sensors is None else sensors
    if scenario.motion != "dynamic":
        return simulate_kinematic(scenario, seed, sensors, sim="std")

    from vehiclemodels.init_std import init_std
    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    cpu0 = time.process_time()
    sc = scenario
    n = round(sc.duration / STEP)
    tt = np.arange(n + 1) * STEP
    d_ref = _interp(sc.steer, tt)
    dd_ref = np.gradient(d_ref, STEP)
    a_cmd = _interp(sc.accel, tt)
    mu_t = _interp(sc.mu, tt)
    v_tgt = sc.v0 if sc.v_target is None else sc.v_target

    p = model_params(float(mu_t[0]))
    lf, lr, R, m = p.a, p.b, p.R_w, p.m
    L = lf + lr
    T_sb = float(p.T_sb)
    d0 = float(d_ref[0])
    x = init_std([0.0, 0.0, d0, sc.v0, 0.0, sc.v0 * math.tan(d0) / L, 0.0], p)
    x = [float(v) for v in x]

    X = np.empty((n + 1, 9))
    F = np.zeros((n + 1, 9))
    U = np.zeros(n + 1)
    integ = 0.0
    mu_now = float(mu_t[0])
    k_steer, kp, ki = 25.0, 1.5, 0.5
    rec = sc.recovery
    t_notice = None  # recovery driver: when |β| > beta_on was noticed (None: not catching)
    w = 0.0  # recovery driver: share of the counter-steer, 0..1
    hold_after = math.inf  # recovery driver: from this time on, hold v_tgt again (set at the release)
    d_lim = float(p.steering.max)
    for i in range(n + 1):
        X[i] = x
        if mu_t[i] != mu_now:
            mu_now = float(mu_t[i])
            _set_mu(p, mu_now)
        if rec is None:
            u_s = float(dd_ref[i]) + k_steer * (float(d_ref[i]) - x[2])
        else:
            u_s, w, t_notice, released = _recovery_steer(rec, float(tt[i]), x, float(d_ref[i]), float(dd_ref[i]),
                                                         w, t_notice, L, k_steer, d_lim)
            if released:  # drive on at the speed the car has now
                hold_after, v_tgt = float(tt[i]), x[3] * math.cos(x[6])
                integ = 0.0
        commanded = not (tt[i] < sc.hold_until or tt[i] >= hold_after)
        if not commanded:
            err = v_tgt - x[3] * math.cos(x[6])
            integ = min(max(integ + ki * err * STEP, -3.0), 3.0)
            u_a = kp * err + integ
        else:
            u_a = float(a_cmd[i])
        if rec is not None and t_notice is not None and tt[i] >= t_notice + rec.reaction:
            u_a = min(u_a, rec.accel)  # lift
        if u_a > 0.0:  # engine power at the rear wheels: T·ω ≤ P_MAX
            u_a = min(u_a, sc.a_drive_max, P_MAX / (m * R * max(x[8], 1.0)))
        if sc.brake_front is not None:  # the scenario's own braking split while its command applies
            p.T_sb = sc.brake_front if commanded else T_sb
        U[i] = u_a
        if i == n:
            F[i] = vehicle_dynamics_std(list(x), [u_s, u_a], p)
            break
        x, F[i] = _rk4_step(vehicle_dynamics_std, x, [u_s, u_a], p, STEP)
        if not all(math.isfinite(v) for v in x):
            raise UserError(f"simulation of {sc.name!r} diverged at t = {tt[i]:.3f} s")
    p.T_sb = T_sb

    delta, v, r, beta, om_r = X[:, 2], X[:, 3], X[:, 5], X[:, 6], X[:, 8]
    v_x, v_y = v * np.cos(beta), v * np.sin(beta)
    d_v, d_beta = F[:, 3], F[:, 6]
    a_x = d_v * np.cos(beta) - v * np.sin(beta) * (d_beta + r)
    a_y = d_v * np.sin(beta) + v * np.cos(beta) * (d_beta + r)
    trace = Trace(t=tt, delta=delta, v_x=v_x, v_y=v_y, r=r, omega_r=om_r, a_x=a_x, a_y=a_y, mu=mu_t, beta=beta)
    return finish_run(sc, seed, sensors, trace, p, "std", cpu0, {"max_u": float(np.max(U))})


def simulate_kinematic(sc: Scenario, seed: int = 0, sensors: SensorSpec | None = None, sim: str = "std",
                       accel_scale: float | None = None) -> SimRun:
    """A kinematic run (``Scenario.motion``): reversing or slow rolling without tyre slip (the rear axle's
    velocity along the car: v_y = b·r, r = v·tan δ / L, so α_r = 0 while β = atan(b·tan δ / L)), or a car
    standing with its rear wheels spinning (v = 0, ω_r = ``rear_spin`` / R_w). The road-wheel angle follows
    the steering reference through the same rate limit as the driver of the dynamic model."""
    import time

    check_scenario(sc)
    sensors = SensorSpec() if sensors is None else sensors
    cpu0 = time.process_time()
    n = round(sc.duration / STEP)
    tt = np.arange(n + 1) * STEP
    p = model_params(float(_interp(sc.mu, np.array([0.0]))[0]))
    L, b, R = float(p.a + p.b), float(p.b), float(p.R_w)
    d_ref = _interp(sc.steer, tt)
    delta = np.empty(n + 1)
    d = float(d_ref[0])
    for i in range(n + 1):  # rate-limited tracking of the reference
        delta[i] = d
        d += float(np.clip(d_ref[min(i + 1, n)] - d, -STEER_RATE_MAX * STEP, STEER_RATE_MAX * STEP))
    mu_t = _interp(sc.mu, tt)
    if sc.motion == "standing":
        v = np.zeros(n + 1)
        om_r = _interp(sc.rear_spin, tt) / R
    else:
        v = _interp(sc.speed, tt)
        om_r = v / R  # signed: a reversing car's wheels turn backwards (its S_x truth is NaN)
    r = v * np.tan(delta) / L
    v_x, v_y = v, b * r
    a_x = np.gradient(v_x, STEP) - r * v_y
    a_y = np.gradient(v_y, STEP) + r * v_x
    trace = Trace(t=tt, delta=delta, v_x=v_x, v_y=v_y, r=r, omega_r=om_r, a_x=a_x, a_y=a_y, mu=mu_t,
                  spin_split=sc.spin_split if sc.motion == "standing" else 0.0, reverses=True)
    return finish_run(sc, seed, sensors, trace, p, sim, cpu0, accel_scale=accel_scale)


def _geometry(veh: dict[str, float | str], p=None) -> tuple[float, float, float, float]:
    """(R_w, a, T_f, T_r) of the simulated car for the wheel-speed sensors."""
    p = _base_params() if p is None else p
    return float(veh["vehicle.wheel_radius"]), float(veh["vehicle.a"]), float(p.T_f), float(p.T_r)


def _grid(rate: float, phase: float, tt: np.ndarray) -> np.ndarray:
    """Indices into the 1 kHz state grid of a channel sampled at ``rate`` Hz starting at ``phase`` s."""
    times = np.arange(phase, tt[-1] + 1e-9, 1.0 / rate)
    return np.clip(np.round(times / STEP).astype(int), 0, len(tt) - 1)


def sensor_samples(sp: SensorSpec, rng: np.random.Generator, tr: Trace, geometry: tuple[float, float, float, float],
                   friction_topic: bool, spikes: tuple[tuple[float, int, float, float], ...] = ()) -> list[Sample]:
    """The monitor's input samples from a 1 kHz trajectory (``SensorSpec`` rates, noise, biases, phases)."""
    R, lf, T_f, T_r = geometry
    tt = tr.t
    out: list[tuple[float, int, Sample]] = []

    # wheel speeds (circumferential speeds, m/s, then the CAN signal, then rad/s with the nominal radius)
    i = _grid(sp.wheel_rate, sp.wheel_phase, tt)
    if tr.wheels is not None:
        wheels = tr.wheels[i].copy()
    else:
        d, vx, vy, w = tr.delta[i], tr.v_x[i], tr.v_y[i], tr.r[i]
        c, s = np.cos(d), np.sin(d)
        front_lat = vy + lf * w
        v_fl = (vx - w * T_f / 2) * c + front_lat * s
        v_fr = (vx + w * T_f / 2) * c + front_lat * s
        v_circ = R * tr.omega_r[i]
        v_rl = v_circ * (1.0 + tr.spin_split) - w * T_r / 2
        v_rr = v_circ * (1.0 - tr.spin_split) + w * T_r / 2
        wheels = np.stack([v_fl, v_fr, v_rl, v_rr], axis=1)
    for t0, k, share, dur in spikes:  # bumps and potholes: half a sine of ``share`` on one wheel's signal
        ti = tt[i]
        m = (ti >= t0) & (ti <= t0 + dur)
        wheels[m, k] *= 1.0 + share * np.sin(math.pi * (ti[m] - t0) / dur)
    scale = 1.0 + sp.wheel_radius_tol * rng.standard_normal(4)
    wheels = wheels * scale
    wheels = wheels + sp.wheel_noise * rng.standard_normal(wheels.shape)
    wheels = _quant(wheels, sp.wheel_quant)
    # the sensors report the speed, not its direction; the dynamic models forbid a wheel turning backwards
    # (a hub moving backwards in a spin reads 0), a reversing car's wheels do turn backwards
    wheels = (np.abs(wheels) if tr.reverses else np.maximum(wheels, 0.0)) / R
    for k, idx in enumerate(i):
        fl, fr, rl, rr = wheels[k]
        t = float(tt[idx])
        out.append((t, 0, WheelSpeeds(t, float(fl), float(fr), float(rl), float(rr))))

    # yaw rate
    r = tr.r
    i = _grid(sp.yaw_rate, sp.yaw_phase, tt)
    bias = sp.yaw_bias * (1.0 if rng.random() < 0.5 else -1.0)
    gyro = _quant(r[i] + bias + sp.yaw_noise * rng.standard_normal(i.size), sp.yaw_quant)
    out.extend((float(tt[idx]), 1, YawRate(float(tt[idx]), float(g))) for idx, g in zip(i, gyro, strict=False))

    # steering (road-wheel angle)
    i = _grid(sp.steer_rate, sp.steer_phase, tt)
    st = _quant(tr.delta[i] + sp.steer_noise * rng.standard_normal(i.size), sp.steer_quant)
    out.extend((float(tt[idx]), 2, Steering(float(tt[idx]), float(a))) for idx, a in zip(i, st, strict=False))

    # IMU: body acceleration + gravity through roll/pitch + bias + noise
    a_x, a_y = tr.a_x, tr.a_y
    i = _grid(sp.imu_rate, sp.imu_phase, tt)
    bx, by = sp.accel_bias * rng.standard_normal(2)
    if tr.leak is not None:
        leak_x, leak_y = tr.leak[i, 0], tr.leak[i, 1]
    else:
        leak_x, leak_y = G * np.sin(sp.pitch_gradient * a_x[i]), G * np.sin(sp.roll_gradient * a_y[i])
    ax = a_x[i] + leak_x + bx + sp.accel_noise * rng.standard_normal(i.size)
    ay = a_y[i] + leak_y + by + sp.accel_noise * rng.standard_normal(i.size)
    out.extend((float(tt[idx]), 3, Acceleration(float(tt[idx]), float(x), float(y)))
               for idx, x, y in zip(i, ax, ay, strict=False))

    if friction_topic:
        i = _grid(sp.friction_rate, 0.0, tt)
        out.extend((float(tt[idx]), 4, RoadFriction(float(tt[idx]), float(tr.mu[idx]))) for idx in i)

    out.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in out]
